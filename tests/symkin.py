"""Independent (sympy) kinematics of the three bodies, used as a reference by the tests.

Built from conventions.md alone (no Pinocchio, no URDF parser): centre-of-mass positions in S_T and
body angular velocities, then velocities and accelerations along q(t) by exact differentiation.
"""

import functools

import numpy as np
import sympy as sp


@functools.cache
def build(p_TP_T, L_FB, p_PA_B, p_NE_B, p_NR_R):
    q = sp.symbols("phi theta l psi_t theta_t phi_t")
    qd = sp.symbols("dphi dtheta dl dpsi_t dtheta_t dphi_t")
    qdd = sp.symbols("ddphi ddtheta ddl ddpsi_t ddtheta_t ddphi_t")
    phi, th, l, psit, tht, pht = q

    def rx(a):
        return sp.Matrix([[1, 0, 0], [0, sp.cos(a), -sp.sin(a)], [0, sp.sin(a), sp.cos(a)]])

    def ry(a):
        return sp.Matrix([[sp.cos(a), 0, sp.sin(a)], [0, 1, 0], [-sp.sin(a), 0, sp.cos(a)]])

    def rz(a):
        return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])

    R_TB = rx(phi) * ry(th)
    R_BR = (rz(psit) * ry(tht) * rx(pht)).T
    R_TR = R_TB * R_BR
    P = sp.Matrix(p_TP_T)
    xB = R_TB[:, 0]
    N = P - (L_FB + l) * xB
    pos = [P + R_TB * sp.Matrix(p_PA_B), N + R_TB * sp.Matrix(p_NE_B), N + R_TR * sp.Matrix(p_NR_R)]
    rots = [R_TB, R_TB, R_TR]
    qv, qdv, qddv = sp.Matrix(q), sp.Matrix(qd), sp.Matrix(qdd)

    def ddt(expr):
        return expr.jacobian(qv) * qdv + expr.jacobian(qdv) * qddv

    out = []
    for p, R in zip(pos, rots, strict=True):
        v = p.jacobian(qv) * qdv
        a = ddt(v)
        Rdot = R.applyfunc(lambda e: (sp.Matrix([e]).jacobian(qv) * qdv)[0])
        W = R.T * Rdot  # skew(omega) in the body frame
        w = sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])
        wd = ddt(w)
        out += [p, v, a, w, wd, R]
    f = sp.lambdify((q, qd, qdd), out, modules="numpy", cse=True)

    def kin(qn, qdn, qddn):
        vals = f(tuple(qn), tuple(qdn), tuple(qddn))
        vals = [np.array(x, dtype=float) for x in vals]
        res = []
        for k in range(3):
            p, v, a, w, wd, R = vals[6 * k : 6 * k + 6]
            res.append(dict(p=p.ravel(), v=v.ravel(), a=a.ravel(), w=w.ravel(), wd=wd.ravel(), R=R))
        return res

    return kin


def for_model(model):
    g = model.geometry
    return build(tuple(g.p_TP_T), g.L_FB, tuple(g.p_PA_B), tuple(g.p_NE_B), tuple(g.p_NR_R))
