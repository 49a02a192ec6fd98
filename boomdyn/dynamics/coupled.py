"""Coupled-mode dynamics on Pinocchio: static and moving extension boom (paper sections 2.1-2.3).

- ``moving``: 6 DoF, the telescope force is the friction of paper Eq. 14 (generalized force on l:
  ``-s (F0 + Fk |u6|)``, s the direction of sliding), ABA for the accelerations.
- ``static``: l locked. The 5 free accelerations come from the partitioned CRBA mass matrix
  (``M_ff a_f = -b_f``); the holding force is ``(M a + b)[l]``.

In both states the nozzle load (paper Eq. 18) and F12 (Eq. 17) come from the RNEA joint wrenches
evaluated with the accelerations found: ``data.f[j]`` is the wrench the parent body applies to the
subtree of joint j, in joint j's local frame (Pinocchio's RNEA; docs/conventions.md, nozzle load).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from boomdyn.base.jit import njit
from boomdyn.base.params import Friction, load_config
from boomdyn.dynamics.kinematics import COORDINATES, I_L
from boomdyn.dynamics.model import BODIES, MultibodyModel, load_multibody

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


@njit
def _static_combine(a, Minv, il):
    """l locked: a += tau_l M^-1 e_l with tau_l such that a_l = 0 (``Minv`` upper triangle)."""
    tau_l = -a[il] / Minv[il, il]
    for i in range(a.shape[0]):
        a[i] += tau_l * (Minv[i, il] if i <= il else Minv[il, i])
    a[il] = 0.0
    return tau_l


@njit
def _loads_kernel(R_TB, R_TR, F23_R, f12_B, out):
    """out[0:3] nozzle load in S_B (:func:`nozzle_load_into`); out[3:6] = F12 in S_B."""
    nozzle_load_into(R_TB, R_TR, F23_R, out)
    for i in range(3):
        out[3 + i] = f12_B[i]


@njit
def nozzle_load_into(R_TB, R_TR, F23_R, out):
    """out[0:3] = the nozzle load in S_B, -R_TB^T R_TR F23_R (F23_R: the receiver's spherical
    joint wrench's force on the boom, in S_R; conventions.md)."""
    for i in range(3):
        t = 0.0
        for k in range(3):
            Rk = R_TB[0, i] * R_TR[0, k] + R_TB[1, i] * R_TR[1, k] + R_TB[2, i] * R_TR[2, k]
            t += Rk * F23_R[k]
        out[i] = -t


@njit
def _to_local(R, lever, F, M, vec):
    """Force F through the CG and moment M (both S_T) -> joint-frame 6-vector (moment about the
    joint origin): linear R^T F, angular R^T M + lever x R^T F."""
    for i in range(3):
        vec[i] = R[0, i] * F[0] + R[1, i] * F[1] + R[2, i] * F[2]
        vec[3 + i] = R[0, i] * M[0] + R[1, i] * M[1] + R[2, i] * M[2]
    fx, fy, fz = vec[0], vec[1], vec[2]
    vec[3] += lever[1] * fz - lever[2] * fy
    vec[4] += lever[2] * fx - lever[0] * fz
    vec[5] += lever[0] * fy - lever[1] * fx


def _cross(a, b):
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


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
        self.ip_q = self.inv_perm.copy()  # y[ip_q]: pinocchio-order q from a state y = [q, v]
        self.ip_v = self.inv_perm + 6
        self.il = int(mb.perm[I_L])  # pinocchio index of l
        self.j_fb, self.j_eb, self.j_r = (mb.body_joint[b] for b in BODIES)
        self._fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            self._fext.append(pin.Force.Zero())
        self._levers = [
            np.array(self.model.inertias[j].lever) for j in (self.j_fb, self.j_eb, self.j_r)
        ]
        self._zero6 = np.zeros(6)
        self._tau = np.zeros(6)
        self._bind_views()

    def _bind_views(self) -> None:
        """Views into ``self.data`` and ``self._fext`` (Pinocchio returns views of its storage,
        which stays in place across calls): the hot path reads and writes them without building
        wrapper objects (about 2.4 us per property access otherwise). ``tests`` check that they
        track fresh accesses."""
        d, jf, je, jr = self.data, self.j_fb, self.j_eb, self.j_r
        self.v_R_fb = d.oMi[jf].rotation  # R_TB
        self.v_w_fb = d.v[jf].angular  # omega_TB_B
        self.v_R_eb = d.oMi[je].rotation  # R_TB as well (EB frame has S_B axes)
        self.v_R_r = d.oMi[jr].rotation  # R_TR
        self.v_p_r = d.oMi[jr].translation  # nozzle in S_T
        self.v_vN_r = d.v[jr].linear  # nozzle velocity in S_R
        self.v_w_r = d.v[jr].angular  # omega_TR_R
        self.v_f_r = d.f[jr].linear  # F23 in S_R (after RNEA)
        self.v_f_eb = d.f[je].linear  # F12 in S_B (after RNEA)
        self.v_fext = [(self._fext[j].linear, self._fext[j].angular) for j in (jf, je, jr)]
        self.v_fext6 = [self._fext[j].vector for j in (jf, je, jr)]
        self.v_Minv = d.Minv
        self._loads_out = np.zeros(6)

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
        pin.forwardKinematics(self.model, self.data, qp, vp)
        return self._kinematics_views(float(qp[self.il]), float(vp[self.il]))

    def _kinematics_views(self, l: float, u6: float) -> BodyKinematics:
        """BodyKinematics from the current ``data`` (after forwardKinematics)."""
        lever = self._levers[2]
        R_r, w_r = self.v_R_r.copy(), self.v_w_r.copy()
        return BodyKinematics(
            R_TB=self.v_R_fb.copy(),
            omega_TB_B=self.v_w_fb.copy(),
            l=l,
            u6=u6,
            R_TR=R_r,
            p_TR_T=self.v_p_r + R_r @ lever,
            v_TR_R=self.v_vN_r + _cross(w_r, lever),
            omega_TR_R=w_r,
        )

    # ------------------------------------------------------------------ dynamics
    def friction_force_l(self, u6: float, direction: float) -> float:
        """Generalized friction force on l while moving [N], paper Eq. 14.

        ``direction`` (+1 extending, -1 retracting) is the sliding direction; within a moving phase
        ``direction * u6 >= 0``, so this is ``-direction*(F0 + Fk*|u6|)``.
        """
        return -direction * self.friction.F0 - self.friction.Fk * u6

    def _set_fext_T(self, applied) -> None:
        """Fill fext from ``{body: (force_T, moment_T)}`` at the body's centre of mass (needs
        ``data.oMi`` current)."""
        rots = (self.v_R_fb, self.v_R_eb, self.v_R_r)
        for k, body in enumerate(BODIES):
            vec = self.v_fext6[k]
            if applied is None or body not in applied:
                vec[:] = 0.0
                continue
            F_T, M_T = applied[body]
            _to_local(
                rots[k],
                self._levers[k],
                np.asarray(F_T, dtype=float),
                np.asarray(M_T, dtype=float),
                vec,
            )
        if applied is not None and len(applied) > sum(b in applied for b in BODIES):
            bad = next(b for b in applied if b not in BODIES)
            raise KeyError(f"applied: unknown body {bad!r} (known: {', '.join(BODIES)})")

    def set_fext_local(self, wrenches_local) -> None:
        """Fill fext from per-body (force, moment) already in each body's joint frame, moment about
        the joint origin."""
        for (lin, ang), (F, M) in zip(self.v_fext, wrenches_local, strict=True):
            lin[:] = F
            ang[:] = M

    def _accelerations(self, qp, vp, eb_state: str, direction: float):
        """Accelerations (Pinocchio order) with the current fext, and the generalized force on l
        (holding force if static, friction if moving) [N]. No joint wrenches (no RNEA)."""
        m, d, il = self.model, self.data, self.il
        if eb_state == "moving":
            tau = self._tau
            tau_l = tau[il] = self.friction_force_l(vp[il], direction)
            return pin.aba(m, d, qp, vp, tau, self._fext).copy(), tau_l
        if eb_state == "static":
            # l locked: a = a0 + tau_l M^-1 e_l with tau_l chosen so that a_l = 0, where
            # a0 = M^-1 (0 - b) (ABA with no joint force). Same as solving the partitioned
            # M_ff a_f = -b_f (Schur complement); tau_l is the holding force.
            a = pin.aba(m, d, qp, vp, self._zero6, self._fext).copy()
            pin.computeMinverse(m, d, qp)  # upper triangle of data.Minv
            return a, _static_combine(a, self.v_Minv, il)
        raise ValueError(f"eb_state must be one of {EB_STATES}, got {eb_state!r}")

    def _solve(self, qp, vp, eb_state: str, direction: float):
        """Accelerations (Pinocchio order) with the current fext; then RNEA joint wrenches."""
        a, _ = self._accelerations(qp, vp, eb_state, direction)
        pin.rnea(self.model, self.data, qp, vp, a, self._fext)
        return a

    def _loads(self):
        """(nozzle_load_B, f12_B) from the last RNEA (``data.f``); needs ``data.oMi`` current."""
        o = self._loads_out
        _loads_kernel(self.v_R_eb, self.v_R_r, self.v_f_r, self.v_f_eb, o)  # EB axes = S_B
        return o[:3].copy(), o[3:].copy()

    def holding_direction(self, q, v, applied=None) -> float:
        """Sign of the static holding force F12x: the direction the EB would start sliding."""
        out = self.forward_dynamics(q, v, "static", applied)
        return 1.0 if out.f12x >= 0.0 else -1.0

    def forward_dynamics(
        self, q, v, eb_state: str = "moving", applied=None, direction: float | None = None
    ) -> DynamicsOutput:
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
        return DynamicsOutput(
            qdd=self.from_pin(a), nozzle_load_B=nl, f12_B=f12, f12x=float(f12[0]), eb_state=eb_state
        )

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
