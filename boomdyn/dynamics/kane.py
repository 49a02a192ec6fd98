"""Analytic Kane model of the coupled system (paper sections 1.1, 2.1, 2.2, 2.4), independent of
Pinocchio and of the URDF parser.

Built with ``sympy.physics.mechanics.KanesMethod`` from the paper's own description:

- frames S_T (inertial), S_B (``Rx(phi) Ry(theta)`` from S_T), S_R (S_B reached from S_R by
  psi_t about z, theta_t about y, phi_t about x);
- generalized speeds (conventions.md): omega_a = (u2 cot(theta), u1, u2) in S_B (boom relative to
  the tanker), omega_b = (u3, u4, u5) in S_B (boom relative to the receiver), u6 = dl/dt;
  omega_3 = omega_a - omega_b (paper Eq. 9); kinematic equations paper Eq. 12, 16;
- static EB: 5 speeds, l a parameter (paper Eq. 11); moving EB: 6 speeds with the telescope force
  F12 on the EB (and -F12 on the FB) along x_B (paper Eq. 14, 15);
- nozzle load by D'Alembert on the receiver, F23 = -F3 - F3* (paper Eq. 18), and F12 on EB +
  receiver (Eq. 17).

Masses, inertias and geometry stay symbolic: one derivation serves every parameter set. The
generated numeric code (sympy ``lambdify`` with common-subexpression elimination, ``math``
module) is cached in ``$BOOMDYN_CACHE`` (default ``~/.cache/boomdyn``), keyed by a hash of the
derivation's source.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from boomdyn.dynamics.coupled import BodyKinematics, DynamicsOutput
from boomdyn.dynamics.kinematics import COORDINATES, I_L, qdot_from_u, u_from_qdot
from boomdyn.dynamics.model import G0, Geometry

PARAM_NAMES = (
    "m1",
    "m2",
    "m3",
    "J1xx",
    "J1yy",
    "J1zz",
    "J1xy",
    "J1xz",
    "J1yz",
    "J2xx",
    "J2yy",
    "J2zz",
    "J2xy",
    "J2xz",
    "J2yz",
    "J3xx",
    "J3yy",
    "J3zz",
    "J3xy",
    "J3xz",
    "J3yz",
    "LFB",
    "ax",
    "ay",
    "az",
    "ex",
    "ey",
    "ez",
    "dx",
    "dy",
    "dz",
    "g",
)
# inputs: applied force (S_T) and moment (S_T) at each centre of mass, then the telescope force
INPUT_NAMES = tuple(f"{k}{b}{c}" for b in (1, 2, 3) for k in ("F", "M") for c in "xyz") + ("F12",)


def _source_hash() -> str:
    """Hash of what the generated code depends on: the derivation, its names and sympy."""
    import inspect

    import sympy

    text = "".join(
        [
            inspect.getsource(_derive),
            inspect.getsource(_kane_equations),
            inspect.getsource(_generate),
            repr(PARAM_NAMES),
            repr(INPUT_NAMES),
            sympy.__version__,
        ]
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def cache_dir() -> Path:
    return Path(os.environ.get("BOOMDYN_CACHE", Path.home() / ".cache" / "boomdyn"))


def _derive(moving: bool):
    """Symbolic derivation; returns dict name -> (args, list of flat expressions)."""
    import sympy as sp
    from sympy.physics.mechanics import (
        KanesMethod,
        Point,
        ReferenceFrame,
        RigidBody,
        dynamicsymbols,
        inertia,
    )

    P = sp.symbols(PARAM_NAMES)
    pd = dict(zip(PARAM_NAMES, P, strict=True))
    U = sp.symbols(INPUT_NAMES)
    ud = dict(zip(INPUT_NAMES, U, strict=True))
    phi, th, psit, tht, pht = dynamicsymbols("phi theta psi_t theta_t phi_t")
    u1, u2, u3, u4, u5 = dynamicsymbols("u1:6")
    if moving:
        l = dynamicsymbols("l")
        u6 = dynamicsymbols("u6")
    else:
        l = sp.Symbol("l")
        u6 = sp.Integer(0)
    T = ReferenceFrame("T")
    A1 = T.orientnew("A1", "Axis", [phi, T.x])
    B = A1.orientnew("B", "Axis", [th, A1.y])
    R = ReferenceFrame("R")
    R.orient_body_fixed(B, (-pht, -tht, -psit), "XYZ")  # R_BR = Rx(-phi_t) Ry(-theta_t) Rz(-psi_t)
    # paper's generalized speeds
    B.set_ang_vel(T, u2 * sp.cos(th) / sp.sin(th) * B.x + u1 * B.y + u2 * B.z)
    A1.set_ang_vel(T, (u2 / sp.sin(th)) * T.x)
    R.set_ang_vel(B, -(u3 * B.x + u4 * B.y + u5 * B.z))
    O = Point("O")
    O.set_vel(T, 0)
    Pp = Point("P")
    Pp.set_vel(T, 0)
    Ac = Pp.locatenew("A", pd["ax"] * B.x + pd["ay"] * B.y + pd["az"] * B.z)
    N = Pp.locatenew("N", -(pd["LFB"] + l) * B.x)
    Ec = N.locatenew("E", pd["ex"] * B.x + pd["ey"] * B.y + pd["ez"] * B.z)
    Rc = N.locatenew("Rc", pd["dx"] * R.x + pd["dy"] * R.y + pd["dz"] * R.z)
    Ac.v2pt_theory(Pp, T, B)
    N.set_vel(T, (-u6 * B.x) + B.ang_vel_in(T).cross(N.pos_from(Pp)))
    Ec.v2pt_theory(N, T, B)
    Rc.v2pt_theory(N, T, R)

    ctx = SimpleNamespace(
        sp=sp, RigidBody=RigidBody, KanesMethod=KanesMethod, inertia=inertia, P=P, pd=pd,
        ud=ud, U=U, moving=moving, l=l, u6=u6, q5=(phi, th, psit, tht, pht),
        u5=(u1, u2, u3, u4, u5), T=T, B=B, R=R, Pp=Pp, Ac=Ac, N=N, Ec=Ec, Rc=Rc,
    )  # fmt: skip
    return _kane_equations(ctx)


def _kane_equations(c):
    """Bodies, loads and Kane's equations of the tree :func:`_derive` built: the mass matrix,
    forcing, and the nozzle load and F12 expressions (paper Eqs. 11, 15, 17, 18)."""
    sp, pd, ud, moving, l, u6 = c.sp, c.pd, c.ud, c.moving, c.l, c.u6
    phi, th, psit, tht, pht = c.q5
    u1, u2, u3, u4, u5 = c.u5
    T, B, R, Pp, Ac, N, Ec, Rc = c.T, c.B, c.R, c.Pp, c.Ac, c.N, c.Ec, c.Rc
    RigidBody, KanesMethod, inertia, P, U = c.RigidBody, c.KanesMethod, c.inertia, c.P, c.U

    def J(k, frame):
        return inertia(
            frame,
            pd[f"J{k}xx"],
            pd[f"J{k}yy"],
            pd[f"J{k}zz"],
            pd[f"J{k}xy"],
            pd[f"J{k}yz"],
            pd[f"J{k}xz"],
        )

    b1 = RigidBody("FB", Ac, B, pd["m1"], (J(1, B), Ac))
    b2 = RigidBody("EB", Ec, B, pd["m2"], (J(2, B), Ec))
    b3 = RigidBody("RX", Rc, R, pd["m3"], (J(3, R), Rc))
    g = pd["g"]

    def vecT(prefix, k):
        return ud[f"{prefix}{k}x"] * T.x + ud[f"{prefix}{k}y"] * T.y + ud[f"{prefix}{k}z"] * T.z

    F = [vecT("F", k) + pd[f"m{k}"] * g * T.z for k in (1, 2, 3)]
    loads = [
        (Ac, F[0]),
        (B, vecT("M", 1)),
        (Ec, F[1]),
        (B, vecT("M", 2)),
        (Rc, F[2]),
        (R, vecT("M", 3)),
    ]
    q = [phi, th, psit, tht, pht]
    u = [u1, u2, u3, u4, u5]
    cp, sp_ = sp.cos(pht), sp.sin(pht)
    w = u5 * cp + u4 * sp_
    kd = [
        phi.diff() - u2 / sp.sin(th),
        th.diff() - u1,
        psit.diff() - w / sp.cos(tht),
        tht.diff() - (u4 * cp - u5 * sp_),
        pht.diff() - (u3 + w * sp.tan(tht)),
    ]
    if moving:
        q.append(l)
        u.append(u6)
        kd.append(l.diff() - u6)
        # the telescope's axial force (friction, paper Eq. 14) acts on EB and, reversed, on FB
        # along one line, the boom axis: both at the nozzle (N on EB, Nf on FB), so the pair
        # has no moment even when a mass centre lies off the axis
        Nf = Pp.locatenew("Nf", -(pd["LFB"] + l) * B.x)
        Nf.v2pt_theory(Pp, T, B)
        loads += [(N, ud["F12"] * B.x), (Nf, -ud["F12"] * B.x)]
    km = KanesMethod(T, q_ind=q, u_ind=u, kd_eqs=kd)
    km.kanes_equations([b1, b2, b3], loads)
    Mm = km.mass_matrix
    f = km.forcing
    # accelerations of the mass centres in S_B, linear in the u-dots (for D'Alembert loads)
    ud_syms = sp.symbols(f"ud1:{len(u) + 1}")
    rep_ud = {ui.diff(): s for ui, s in zip(u, ud_syms, strict=True)}
    qd_sol = [u2 / sp.sin(th), u1, w / sp.cos(tht), u4 * cp - u5 * sp_, u3 + w * sp.tan(tht)]
    qd_rep = {qi.diff(): s for qi, s in zip(q, qd_sol + ([u6] if moving else []), strict=True)}

    def acc_B(point):
        a = point.acc(T).to_matrix(B)
        return [sp.sympify(x).subs(qd_rep).subs(rep_ud) for x in a]

    FT = [sp.Matrix([ud[f"F{k}x"], ud[f"F{k}y"], ud[f"F{k}z"]]) for k in (1, 2, 3)]
    R_BT = B.dcm(T)  # S_T components -> S_B
    gB = R_BT * sp.Matrix([0, 0, g])
    a2, a3 = sp.Matrix(acc_B(Ec)), sp.Matrix(acc_B(Rc))
    F23_B = pd["m3"] * (a3 - gB) - R_BT * FT[2]  # paper Eq. 18: F23 = -F3 - F3*
    F12_B = F23_B + pd["m2"] * (a2 - gB) - R_BT * FT[1]  # paper Eq. 17
    qs = sp.symbols(f"q1:{len(q) + 1}")
    us = sp.symbols(f"s1:{len(u) + 1}")
    sub = dict(zip(q, qs, strict=True)) | dict(zip(u, us, strict=True))
    sub.update({qi.diff(): 0 for qi in q})  # none remain after kd substitution

    def clean(exprs):
        return [sp.sympify(e).subs(sub) for e in exprs]

    out = {
        "mass_matrix": ((qs, P) + (() if moving else (l,)), clean(list(Mm))),
        "forcing": ((qs, us, P, U) + (() if moving else (l,)), clean(list(f))),
        "loads": (
            (qs, us, ud_syms, P, U) + (() if moving else (l,)),
            clean(list(-F23_B) + list(F12_B)),
        ),
    }
    return out


def _generate(moving: bool) -> str:
    import inspect

    import sympy as sp

    kind = "moving" if moving else "static"
    parts = [
        f"# generated by boomdyn.dynamics.kane ({kind}), source {_source_hash()}",
        "from math import sin, cos, tan, sqrt",
        "",
    ]
    for name, (args, exprs) in _derive(moving).items():
        fn = sp.lambdify(args, exprs, modules="math", cse=True)
        src = inspect.getsource(fn).replace("def _lambdifygenerated(", f"def {name}(")
        parts.append(src)
    return "\n".join(parts)


def load_generated(moving: bool) -> dict:
    """The generated functions (derived once, then read from the cache).

    The first use for a source and sympy version derives the equations in sympy (a minute or
    more) and says so in one line on stderr (one per process); later uses read the cache
    silently.
    """
    kind = "moving" if moving else "static"
    path = cache_dir() / f"kane_{kind}_{_source_hash()}.py"
    src = _cached_source(path)
    if src is None:
        if not _timings:  # one line per process, before the first derivation
            print(
                "boomdyn: deriving the Kane model's equations in sympy (EB static and moving, "
                "1-3 min on two cores; once for this source and sympy version, then cached in "
                f"{path.parent})",
                file=sys.stderr,
                flush=True,
            )
        t0 = time.perf_counter()
        src = _generate(moving)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(f"{src}\n{_DIGEST_MARK}{_digest(src)}\n")
        os.replace(tmp, path)
        _timings[moving] = time.perf_counter() - t0
    ns: dict = {}
    exec(compile(src, str(path), "exec"), ns)  # noqa: S102 - our own generated code, checked
    return ns


#: the last line of a cached generated module: the SHA-256 of everything before it
_DIGEST_MARK = "# sha256 "


def _digest(src: str) -> str:
    return hashlib.sha256(src.encode()).hexdigest()


def _cached_source(path) -> str | None:
    """The generated source cached at ``path`` if its closing digest vouches for every byte
    before it, else None (missing, truncated, corrupted or foreign: derived again)."""
    from boomdyn.base.cache import read_regular

    raw = read_regular(path)  # never a FIFO's blocking read
    try:
        text = raw.decode() if raw is not None else None
    except UnicodeDecodeError:
        return None
    if text is None:
        return None
    body, sep, tail = text.rstrip("\n").rpartition("\n" + _DIGEST_MARK)
    if not sep or tail != _digest(body):
        return None
    return body


_timings: dict = {}


def params_vector(geom: Geometry) -> tuple:
    """Numeric parameters in PARAM_NAMES order from a Geometry (same numbers, not the same code)."""
    m1, m2, m3 = geom.masses
    vals = [m1, m2, m3]
    for Jm in geom.inertias:
        vals += [Jm[0, 0], Jm[1, 1], Jm[2, 2], Jm[0, 1], Jm[0, 2], Jm[1, 2]]
    vals += [geom.L_FB, *geom.p_PA_B, *geom.p_NE_B, *geom.p_NR_R, G0]
    return tuple(float(x) for x in vals)


class KaneModel:
    """Numeric Kane model with the same public interface as :class:`CoupledModel` where it
    matters: ``forward_dynamics(q, v, eb_state, applied, direction)`` and the plant backend
    methods ``kinematics`` / ``solve_local`` / ``solve_T``.

    Coordinates ``q`` and rates ``v`` are in the public order; internally the paper's speeds u.
    """

    coordinate_names = COORDINATES

    def __init__(self, geometry: Geometry, friction):
        self.geometry = geometry
        self.friction = friction
        self.P = params_vector(geometry)
        self.gen = {"static": load_generated(False), "moving": load_generated(True)}

    @classmethod
    def from_coupled(cls, coupled) -> KaneModel:
        return cls(coupled.geometry, coupled.friction)

    # internal order: static q = (phi, theta, psi_t, theta_t, phi_t); moving adds l last
    @staticmethod
    def _qint(q, moving):
        base = (q[0], q[1], q[3], q[4], q[5])
        return base + ((q[2],) if moving else ())

    def mass_matrix_u(self, q, eb_state="moving") -> np.ndarray:
        """Kane's A_pr (paper Eq. 11 / 15) in the paper's speeds."""
        moving = eb_state == "moving"
        n = 6 if moving else 5
        extra = () if moving else (float(q[I_L]),)
        return np.array(
            self.gen[eb_state]["mass_matrix"](self._qint(q, moving), self.P, *extra), dtype=float
        ).reshape(n, n)

    def kinematics(self, q, v) -> BodyKinematics:
        """Body kinematics from the paper's kinematic relations (numpy, no Pinocchio)."""
        from boomdyn.dynamics.kinematics import R_BR, R_TB, omega_a_B, receiver_pose_T

        g = self.geometry
        R_tb = R_TB(q[0], q[1])
        R_br = R_BR(q[3], q[4], q[5])
        R_tr = R_tb @ R_br
        u = u_from_qdot(q, v)
        om_a = omega_a_B(q, v)
        om_b = u[2:5]
        om_R_B = om_a - om_b
        om_R_R = R_br.T @ om_R_B
        Lt = g.L_FB + q[I_L]
        v_N_B = np.cross(om_a, np.array([-Lt, 0.0, 0.0])) - u[5] * np.array([1.0, 0.0, 0.0])
        v_R_R = R_br.T @ v_N_B + np.cross(om_R_R, g.p_NR_R)
        p, _ = receiver_pose_T(q, g.p_TP_T, g.L_FB, g.p_NR_R)
        return BodyKinematics(
            R_TB=R_tb,
            omega_TB_B=om_a,
            l=float(q[I_L]),
            u6=float(u[5]),
            R_TR=R_tr,
            p_TR_T=p,
            v_TR_R=v_R_R,
            omega_TR_R=om_R_R,
        )

    def local_to_T(self, kin: BodyKinematics, wrenches_local) -> dict:
        """Joint-frame wrenches (as the aerodynamics give them) -> CM wrenches in S_T."""
        g = self.geometry
        out = {}
        levers = (g.p_PA_B, g.p_NE_B, g.p_NR_R)
        rots = (kin.R_TB, kin.R_TB, kin.R_TR)
        for name, (F, M), lever, Rm in zip(
            ("fixed_boom", "extension_boom", "receiver"), wrenches_local, levers, rots, strict=True
        ):
            F = np.asarray(F, float)
            M_cm = np.asarray(M, float) - np.cross(lever, F)
            out[name] = (Rm @ F, Rm @ M_cm)
        return out

    def forward_dynamics(
        self, q, v, eb_state="moving", applied=None, direction=None
    ) -> DynamicsOutput:
        """Same contract as :meth:`CoupledModel.forward_dynamics`."""
        q = np.asarray(q, float)
        v = np.asarray(v, float).copy()
        if eb_state == "static":
            v[I_L] = 0.0
        elif direction is None:
            if v[I_L] != 0.0:
                direction = 1.0 if v[I_L] > 0 else -1.0
            else:
                hold = self.forward_dynamics(q, v, "static", applied)
                direction = 1.0 if hold.f12x >= 0 else -1.0
        return self.solve_T(q, v, (eb_state, direction), applied)

    def solve_T(self, q, v, mode, applied) -> DynamicsOutput:
        eb_state, direction = mode
        moving = eb_state == "moving"
        U = np.zeros(len(INPUT_NAMES))
        for k, body in enumerate(("fixed_boom", "extension_boom", "receiver")):
            if applied is not None and body in applied:
                F, M = applied[body]
                U[6 * k : 6 * k + 3] = F
                U[6 * k + 3 : 6 * k + 6] = M
        u = u_from_qdot(q, v)
        if moving:
            U[-1] = -(-direction * self.friction.F0 - self.friction.Fk * u[5])  # F12x = -Q_l
        gen = self.gen[eb_state]
        qi = self._qint(q, moving)
        ui = tuple(u) if moving else tuple(u[:5])
        extra = () if moving else (float(q[I_L]),)
        n = len(ui)
        Mm = np.array(gen["mass_matrix"](qi, self.P, *extra), dtype=float).reshape(n, n)
        f = np.array(gen["forcing"](qi, ui, self.P, tuple(U), *extra), dtype=float).ravel()
        udot = np.linalg.solve(Mm, f)
        L = np.array(gen["loads"](qi, ui, tuple(udot), self.P, tuple(U), *extra), dtype=float)
        ud6 = np.r_[udot, 0.0] if not moving else udot
        u6v = np.r_[u[:5], 0.0] if not moving else u
        qdd = _qdd_from_u(q, u6v, ud6)
        return DynamicsOutput(
            qdd=qdd, nozzle_load_B=L[:3], f12_B=L[3:6], f12x=float(L[3]), eb_state=eb_state
        )

    def solve_local(self, q, v, mode, kin, wrenches_local) -> DynamicsOutput:
        return self.solve_T(q, v, mode, self.local_to_T(kin, wrenches_local))


