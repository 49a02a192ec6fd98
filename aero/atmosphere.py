"""International Standard Atmosphere (U.S. Standard Atmosphere 1976), 0 to 32 km geopotential.

Layers: troposphere (lapse -6.5 K/km to 11 km), tropopause (isothermal to 20 km), stratosphere
(+1.0 K/km to 32 km). Altitude is geopotential [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

G0 = 9.80665  #: [m/s^2]
R_AIR = 287.05287  #: specific gas constant of dry air [J/(kg K)]
GAMMA = 1.4  #: ratio of specific heats [-]
T0, P0 = 288.15, 101325.0  #: sea level [K], [Pa]
#: (base altitude [m], base temperature [K], lapse rate [K/m])
_LAYERS = ((0.0, 288.15, -0.0065), (11000.0, 216.65, 0.0), (20000.0, 216.65, 0.001))
H_MAX = 32000.0
H_MIN = -610.0


def _base_pressures():
    p = [P0]
    for (h0, t0, lam), (h1, _, _) in zip(_LAYERS[:-1], _LAYERS[1:], strict=True):
        p.append(_layer_pressure(p[-1], t0, lam, h1 - h0))
    return tuple(p)


def _layer_pressure(p_b, t_b, lam, dh):
    if lam == 0.0:
        return p_b * math.exp(-G0 * dh / (R_AIR * t_b))
    return p_b * (1.0 + lam * dh / t_b) ** (-G0 / (R_AIR * lam))


_P_BASE = _base_pressures()


@dataclass(frozen=True)
class AtmosphereState:
    """Air at one altitude: T [K], p [Pa], rho [kg/m^3], a (speed of sound) [m/s]."""

    T: float
    p: float
    rho: float
    a: float


def isa(h: float) -> AtmosphereState:
    """ISA state at geopotential altitude ``h`` [m] (valid -610 m ... 32 km)."""
    if not (H_MIN <= h <= H_MAX) or math.isnan(h):
        raise ValueError(
            f"altitude {h!r} m outside the atmosphere model ({H_MIN:g} ... {H_MAX:g} m)"
        )
    k = 0
    while k + 1 < len(_LAYERS) and h >= _LAYERS[k + 1][0]:
        k += 1
    h0, t0, lam = _LAYERS[k]
    T = t0 + lam * (h - h0)
    p = _layer_pressure(_P_BASE[k], t0, lam, h - h0)
    rho = p / (R_AIR * T)
    return AtmosphereState(T=T, p=p, rho=rho, a=math.sqrt(GAMMA * R_AIR * T))
