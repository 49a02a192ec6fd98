"""Receiver aerodynamics: a 6-DoF stability-derivative model (F-16 class) with switchable
stability augmentation, and the interface another receiver model must offer.

Conventions (Stevens & Lewis, "Aircraft Control and Simulation"): body axes S_R;
alpha = atan2(w, u), beta = asin(v / V); rates made dimensionless with cbar/(2V) (q) and b/(2V)
(p, r); positive elevator gives negative pitching moment. Lift and drag act in the stability
axes (x_R, z_R turned by alpha), the side force coefficient is a body-axis one (as the Stevens &
Lewis F-16 tables), moments are body-axis; thrust acts along +x_R through the centre of mass.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np


class ReceiverAeroModel(Protocol):
    """What a receiver model provides (drop-in replacement: table model, other aircraft)."""

    def wrench(self, v_air_R: np.ndarray, omega_R: np.ndarray, rho: float,
               controls: dict) -> tuple[np.ndarray, np.ndarray]:
        """Force [N] and moment about the centre of mass [N m] in S_R, thrust included.

        v_air_R: velocity of the centre of mass relative to the air, S_R [m/s];
        omega_R: angular velocity, S_R [rad/s]; controls: elevator, aileron, rudder [rad],
        thrust [N] and alpha_ref [rad] (the augmentation's reference angle of attack).
        """


def air_angles(v_air_R) -> tuple[float, float, float]:
    """(V [m/s], alpha [rad], beta [rad]) of an air-relative velocity in body axes."""
    u, v, w = v_air_R
    V = math.sqrt(u * u + v * v + w * w)
    return V, math.atan2(w, u), math.asin(max(-1.0, min(1.0, v / V)))


class StabilityDerivativeReceiver:
    """Linear stability-derivative receiver with the reference augmentation.

    Parameters
    ----------
    aero : boomdyn.params.ReceiverAero
    augmentation : boomdyn.params.Augmentation; ``enabled=False`` gives the bare airframe
    """

    def __init__(self, aero, augmentation):
        self.a = aero
        self.sas = augmentation

    def surface_commands(self, alpha, omega_R, V, controls):
        """Elevator, aileron, rudder [rad] after augmentation and position limits."""
        a, sas = self.a, self.sas
        de, da, dr = controls["elevator"], controls["aileron"], controls["rudder"]
        if sas.enabled:
            p, q, r = omega_R
            de = de + sas.k_alpha * (alpha - controls["alpha_ref"]) + sas.k_q * q
            da = da + sas.k_p * p
            dr = dr + sas.k_r * r
        clip = lambda x, lim: min(lim, max(-lim, x))  # noqa: E731
        return clip(de, a.de_limit), clip(da, a.da_limit), clip(dr, a.dr_limit)

    def coefficients(self, alpha, beta, omega_R, V, de, da, dr):
        """(CL, CD, CY, Cl, Cm, Cn) at the given state and surface deflections."""
        a = self.a
        p, q, r = omega_R
        ph, qh, rh = p * a.b / (2 * V), q * a.cbar / (2 * V), r * a.b / (2 * V)
        CL = a.CL0 + a.CLa * alpha + a.CLq * qh + a.CLde * de
        CD = a.CD0 + a.CD1 * CL + a.CD2 * CL * CL
        CY = a.CYb * beta + a.CYp * ph + a.CYr * rh + a.CYda * da + a.CYdr * dr
        Cl = a.Clb * beta + a.Clp * ph + a.Clr * rh + a.Clda * da + a.Cldr * dr
        Cm = a.Cm0 + a.Cma * alpha + a.Cmq * qh + a.Cmde * de
        Cn = a.Cnb * beta + a.Cnp * ph + a.Cnr * rh + a.Cnda * da + a.Cndr * dr
        return CL, CD, CY, Cl, Cm, Cn

    def wrench(self, v_air_R, omega_R, rho, controls):
        V, alpha, beta = air_angles(v_air_R)
        de, da, dr = self.surface_commands(alpha, omega_R, V, controls)
        CL, CD, CY, Cl, Cm, Cn = self.coefficients(alpha, beta, omega_R, V, de, da, dr)
        a = self.a
        qS = 0.5 * rho * V * V * a.S
        ca, sa = math.cos(alpha), math.sin(alpha)
        L, D = qS * CL, qS * CD
        F = np.array([-D * ca + L * sa + controls["thrust"], qS * CY, -D * sa - L * ca])
        M = np.array([qS * a.b * Cl, qS * a.cbar * Cm, qS * a.b * Cn])
        return F, M