def _qdd_from_u(q, u, udot):
    """Second derivatives of the coordinates from u and u-dot: d/dt of paper Eq. 12, 16.

    Central differences would lose digits; the map qdot = G(q) u is differentiated exactly:
    qdd = G(q) udot + (dG/dq . qdot) u.
    """
    qd = qdot_from_u(q, u)
    base = qdot_from_u(q, udot)  # G(q) udot (linear in its second argument)
    _, th, _, _, tht, pht = q
    u1, u2, u3, u4, u5, u6 = u
    dth, dtht, dpht = qd[1], qd[4], qd[5]
    sp, cp = math.sin(pht), math.cos(pht)
    w = u5 * cp + u4 * sp
    dw_dpht = -u5 * sp + u4 * cp
    out = base.copy()
    out[0] += -u2 * math.cos(th) / math.sin(th) ** 2 * dth  # d(u2/sin th)
    out[4] += (-u4 * sp - u5 * cp) * dpht  # d(u4 cos - u5 sin)
    out[3] += dw_dpht * dpht / math.cos(tht) + w * math.sin(tht) / math.cos(tht) ** 2 * dtht
    out[5] += dw_dpht * dpht * math.tan(tht) + w / math.cos(tht) ** 2 * dtht
    return out


def derivation_timings() -> dict:
    """Seconds spent deriving and generating code in this process (empty when cached)."""
    return dict(_timings)
