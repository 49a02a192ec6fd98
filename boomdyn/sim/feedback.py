"""A continuous controller as data: full-state feedback through rate- and position-limited
first-order actuators, the one law its Python methods and the compiled right-hand side run.

A continuous controller may offer ``feedback_form()`` (protocol
:class:`~boomdyn.sim.protocols.ContinuousController`) returning
``(K, q_ref, a_ref, bandwidth, lo, hi, rate, channels)`` for its m states x:

    c = clip(a_ref - K [q - q_ref, v, x - a_ref], lo, hi)        (the commands)
    x' = clip(bandwidth (c - x), -rate, rate)                     (the actuators)

with q, v the twelve plant states (paper coordinates and rates), ``K`` (m, 12 + m),
``channels`` the channel each state drives (its output is the state itself, within the
channel's limits). The station-keeping autopilot (:mod:`boomdyn.control.station_keeping`) is
one: its ``derivatives`` are :func:`feedback_derivatives` of its own form, so the compiled run
and a run as Python fly the same law. The run uses the form only where the controller's class
defines ``feedback_form`` together with ``derivatives`` and ``output`` (a subclass that
overrides one of those but not the form runs as Python, its own methods).
"""

from __future__ import annotations

import numpy as np

from boomdyn.base.jit import borrowing, njit
from boomdyn.sim.protocols import CHANNELS, PluginError


@njit
def actuator_rate(bw, lo, hi, rate, c, a):
    """One actuator's rate: the command c within [lo, hi], bandwidth bw toward it from the
    state a, within +-rate."""
    c = hi if c > hi else (lo if c < lo else c)
    d = bw * (c - a)
    return rate if d > rate else (-rate if d < -rate else d)


@njit
@borrowing
def _feedback_out(FB, y, u):
    """The controller's outputs (its states y[12:], within the channels' limits) into the
    inputs u (``ControlSystem.with_continuous``)."""
    idx, clo, chi = FB[7], FB[8], FB[9]
    for i in range(idx.shape[0]):
        x = y[12 + i]
        u[idx[i]] = chi[i] if x > chi[i] else (clo[i] if x < clo[i] else x)


@njit
@borrowing
def _feedback_dy(FB, y, dy):
    """Its state derivatives into dy[12:] (the module's law)."""
    K, q_ref, a_ref, bw, lo, hi, rate = FB[0], FB[1], FB[2], FB[3], FB[4], FB[5], FB[6]
    n = a_ref.shape[0]
    for i in range(n):
        c = 0.0
        for j in range(6):
            c += K[i, j] * (y[j] - q_ref[j])
        for j in range(6, 12):
            c += K[i, j] * y[j]
        for j in range(n):
            c += K[i, 12 + j] * (y[12 + j] - a_ref[j])
        dy[12 + i] = actuator_rate(bw[i], lo[i], hi[i], rate[i], a_ref[i] - c, y[12 + i])


@njit
def _feedback_dy_entry(FB, y, dy):
    _feedback_dy(FB, y, dy)


def feedback_derivatives(FB, q, v, x) -> np.ndarray:
    """x' of the law for plant states (q, v) and controller states x (FB as
    :func:`checked_form` makes it)."""
    y = np.concatenate((np.asarray(q, float), np.asarray(v, float), np.asarray(x, float)))
    dy = np.zeros(len(y))
    _feedback_dy_entry(FB, y, dy)
    return dy[12:]


#: no feedback controller (the same types as one's, never read)
NO_FEEDBACK = (
    np.zeros((0, 12)), np.zeros(6), *(np.zeros(0) for _ in range(5)), np.zeros(0, np.int64),
    np.zeros(0), np.zeros(0),
)  # fmt: skip


def checked_form(got, who: str, n: int, limits=None) -> tuple:
    """A controller's ``feedback_form()`` for the kernels: (K, q_ref, a_ref, bw, lo, hi, rate,
    channel indices, channel lo, channel hi); PluginError naming ``who`` for wrong shapes,
    non-finite gains, references or bandwidths, lo > hi, a rate that is not positive (inf: no
    limit), or channels that are not n distinct known ones. ``limits``: the channels' limits
    (ChannelLimits; none: unlimited)."""
    try:
        *arrays, channels = got
        arrays = [np.ascontiguousarray(a, dtype=float) for a in arrays]
        channels = [str(c) for c in channels]
    except (TypeError, ValueError):
        arrays, channels = [], []
    shapes = ((n, 12 + n), (6,), (n,), (n,), (n,), (n,), (n,))
    if len(arrays) != 7 or any(a.shape != sh for a, sh in zip(arrays, shapes, strict=True)):
        raise PluginError(
            f"{who}: feedback_form must give arrays of shapes {shapes} and {n} channels"
        )
    K, q_ref, a_ref, bw, lo, hi, rate = arrays
    if not all(np.all(np.isfinite(a)) for a in (K, q_ref, a_ref, bw)):
        raise PluginError(f"{who}: feedback_form has non-finite gains, references or bandwidths")
    if not (np.all(lo <= hi) and np.all(rate > 0.0)):  # NaN fails both
        raise PluginError(f"{who}: feedback_form needs lo <= hi and rates > 0 (inf: no limit)")
    if len(channels) != n or len(set(channels)) != n or not set(channels) <= set(CHANNELS):
        raise PluginError(f"{who}: feedback_form must name {n} distinct channels of {CHANNELS}")
    idx = np.array([CHANNELS.index(ch) for ch in channels], dtype=np.int64)
    clo = np.array([limits[ch].lo if limits else -np.inf for ch in channels], dtype=float)
    chi = np.array([limits[ch].hi if limits else np.inf for ch in channels], dtype=float)
    return (*arrays, idx, clo, chi)


def defines_its_own_law(c) -> bool:
    """Whether ``c``'s class defines ``feedback_form`` where it defines ``derivatives`` and
    ``output`` (no subclass changed the law without changing the form)."""
    cls = type(c)

    def owner(name):
        return next((k for k in cls.__mro__ if name in vars(k)), None)

    form = owner("feedback_form")
    return form is not None and owner("derivatives") is form and owner("output") is form
