"""Aerodynamics, thrust and flight condition as the applied-wrench source of the coupled model.

Joins ``aero/`` (which knows nothing of Pinocchio) to the multibody model: reads the bodies'
kinematics, asks the boom and receiver models for their wrenches, and expresses each in the local
frame of the joint that carries the body (moment about that joint's origin), as Pinocchio's fext
wants it.
"""

from __future__ import annotations

import numpy as np

from aero.atmosphere import isa
from aero.boom import BoomAerodynamics
from aero.receiver import StabilityDerivativeReceiver

from .coupled import BodyKinematics
from .model import Geometry
from .params import Config


class AeroSource:
    """Aerodynamic wrenches on fixed boom, extension boom and receiver.

    Parameters
    ----------
    config : Config (flight condition, boom and receiver aerodynamics, augmentation)
    geometry : Geometry of the multibody model (L_FB, receiver lever)
    receiver_model : object with ``wrench(v_air_R, omega_R, rho, controls)``; default the
        stability-derivative F-16-class model of the configuration
    """

    def __init__(self, config: Config, geometry: Geometry, receiver_model=None):
        self.config = config
        atm = isa(config.flight.altitude)
        self.rho = atm.rho
        self.speed = config.flight.mach * atm.a  # tanker true airspeed [m/s]
        self.vw_T = np.array([-self.speed, 0.0, 0.0])  # air velocity seen in S_T [m/s]
        self.L_FB = geometry.L_FB
        self.p_NR_R = np.array(geometry.p_NR_R)
        self.boom = BoomAerodynamics(config.boom_aero, geometry.L_FB, config.boom_aero.n_points)
        self.receiver = receiver_model or StabilityDerivativeReceiver(config.receiver_aero,
                                                                      config.augmentation)

    def receiver_air_velocity_R(self, kin: BodyKinematics) -> np.ndarray:
        """Receiver centre of mass velocity relative to the air, S_R [m/s]."""
        return kin.v_TR_R - kin.R_TR.T @ self.vw_T

    def wrenches_local(self, kin: BodyKinematics, inputs):
        """[(F, M)] for fixed boom, extension boom, receiver in their joint frames [N, N m]."""
        vw_B = kin.R_TB.T @ self.vw_T
        F1, M1, F2, M2 = self.boom.wrenches(kin.omega_TB_B, vw_B, kin.l, kin.u6, self.rho,
                                            inputs.boom_elevator, inputs.boom_rudder)
        Lt = self.L_FB + kin.l
        # EB joint frame: origin at the nozzle, axes S_B; M_N = M_P + (Lt x_B) x F
        M2 = M2 + np.array([0.0, -Lt * F2[2], Lt * F2[1]])
        F3, M3 = self.receiver.wrench(self.receiver_air_velocity_R(kin), kin.omega_TR_R,
                                      self.rho, inputs.receiver)
        r = self.p_NR_R
        M3 = M3 + np.array([r[1] * F3[2] - r[2] * F3[1], r[2] * F3[0] - r[0] * F3[2],
                            r[0] * F3[1] - r[1] * F3[0]])
        return (F1, M1), (F2, M2), (F3, M3)
