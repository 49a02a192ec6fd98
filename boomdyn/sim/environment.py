"""The wind field of a run: the sum of the wind sources (:class:`~boomdyn.sim.protocols.WindSource`)
and where the aerodynamic models sample it.

Sample points (S_T), in this order:

- the boom's Gauss points: fixed boom (``n``), exposed extension boom (``n``), then the elevator
  and rudder at their arms, all on the boom axis ``p = p_TP_T - s x_B``;
- the receiver's stations: centre of mass, right and left wing tips ``(0, +-b/2, 0)_R`` and the
  tail ``(-tail_arm, 0, 0)_R``.

The receiver sees the wind at its centre of mass as a uniform wind, and the rotational gust rates
from the gradients across its stations (a linear field is reproduced exactly)::

    p_g = d w_z / d y,   q_g = -d w_z / d x,   r_g = d w_y / d x        (S_R)

so that the air-relative body rates are ``omega_R - omega_g`` (a rigid rotation ``omega_g x r``
reproduces the antisymmetric part of the gradient that a wing and a tail feel; cf. Etkin,
*Dynamics of Atmospheric Flight*, ch. 13, and MIL-F-8785C 3.7.3 for p_g, q_g, r_g). A source may
add rotational rates of its own with ``gust_rates_R(t, p_T)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from boomdyn.sim.protocols import PluginError, WindSource, call_plugin, describe, real_array


@dataclass(frozen=True)
class ReceiverStations:
    """Where the receiver samples the wind, relative to its centre of mass in S_R [m].

    span : distance between the two wing stations [m] (default: the wing span b)
    tail_arm : distance of the tail station aft of the centre of mass [m] (default b/2, about the
        F-16 horizontal tail's arm; tag E)
    """

    span: float
    tail_arm: float

    def points_R(self) -> np.ndarray:
        """(4, 3): centre of mass, right wing, left wing, tail [m]."""
        h = 0.5 * self.span
        return np.array([[0.0, 0.0, 0.0], [0.0, h, 0.0], [0.0, -h, 0.0], [-self.tail_arm, 0, 0]])


def _compiled_is_own(source) -> bool:
    """``source`` offers ``compiled_terms()`` and its wind is the one those terms compute: no
    class above the one defining ``compiled_terms`` (a user's subclass) redefines ``wind_T`` or
    ``add_wind_T``."""
    if not callable(getattr(source, "compiled_terms", None)):
        return False
    for cls in type(source).__mro__:
        if "compiled_terms" in cls.__dict__:
            return True
        if "wind_T" in cls.__dict__ or "add_wind_T" in cls.__dict__:
            return False
    return False


def _compiled_terms(sources):
    """The terms of a fused compiled wind kernel when the sources are at most one frozen
    turbulence followed by at most one wake (``compiled_terms()`` of ``name`` "turbulence" /
    "wake", added in that order, so the sum rounds as :meth:`WindField.wind_T`'s); else None.

    Returns ``(turbulence, wake)``, each the source's ``compiled_terms()`` or None."""
    names = tuple(getattr(s, "name", None) for s in sources)
    if names not in (("turbulence",), ("wake",), ("turbulence", "wake")):
        return None
    if not all(_compiled_is_own(s) for s in sources):
        return None
    if any(hasattr(s, "gust_rates_R") for s in sources):
        return None
    terms = dict(zip(names, (s.compiled_terms() for s in sources), strict=True))
    return terms.get("turbulence"), terms.get("wake")


def _own_adder(source) -> bool:
    """``source`` is one of boomdyn's own in-place sources: its ``add_wind_T`` is defined by a
    class of boomdyn, and no class above it (a user's subclass) nor the instance redefines
    ``wind_T`` or ``add_wind_T``. Only those take the unchecked in-place path."""
    if "add_wind_T" in getattr(source, "__dict__", {}) or "wind_T" in getattr(
        source, "__dict__", {}
    ):
        return False
    for cls in type(source).__mro__:
        if "add_wind_T" in cls.__dict__:
            return cls.__module__.startswith("boomdyn.")
        if "wind_T" in cls.__dict__:
            return False
    return False


def _wind_values(who: str, what: str, raw, shape, t: float) -> np.ndarray:
    """A user's source's returned wind (or gust rates) as a float array of ``shape``, checked:
    real numbers (a complex, bool, string or object result is refused, never truncated), the
    shape, finite; else PluginError naming the source and the time."""
    w = real_array(raw)
    if w is None:
        try:
            dt = np.asarray(raw).dtype
        except Exception:  # an object numpy cannot take at all
            dt = None
        kind = f"{dt} values" if dt is not None and dt.kind in "cbUS" else type(raw).__name__
        unit = "rad/s" if what == "gust_rates_R" else "m/s"
        raise PluginError(
            f"{who}: {what} returned {kind} at t = {t:.9g} s, expected real numbers of "
            f"shape {shape} [{unit}]"
        )
    if w.shape != shape:
        if shape == (3,) and w.size == 3:
            w = w.reshape(3)
        else:
            raise PluginError(
                f"{who}: {what} returned shape {w.shape} at t = {t:.9g} s, expected {shape}"
            )
    if not np.isfinite(w).all():
        raise PluginError(
            f"{who}: {what} returned non-finite values at t = {t:.9g} s (a wind must be finite)"
        )
    return w


def _call(source, who: str, what: str, t: float, p: np.ndarray):
    """``source.<what>(t, p)`` (:func:`~boomdyn.sim.protocols.call_plugin`)."""
    return call_plugin(source, who, what, t, t, p)


class WindField:
    """Sum of wind sources, sampled where the boom and the receiver need it.

    boomdyn's own sources add in place without checks (the hot path); any other source is
    given its own copy of the points, and what it returns is checked (:func:`_wind_values`).

    Parameters
    ----------
    sources : sequence of :class:`~boomdyn.sim.protocols.WindSource`
    stations : :class:`ReceiverStations`
    """

    def __init__(self, sources, stations: ReceiverStations):
        self.sources = tuple(sources)
        for s in self.sources:
            who = describe(s, "wind source")
            if isinstance(s, type):
                raise PluginError(f"{who} is a class, not an instance: pass {s.__name__}(...)")
            if not callable(getattr(s, "wind_T", None)):
                raise PluginError(f"{who}: missing wind_T(t, p_T) (see boomdyn.sim.protocols)")
            if hasattr(s, "gust_rates_R") and not callable(s.gust_rates_R):
                raise PluginError(f"{who}: gust_rates_R is not a method (t, p_T) -> (3,)")
        self.names = tuple(describe(s, "wind source") for s in self.sources)
        self.stations = stations
        self.r_R = stations.points_R()
        self.rate_sources = tuple(s for s in self.sources if hasattr(s, "gust_rates_R"))
        self._rate_names = tuple(describe(s, "wind source") for s in self.rate_sources)
        self._own = tuple(_own_adder(s) for s in self.sources)
        #: every source is boomdyn's own and adds in place (``add_wind_T(t, p_T, out)``): one
        #: buffer, no checks
        own = all(self._own)
        self._adders = tuple(s.add_wind_T for s in self.sources) if own else None
        self.compiled = _compiled_terms(self.sources)

    def wind_T(self, t: float, p_T: np.ndarray) -> np.ndarray:
        """Summed air velocity [m/s] in S_T at points ``p_T`` (n, 3) [m], time ``t`` [s]."""
        total = np.zeros_like(p_T)
        if self._adders is not None and p_T.flags.c_contiguous and p_T.dtype == np.float64:
            for add in self._adders:
                add(t, p_T, total)
            return total
        shape = p_T.shape
        for s, who, own in zip(self.sources, self.names, self._own, strict=True):
            if own:  # boomdyn's own: returns a float array of the shape, does not write p_T
                total += s.wind_T(t, p_T)
                continue
            raw = _call(s, who, "wind_T", t, np.array(p_T, dtype=float))  # its own copy
            total += _wind_values(who, "wind_T", raw, shape, t)
        return total

    def gust_rates_R(self, t: float, p_TR_T: np.ndarray) -> np.ndarray:
        """Rotational gust rates the sources model themselves, S_R [rad/s] (zeros if none)."""
        out = np.zeros(3)
        for s, who in zip(self.rate_sources, self._rate_names, strict=True):
            p = np.array(p_TR_T, dtype=float).reshape(1, 3)  # its own copy
            out += _wind_values(who, "gust_rates_R", _call(s, who, "gust_rates_R", t, p), (3,), t)
        return out


def wind_field(wind, stations: ReceiverStations) -> WindField | None:
    """A WindField from a source, a sequence of sources, or None / empty (still air: None);
    PluginError if ``wind`` is neither."""
    if wind is None:
        return None
    if isinstance(wind, WindField):
        return wind
    if isinstance(wind, WindSource) or hasattr(wind, "wind_T"):
        sources = [wind]
    elif isinstance(wind, str | bytes | Mapping) or not hasattr(wind, "__iter__"):
        raise PluginError(
            "wind must be a wind source (wind_T(t, p_T)) or a sequence of them, got "
            f"{type(wind).__name__}"
        )
    else:
        sources = list(wind)
    return WindField(sources, stations) if sources else None


__all__ = ["ReceiverStations", "WindField", "wind_field"]
