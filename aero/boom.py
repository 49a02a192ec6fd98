"""Aerodynamics of the flying boom: fairing strips and the elevator/rudder surfaces.

Everything is computed in S_B from the local air velocity at each strip or surface, i.e. the
tanker's flight speed plus the boom's own motion (rotation about the pivot and, for the extension
boom, its sliding speed). Forces per unit length on the fairing (reference configuration):

- crossflow: ``dF_n = -1/2 rho d C_n |v_n| v_n``, v_n the velocity component normal to the axis;
- skin friction: ``dF_a = -1/2 rho (pi d) C_f |v_a| v_a`` along the axis.

The integrals over the fixed boom (0 ... L_FB from the pivot) and over the exposed extension boom
(L_FB ... L_FB + l) use Gauss-Legendre points ("strips" with weights), which converge much faster
than equal strips for this smooth integrand.

Surfaces (at ``arm`` aft of the pivot on the boom axis):
- elevator: angle of attack in the x_B-z_B plane ``alpha = atan2(v_z, v_x) + incidence + de``; lift
  ``q S a alpha`` perpendicular to the relative velocity and to y_B; positive de gives a force along
  -z_B (lifts the aft end, theta decreases; conventions.md);
- rudder: sideslip ``beta = asin(v_y / |v|)``; side force ``q S a (dr - beta)`` along +y_B (made
  normal to the relative velocity); positive dr pushes the aft end to starboard;
- drag on each: ``q S (cd0 + C^2 / (pi e AR))`` against the relative velocity.

No Pinocchio here: inputs are plain arrays in S_B. The physics is in scalar kernels compiled by
numba (``aero/_jit.py``); :class:`BoomAerodynamics` wraps them.
"""

from __future__ import annotations

import math

import numpy as np

from boomdyn.base.jit import borrowing, njit

# surface parameter layout: area, lift slope, arm, incidence, limit, cd0, 1/(pi e AR)
_NS = 7


@njit
def segment_kernel(s0, length, wy, wz, vwx, vwy, vwz, u6, rho, kn, ka, xg, wg, out, k0):
    """Adds force (out[k0:k0+3]) and moment about the pivot (out[k0+3:k0+6]) in S_B of the
    fairing over s in [s0, s0 + length], sliding along -x_B at u6."""
    if length <= 0.0:
        return
    vx = -u6 - vwx
    fx_a = -rho * ka * abs(vx) * vx
    for i in range(xg.shape[0]):
        s = s0 + length * xg[i]
        w = length * wg[i]
        # velocity of the point -s x_B relative to the air: omega x (-s x_B) - u6 x_B - vw
        vy = -s * wz - vwy
        vz = s * wy - vwz
        vn = math.sqrt(vy * vy + vz * vz)
        fy = -rho * kn * vn * vy * w
        fz = -rho * kn * vn * vz * w
        out[k0] += fx_a * w
        out[k0 + 1] += fy
        out[k0 + 2] += fz
        out[k0 + 4] += s * fz  # (-s x_B) x f = (0, s fz, -s fy)
        out[k0 + 5] -= s * fy


@njit
def surface_kernel(kind, P, j, defl, wy, wz, vwx, vwy, vwz, rho, out, k0):
    """Adds the force and moment about the pivot of one surface; kind 0 elevator, 1 rudder."""
    area, a, s, inc, lim = P[j], P[j + 1], P[j + 2], P[j + 3], P[j + 4]
    cd0, kind_k = P[j + 5], P[j + 6]
    d = min(lim, max(-lim, defl))
    vx, vy, vz = -vwx, -s * wz - vwy, s * wy - vwz
    V2 = vx * vx + vy * vy + vz * vz
    Vm = math.sqrt(V2)
    qS = 0.5 * rho * area
    if kind == 0:
        vxz2 = vx * vx + vz * vz
        C = a * (math.atan2(vz, vx) + inc + d)
        n = 1.0 / math.sqrt(vxz2)
        f = qS * vxz2 * C * n
        fx, fy, fz = f * vz, 0.0, -f * vx  # y_B x v, normalized
    else:
        beta = math.asin(max(-1.0, min(1.0, vy / Vm)))
        C = a * (d + inc - beta)
        hx, hy, hz = vx / Vm, vy / Vm, vz / Vm
        ex, ey, ez = -hy * hx, 1.0 - hy * hy, -hy * hz  # y_B made normal to v
        n = 1.0 / math.sqrt(ex * ex + ey * ey + ez * ez)
        f = qS * V2 * C * n
        fx, fy, fz = f * ex, f * ey, f * ez
    D = qS * V2 * (cd0 + C * C * kind_k) / Vm
    fx -= D * vx
    fy -= D * vy
    fz -= D * vz
    out[k0] += fx
    out[k0 + 1] += fy
    out[k0 + 2] += fz
    out[k0 + 4] += s * fz
    out[k0 + 5] -= s * fy


@njit
@borrowing
def boom_kernel(wy, wz, vwx, vwy, vwz, L_FB, l, u6, rho, de, dr, kn, ka, P, xg, wg, out):
    """out[0:6]: fixed boom (fairing + surfaces), out[6:12]: exposed extension boom; each force
    [N] then moment about the pivot [N m], in S_B."""
    for k in range(12):
        out[k] = 0.0
    segment_kernel(0.0, L_FB, wy, wz, vwx, vwy, vwz, 0.0, rho, kn, ka, xg, wg, out, 0)
    surface_kernel(0, P, 0, de, wy, wz, vwx, vwy, vwz, rho, out, 0)
    surface_kernel(1, P, _NS, dr, wy, wz, vwx, vwy, vwz, rho, out, 0)
    segment_kernel(L_FB, l, wy, wz, vwx, vwy, vwz, u6, rho, kn, ka, xg, wg, out, 6)


