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

No Pinocchio here: inputs are plain arrays in S_B.
"""

from __future__ import annotations

import math

import numpy as np


class BoomAerodynamics:
    """Boom aerodynamic model.

    Parameters
    ----------
    params : boomdyn.params.BoomAero (fairing and surfaces)
    L_FB : fixed boom length, pivot to aft end [m]
    n_points : Gauss-Legendre points per boom segment
    """

    def __init__(self, params, L_FB: float, n_points: int = 8):
        self.p = params
        self.L_FB = float(L_FB)
        x, w = np.polynomial.legendre.leggauss(int(n_points))
        self._x01, self._w01 = 0.5 * (x + 1.0), 0.5 * w  # nodes and weights on [0, 1]
        self._kn = 0.5 * params.diameter * params.cd_crossflow  # x rho -> per length
        self._ka = 0.5 * math.pi * params.diameter * params.cf_axial

    def _segment(self, s0, length, omega_B, vw_B, u6, rho):
        """Force [N] and moment about the pivot [N m] (S_B) of the fairing over s in
        [s0, s0 + length]; the segment slides along -x_B at u6 (extension boom)."""
        if length <= 0.0:
            return np.zeros(3), np.zeros(3)
        s = s0 + length * self._x01
        w = length * self._w01
        wx, wy, wz = omega_B
        # velocity of the point -s x_B relative to the air: omega x (-s x_B) - u6 x_B - vw_B
        vx = -u6 - vw_B[0] + 0.0 * s
        vy = -s * wz - vw_B[1]
        vz = s * wy - vw_B[2]
        vn = np.sqrt(vy * vy + vz * vz)
        fx = -rho * self._ka * np.abs(vx) * vx * w
        fy = -rho * self._kn * vn * vy * w
        fz = -rho * self._kn * vn * vz * w
        F = np.array([fx.sum(), fy.sum(), fz.sum()])
        # r x dF with r = (-s, 0, 0): (0, s fz, -s fy)
        M = np.array([0.0, (s * fz).sum(), -(s * fy).sum()])
        return F, M

    def surfaces(self, omega_B, vw_B, rho, elevator, rudder):
        """Force and moment about the pivot (S_B) of elevator and rudder at deflections [rad]
        (clipped to their limits)."""
        F = np.zeros(3)
        M = np.zeros(3)
        for surf, defl, kind in ((self.p.elevator, elevator, "e"), (self.p.rudder, rudder, "r")):
            d = min(surf.limit, max(-surf.limit, defl))
            s = surf.arm
            wx, wy, wz = omega_B
            v = np.array([-vw_B[0], -s * wz - vw_B[1], s * wy - vw_B[2]])
            V2 = v @ v
            Vm = math.sqrt(V2)
            qS = 0.5 * rho * surf.area
            if kind == "e":
                vxz2 = v[0] * v[0] + v[2] * v[2]
                alpha = math.atan2(v[2], v[0]) + surf.incidence + d
                C = surf.lift_slope * alpha
                e = np.array([v[2], 0.0, -v[0]]) / math.sqrt(vxz2)  # y_B x v, normalized
                f = qS * vxz2 * C * e
            else:
                beta = math.asin(max(-1.0, min(1.0, v[1] / Vm)))
                C = surf.lift_slope * (d + surf.incidence - beta)
                vh = v / Vm
                e = np.array([0.0, 1.0, 0.0]) - vh[1] * vh
                e /= math.sqrt(e @ e)
                f = qS * V2 * C * e
            CD = surf.cd0 + C * C / (math.pi * surf.oswald * surf.aspect_ratio)
            f = f - qS * V2 * CD * (v / Vm)
            F += f
            M += np.array([0.0, s * f[2], -s * f[1]])  # (-s x_B) x f
        return F, M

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
        """
        F1, M1 = self._segment(0.0, self.L_FB, omega_B, vw_B, 0.0, rho)
        Fs, Ms = self.surfaces(omega_B, vw_B, rho, elevator, rudder)
        F2, M2 = self._segment(self.L_FB, l, omega_B, vw_B, u6, rho)
        return F1 + Fs, M1 + Ms, F2, M2
