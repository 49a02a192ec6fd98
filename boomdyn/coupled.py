"""Coupled-mode dynamics on Pinocchio: static and moving extension boom (paper sections 2.1-2.3).

- ``moving``: 6 DoF, the telescope force is the friction of paper Eq. 14 (generalized force on l:
  ``-s (F0 + Fk |u6|)``, s the direction of sliding), ABA for the accelerations.
- ``static``: l locked. The 5 free accelerations come from the partitioned CRBA mass matrix
  (``M_ff a_f = -b_f``); the holding force is ``(M a + b)[l]``.

In both states the nozzle load (paper Eq. 18) and F12 (Eq. 17) come from the RNEA joint wrenches
evaluated with the accelerations found: ``data.f[j]`` is the wrench the parent body applies to the
subtree of joint j, in joint j's local frame (pinocchio-notes.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .kinematics import COORDINATES, I_L
from .model import BODIES, MultibodyModel, load_multibody
from .params import Friction, load_config

EB_STATES = ("static", "moving")


@dataclass
class DynamicsOutput:
    """Result of one forward-dynamics evaluation (public coordinate order).

    Attributes
    ----------
    qdd : (6,) second derivatives of the paper coordinates [rad/s^2, m/s^2] (0 for l if static)
    nozzle_load_B : (3,) fx, fy, fz [N]: components in S_B of -F23 (force of receiver on boom)
    f12_B : (3,) F12, force on the extension boom from the fixed boom, in S_B [N] (paper Eq. 17)
    f12x : float, x_B component of F12 [N]: holding force if static, friction if moving
    eb_state : "static" or "moving"
    """

    qdd: np.ndarray
    nozzle_load_B: np.ndarray
    f12_B: np.ndarray
    f12x: float
    eb_state: str


@dataclass
class BodyKinematics:
    """Positions, attitudes and velocities (relative to the tanker, S_T inertial) of the bodies.

    Attributes
    ----------
    R_TB : (3, 3) boom attitude
    omega_TB_B : (3,) boom angular velocity in S_B [rad/s]
    l, u6 : extension [m] and its rate [m/s]
    R_TR : (3, 3) receiver attitude
    p_TR_T : (3,) receiver centre of mass in S_T [m]
    v_TR_R : (3,) receiver centre of mass velocity in S_R [m/s]
    omega_TR_R : (3,) receiver angular velocity in S_R [rad/s]
    """

    R_TB: np.ndarray
    omega_TB_B: np.ndarray
    l: float
    u6: float
    R_TR: np.ndarray
    p_TR_T: np.ndarray
    v_TR_R: np.ndarray
    omega_TR_R: np.ndarray


def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


class CoupledModel:
    """The tanker-boom-receiver system in coupled mode.

    Build once with :meth:`from_urdf`; every call reuses one ``pin.Data`` (not thread-safe: use one
    model per thread).
    """

    coordinate_names = COORDINATES

    def __init__(self, mb: MultibodyModel, friction: Friction):
        self.mb = mb
        self.model = mb.model
        self.data = self.model.createData()
        self.friction = friction
        self.geometry = mb.geometry
        self.perm = mb.perm  # public i -> pinocchio index
        self.inv_perm = np.argsort(mb.perm)  # pinocchio index -> public i
        self.il = int(mb.perm[I_L])  # pinocchio index of l
        self.free = np.array([i for i in range(6) if i != self.il])
        self.j_fb, self.j_eb, self.j_r = (mb.body_joint[b] for b in BODIES)
        self._fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            self._fext.append(pin.Force.Zero())
        self._levers = [np.array(self.model.inertias[j].lever) for j in (self.j_fb, self.j_eb,
                                                                         self.j_r)]
        self._zero6 = np.zeros(6)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(cls, path: str | Path | None = None, friction=None) -> CoupledModel:
        """Load the coupled model.

        Parameters
        ----------
        path : URDF file, or None for the packaged ``boom_receiver.urdf``
        friction : ``(F0 [N], Fk [N s/m])``, a :class:`Friction`, or None for the reference values
        """
        mb = load_multibody(path)
        if friction is None:
            fr = load_config().friction
        elif isinstance(friction, Friction):
            fr = friction
        else:
            fr = load_config().with_friction(*friction).friction
        return cls(mb, fr)

    # ------------------------------------------------------------------ index maps
    def to_pin(self, x: np.ndarray) -> np.ndarray:
        """Public-order vector -> Pinocchio order."""
        return np.asarray(x, dtype=float)[self.inv_perm]

    def from_pin(self, x: np.ndarray) -> np.ndarray:
        """Pinocchio-order vector -> public order."""
        return np.asarray(x)[self.perm]

    # ------------------------------------------------------------------ kinematics
    def body_kinematics(self, q: np.ndarray, v: np.ndarray) -> BodyKinematics:
        """Run forward kinematics (updates ``self.data``) and return the bodies' states."""
        qp, vp = self.to_pin(q), self.to_pin(v)
        return self._kinematics(qp, vp)

    def _kinematics(self, qp, vp) -> BodyKinematics:
        d = self.data
        pin.forwardKinematics(self.model, d, qp, vp)
        M_fb, M_r = d.oMi[self.j_fb], d.oMi[self.j_r]
        v_r = d.v[self.j_r]
        w_r = v_r.angular
        lever = self._levers[2]
        return BodyKinematics(
            R_TB=M_fb.rotation, omega_TB_B=d.v[self.j_fb].angular.copy(),
            l=float(qp[self.il]), u6=float(vp[self.il]), R_TR=M_r.rotation,
            p_TR_T=M_r.translation + M_r.rotation @ lever,
            v_TR_R=v_r.linear + _cross(w_r, lever), omega_TR_R=w_r.copy())

    # ------------------------------------------------------------------ dynamics
    def friction_force_l(self, u6: float, direction: float) -> float:
        """Generalized friction force on l while moving [N], paper Eq. 14.

        ``direction`` (+1 extending, -1 retracting) is the sliding direction; within a moving phase
        ``direction * u6 >= 0``, so this is ``-direction*(F0 + Fk*|u6|)``.
        """
        return -direction * self.friction.F0 - self.friction.Fk * u6

    def _set_fext_T(self, applied) -> None:
        """Fill fext from ``{body: (force_T, moment_T)}`` at the body's centre of mass."""
        for k, body in enumerate(BODIES):
            j = (self.j_fb, self.j_eb, self.j_r)[k]
            if applied is None or body not in applied:
                self._fext[j] = pin.Force.Zero()
                continue
            F_T, M_T = applied[body]
            R = self.data.oMi[j].rotation
            F_loc = R.T @ np.asarray(F_T, float)
            M_loc = R.T @ np.asarray(M_T, float) + _cross(self._levers[k], F_loc)
            self._fext[j] = pin.Force(F_loc, M_loc)
        for body in applied or ():
            if body not in BODIES:
                raise KeyError(f"applied: unknown body {body!r} (known: {', '.join(BODIES)})")

    def set_fext_local(self, wrenches_local) -> None:
        """Fill fext from per-body (force, moment) already in each body's joint frame, moment about
        the joint origin (the fast path used by the aerodynamics)."""
        for j, (F, M) in zip((self.j_fb, self.j_eb, self.j_r), wrenches_local, strict=True):
            self._fext[j] = pin.Force(F, M)

    def _solve(self, qp, vp, eb_state: str, direction: float):
        """Accelerations (Pinocchio order) with the current fext; then RNEA joint wrenches."""
        m, d, il = self.model, self.data, self.il
        if eb_state == "moving":
            tau = self._zero6.copy()
            tau[il] = self.friction_force_l(vp[il], direction)
            a = pin.aba(m, d, qp, vp, tau, self._fext).copy()
        elif eb_state == "static":
            pin.crba(m, d, qp)
            M = np.triu(d.M) + np.triu(d.M, 1).T
            b = pin.rnea(m, d, qp, vp, self._zero6, self._fext)
            f = self.free
            a = np.zeros(6)
            a[f] = np.linalg.solve(M[np.ix_(f, f)], -b[f])
        else:
            raise ValueError(f"eb_state must be one of {EB_STATES}, got {eb_state!r}")
        pin.rnea(m, d, qp, vp, a, self._fext)
        return a

    def _loads(self):
        """(nozzle_load_B, f12_B) from the last RNEA (``data.f``); needs ``data.oMi`` current."""
        d = self.data
        F23_R = d.f[self.j_r].linear  # force on the receiver from the EB, S_R axes
        R_BR = d.oMi[self.j_eb].rotation.T @ d.oMi[self.j_r].rotation
        return -(R_BR @ F23_R), d.f[self.j_eb].linear.copy()  # EB frame has S_B axes

    def holding_direction(self, q, v, applied=None) -> float:
        """Sign of the static holding force F12x: the direction the EB would start sliding."""
        out = self.forward_dynamics(q, v, "static", applied)
        return 1.0 if out.f12x >= 0.0 else -1.0

    def forward_dynamics(self, q, v, eb_state: str = "moving", applied=None,
                         direction: float | None = None) -> DynamicsOutput:
        """Accelerations, nozzle loads and F12 of the coupled system.

        Parameters
        ----------
        q : (6,) paper coordinates [rad, m] in ``coordinate_names`` order
        v : (6,) their time derivatives [rad/s, m/s] (the l rate is ignored when static)
        eb_state : "static" (l locked) or "moving" (friction of paper Eq. 14)
        applied : dict body -> (force_T [N], moment_T [N m]); force through the body's centre of
            mass and moment, both in S_T. Bodies: fixed_boom, extension_boom, receiver.
        direction : sliding direction (+1 extending, -1 retracting) when moving; default
            sign(dl/dt), or, at dl/dt = 0, the direction the static holding force points to.
        """
        qp, vp = self.to_pin(q), self.to_pin(v)
        if eb_state == "static":
            vp[self.il] = 0.0
        elif eb_state == "moving" and direction is None:
            if vp[self.il] != 0.0:
                direction = 1.0 if vp[self.il] > 0 else -1.0
            else:
                direction = self.holding_direction(q, v, applied)
        pin.forwardKinematics(self.model, self.data, qp, vp)
        self._set_fext_T(applied)
        a = self._solve(qp, vp, eb_state, direction or 0.0)
        nl, f12 = self._loads()
        return DynamicsOutput(qdd=self.from_pin(a), nozzle_load_B=nl, f12_B=f12,
                              f12x=float(f12[0]), eb_state=eb_state)

    # ------------------------------------------------------------------ invariants
    def energy(self, q, v) -> float:
        """Kinetic + gravitational potential energy relative to the tanker frame [J]."""
        qp, vp = self.to_pin(q), self.to_pin(v)
        ke = pin.computeKineticEnergy(self.model, self.data, qp, vp)
        pe = pin.computePotentialEnergy(self.model, self.data, qp)
        return float(ke + pe)

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space mass matrix in public coordinate order [kg, kg m, kg m^2]."""
        pin.crba(self.model, self.data, self.to_pin(q))
        M = np.triu(self.data.M) + np.triu(self.data.M, 1).T
        return M[np.ix_(self.inv_perm, self.inv_perm)]