def surface_params(surf) -> list:
    return [
        surf.area,
        surf.lift_slope,
        surf.arm,
        surf.incidence,
        surf.limit,
        surf.cd0,
        1.0 / (math.pi * surf.oswald * surf.aspect_ratio),
    ]


class BoomAerodynamics:
    """Boom aerodynamic model.

    Parameters
    ----------
    params : boomdyn.base.params.BoomAero (fairing and surfaces)
    L_FB : fixed boom length, pivot to aft end [m]
    n_points : Gauss-Legendre points per boom segment
    """

    def __init__(self, params, L_FB: float, n_points: int = 8):
        self.p = params
        self.L_FB = float(L_FB)
        x, w = np.polynomial.legendre.leggauss(int(n_points))
        self.xg, self.wg = 0.5 * (x + 1.0), 0.5 * w  # nodes and weights on [0, 1]
        self.kn = 0.5 * params.diameter * params.cd_crossflow  # x rho -> per length
        self.ka = 0.5 * math.pi * params.diameter * params.cf_axial
        self.P = np.array(surface_params(params.elevator) + surface_params(params.rudder))
        self._out = np.zeros(12)

    def _segment(self, s0, length, omega_B, vw_B, u6, rho):
        """Force [N] and moment about the pivot [N m] (S_B) of the fairing over [s0, s0+length]."""
        out = np.zeros(6)
        segment_kernel(
            float(s0),
            float(length),
            float(omega_B[1]),
            float(omega_B[2]),
            float(vw_B[0]),
            float(vw_B[1]),
            float(vw_B[2]),
            float(u6),
            float(rho),
            self.kn,
            self.ka,
            self.xg,
            self.wg,
            out,
            0,
        )
        return out[:3], out[3:]

    def surfaces(self, omega_B, vw_B, rho, elevator, rudder):
        """Force and moment about the pivot (S_B) of elevator and rudder at deflections [rad]
        (clipped to their limits)."""
        out = np.zeros(6)
        args = (
            float(omega_B[1]),
            float(omega_B[2]),
            float(vw_B[0]),
            float(vw_B[1]),
            float(vw_B[2]),
            float(rho),
            out,
            0,
        )
        surface_kernel(0, self.P, 0, float(elevator), *args)
        surface_kernel(1, self.P, _NS, float(rudder), *args)
        return out[:3], out[3:]

    def wrenches(self, omega_B, vw_B, l, u6, rho, elevator, rudder):
        """Aerodynamic wrenches on the fixed boom and the extension boom.

        Parameters
        ----------
        omega_B : (3,) boom angular velocity relative to the air (= to S_T), in S_B [rad/s]
        vw_B : (3,) air velocity relative to S_T at the boom, in S_B [m/s] (free stream (-V,0,0)_T)
        l, u6 : extension [m] and its rate [m/s]
        rho : air density [kg/m^3]
        elevator, rudder : surface deflections [rad]

        Returns
        -------
        (F_fb, M_fb, F_eb, M_eb) : forces [N] and moments about the pivot P [N m], all in S_B.
        The axial component of omega does not act on a round fairing and is not needed.
        """
        out = self._out
        boom_kernel(
            float(omega_B[1]),
            float(omega_B[2]),
            float(vw_B[0]),
            float(vw_B[1]),
            float(vw_B[2]),
            self.L_FB,
            float(l),
            float(u6),
            float(rho),
            float(elevator),
            float(rudder),
            self.kn,
            self.ka,
            self.P,
            self.xg,
            self.wg,
            out,
        )
        return out[0:3].copy(), out[3:6].copy(), out[6:9].copy(), out[9:12].copy()


@njit
def segment_kernel_wind(s0, length, wy, wz, VW, k, u6, rho, kn, ka, xg, wg, out, k0):
    """As :func:`segment_kernel` in a non-uniform wind: ``VW[k + i]`` (S_B) is the air velocity
    relative to S_T at Gauss point i (free stream plus wind), the axial friction per point."""
    if length <= 0.0:
        return
    for i in range(xg.shape[0]):
        s = s0 + length * xg[i]
        w = length * wg[i]
        vwx, vwy, vwz = VW[k + i, 0], VW[k + i, 1], VW[k + i, 2]
        vx = -u6 - vwx
        vy = -s * wz - vwy
        vz = s * wy - vwz
        vn = math.sqrt(vy * vy + vz * vz)
        fy = -rho * kn * vn * vy * w
        fz = -rho * kn * vn * vz * w
        out[k0] += -rho * ka * abs(vx) * vx * w
        out[k0 + 1] += fy
        out[k0 + 2] += fz
        out[k0 + 4] += s * fz
        out[k0 + 5] -= s * fy


@njit
@borrowing
def boom_kernel_wind(wy, wz, VW, L_FB, l, u6, rho, de, dr, kn, ka, P, xg, wg, out):
    """As :func:`boom_kernel` in a non-uniform wind. ``VW`` (2 n + 2, 3), S_B: air velocity at the
    fixed boom's n Gauss points, the extension boom's n, the elevator, the rudder."""
    for k in range(12):
        out[k] = 0.0
    n = xg.shape[0]
    segment_kernel_wind(0.0, L_FB, wy, wz, VW, 0, 0.0, rho, kn, ka, xg, wg, out, 0)
    e, r = 2 * n, 2 * n + 1
    surface_kernel(0, P, 0, de, wy, wz, VW[e, 0], VW[e, 1], VW[e, 2], rho, out, 0)
    surface_kernel(1, P, _NS, dr, wy, wz, VW[r, 0], VW[r, 1], VW[r, 2], rho, out, 0)
    segment_kernel_wind(L_FB, l, wy, wz, VW, n, u6, rho, kn, ka, xg, wg, out, 6)
