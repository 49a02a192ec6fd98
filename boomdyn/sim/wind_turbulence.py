"""Wind source: MIL-F-8785C turbulence as a frozen field (:mod:`aero.turbulence`).

The air at a point p of S_T at time t is the record at X = p_x + V t (Taylor's hypothesis), so the
boom's strips and the receiver's stations see one field, shifted by their separation, whatever the
integrator's steps; the rolling gust p_g enters as the spanwise gradient w += p_g (p_y - y_ref).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from aero import turbulence as tb
from boomdyn.sim.protocols import AddingWindSource

#: margin of air on either side of the sampled points [m] (the boom and receiver span ~40 m)
X_MARGIN = 1000.0

#: bytes of turbulence records kept for reuse in this process (a campaign's arms fly the same
#: air one after the other; a record is ~12.6 MB for a 60 s run at the default 10 m cutoff and
#: ~530 m scale lengths, 8.4 MB without q_g, r_g); a record larger than this is not kept
RECORDS_MAX_BYTES = 64 << 20
_RECORDS: OrderedDict = OrderedDict()


def _record(params, seed: int, length: float, span: float, x0: float) -> tb.FrozenField:
    """``tb.frozen_field(params, seed, length, span, x0=x0, rates=False)`` (u, v, w, p_g: what
    the source adds), synthesised once for the same arguments while the record is among the
    newest :data:`RECORDS_MAX_BYTES` of records (the synthesis is deterministic: a repeat would
    give the same bits). Its coefficients are read-only: sources share a record, and none can
    change another's air (writing raises ``ValueError``)."""
    key = (params, int(seed), float(length), float(span), float(x0))
    field = _RECORDS.get(key)
    if field is not None:
        _RECORDS.move_to_end(key)
        return field
    field = tb.frozen_field(params, seed, length, span, x0=x0, rates=False)  # q_g, r_g unused
    field.coef.flags.writeable = False
    if field.coef.nbytes > RECORDS_MAX_BYTES:
        return field
    _RECORDS[key] = field
    while sum(f.coef.nbytes for f in _RECORDS.values()) > RECORDS_MAX_BYTES:
        _RECORDS.popitem(last=False)
    return field


class TurbulenceWind(AddingWindSource):
    """A :class:`~boomdyn.sim.protocols.WindSource` of frozen turbulence.

    Parameters
    ----------
    field : :class:`aero.turbulence.FrozenField`
    V : flight speed [m/s] (the free stream is (-V, 0, 0) in S_T)
    y_ref : lateral station of zero rolling-gust contribution, S_T [m]
    """

    name = "turbulence"

    def __init__(self, field: tb.FrozenField, V: float, y_ref: float = 0.0):
        self.field, self.V, self.y_ref = field, float(V), float(y_ref)
        self._coef = np.ascontiguousarray(field.coef[:4])
        self._inv_dx = 1.0 / field.dx

    @classmethod
    def build(
        cls,
        level: str,
        seed: int,
        duration_s: float,
        altitude_m: float,
        V: float,
        span: float,
        model: str = "dryden",
        sigma_m_s: float | None = None,
        x_min: float = -100.0,
    ) -> TurbulenceWind:
        """Turbulence of ``level`` at ``altitude_m`` [m] for a run of ``duration_s`` [s] at ``V``
        [m/s], rotational gusts for a wing of ``span`` [m]; the record covers X from ``x_min`` -
        X_MARGIN to V duration_s + X_MARGIN without repeating."""
        params = tb.turbulence_parameters(level, altitude_m, model, sigma_m_s)
        length = V * duration_s + 2.0 * X_MARGIN - x_min
        return cls(_record(params, seed, length, span, x_min - X_MARGIN), V)

    def add_wind_T(self, t: float, p_T: np.ndarray, out: np.ndarray) -> None:
        """``out += wind_T(t, p_T)`` in place (C-contiguous float arrays; the hot path)."""
        tb.wind_kernel(self._coef, self.field.x0, self._inv_dx, self.V * t, self.y_ref, p_T, out)

    def compiled_terms(self) -> tuple:
        """(coef, (x0, 1/dx, V, y_ref)): what the fused wind kernel of
        :mod:`boomdyn.sim.aerosource` needs to add this source itself (the same arithmetic as
        :meth:`add_wind_T`)."""
        return self._coef, (self.field.x0, self._inv_dx, self.V, self.y_ref)
