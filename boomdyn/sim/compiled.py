"""The stage and sample loops compiled together with their Pinocchio calls (issue 18).

With the inputs sampled (fixed over a segment, or held commands slewing at their rate limits),
in still air or in a wind whose sources compile (turbulence, the tanker's wake, gusts: the fused
wind kernel), the stages of a step (DOP853's twelve, RK45's six), DOP853's three interpolant
stages and the output samples' loads are loops around the Pinocchio backend's right-hand side.
Here they are numba kernels that call Pinocchio's C++ through :mod:`boomdyn.base.native`
(``pinshim``) and the same compiled kernels as the Python path (``_split``, the aerodynamics
and fused wind kernels, ``_assemble_*``, ``_stage_state``, ``_sample_out``), in the same order,
the held commands evaluated at each stage's time as ``ControlSystem.inputs_at`` does: the same
bits, without a Python call per right-hand side. ``tests/test_compiled.py`` checks them against
the Python loops bit for bit.

Used only when all of these hold, else the Python loops run as before: the shim is built for
this environment, numba is available, the AOT build (if in use) has these kernels, the backend's
``rhs`` is the fast closure (not overridden or replaced) on the model it was built for, its
aerodynamics source is the fused one (:class:`~boomdyn.sim.aerosource.AeroSource` without an
overriding ``fill_fext``), a wind (if any) compiles, the inputs are of the types the fast path
reads and the mode is given as the simulator gives it. Generic continuous controllers keep the
Python stage loop. ``BOOMDYN_NO_NATIVE=1`` turns them off.

The integrator meets them through a documented hook: a right-hand side ``fun`` may carry
``fun.compiled`` with ``step(solver, t, y, h_abs, min_step)`` (a step's attempts and step-size
control), ``stages(solver, t, y, h)`` and ``dense(solver)``
(:class:`boomdyn.numerics.integrators.Dop853`), which return None / False to leave the work to
the Python loop; the simulator's switching-function probes use ``f12x(solver, t, y)``.
"""

from __future__ import annotations

import math

import numpy as np

from boomdyn.base import jit
from boomdyn.base.jit import borrowing, njit
from boomdyn.dynamics.kinematics import I_L, I_PHI, I_THETA, I_THETA_T
from boomdyn.numerics.integrators import (
    ACCEPTED,
    COLLAPSED,
    MAX_FACTOR,
    MIN_FACTOR,
    MIN_STEP,
    NON_FINITE,
    SAFETY,
    Dense,
    Dop853,
    Rk45,
    _dense_eval,
    _error_norm,
    _grid_needs_dense,
    _grid_rows,
    _rms_error_norm,
    _stage_state,
)
from boomdyn.numerics.roots import NonFiniteError, _finite, brent_next_kernel
from boomdyn.sim.aerosource import _coupled_kernel, _coupled_kernel_fused
from boomdyn.sim.hybrid import _hermite_positive
from boomdyn.sim.plant import _assemble_dy, _assemble_static, _sample_out, _split

# the shim's C functions, for numba (set by __boomdyn_jit_globals__ when a kernel here is
# compiled; an ahead-of-time build resolves them when its module loads, after the shim is
# loaded globally: boomdyn.base.jit._load_aot); never called from Python
bd_fk = bd_aba = bd_minv = bd_rnea = None


def __boomdyn_jit_globals__() -> dict:
    """The external C functions the kernels here call (numba's types), registered with the
    JIT (:func:`boomdyn.base.jit.jit_dispatcher` asks for them before compiling)."""
    from numba import types

    from boomdyn.base import native

    native.register_for_jit()
    i, c, void = types.intp, types.int64, types.void
    return dict(
        bd_fk=types.ExternalFunction("bd_fk", void(c, i, i)),
        bd_aba=types.ExternalFunction("bd_aba", void(c, i, i, i)),
        bd_minv=types.ExternalFunction("bd_minv", void(c, i)),
        bd_rnea=types.ExternalFunction("bd_rnea", void(c, i, i, i)),
    )


@njit
@borrowing
def _right_hand_side(
    y, dy, t, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """The Pinocchio backend's right-hand side at (t, y) on its fast path (``plant._make_rhs``)
    into ``dy``; returns F12x [N]. First the held commands at t, as
    ``ControlSystem.inputs_at``: hold j writes channel HI[j] of u, clip(d_k + r_k (t - t_k), lo,
    hi) with HD[j] = (d_k, r_k, t_k, lo, hi); then the aerodynamics, in still air or (``wind``)
    in the fused wind's field (TC, WS, WP, TS: ``AeroSource._fused_terms``); the moving EB's
    friction is paper Eq. 14."""
    for j in range(HI.shape[0]):
        d = HD[j, 0] + HD[j, 1] * (t - HD[j, 2])
        u[HI[j]] = HD[j, 4] if d > HD[j, 4] else (HD[j, 3] if d < HD[j, 3] else d)
    _split(y, ip, qp, vp, il, static)
    bd_fk(ctx, qp.ctypes.data, vp.ctypes.data)
    X[0] = qp[il]
    X[1] = vp[il]
    if wind:
        _coupled_kernel_fused(
            R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R, p_TN_T, u, G, f1, f2, f3, t, X, K, PB,
            xg, wg, PR, buf, PWV, r_R, TC, WS, WP, TS,
        )  # fmt: skip
    else:
        _coupled_kernel(
            R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3
        )
    if static:
        bd_aba(ctx, qp.ctypes.data, vp.ctypes.data, zero6.ctypes.data)
        bd_minv(ctx, qp.ctypes.data)
        return -_assemble_static(y, ddq, Minv, perm, il, dy)
    tau_l = -direction * F0 - Fk * vp[il]
    tau[il] = tau_l
    bd_aba(ctx, qp.ctypes.data, vp.ctypes.data, tau.ctypes.data)
    _assemble_dy(y, ddq, perm, False, dy)
    return -tau_l


@njit
@borrowing
def _stages_loop(
    y, f, t, h, K_st, A, B, C, n_st, ys, y_new, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """``Dop853._rk_step``'s loop: K_st[0] = f, the stages 1 ... n_st - 1 at t + C[s] h, y_new
    and K_st[n_st] = f(t + h, y_new); returns F12x of the last."""
    for i in range(f.shape[0]):  # K_st[0] = f, element by element (no temporary)
        K_st[0, i] = f[i]
    for s in range(1, n_st):
        _stage_state(y, K_st, A[s], s, h, ys)
        _right_hand_side(
            ys, K_st[s], t + C[s] * h, static, direction, F0, Fk, HI, HD, wind,
            ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R,
            omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS,
            WP, TS,
        )  # fmt: skip
    _stage_state(y, K_st, B, n_st, h, y_new)
    return _right_hand_side(
        y_new, K_st[n_st], t + h, static, direction, F0, Fk, HI, HD, wind,
        ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R,
        omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
    )  # fmt: skip


@njit
@borrowing
def _attempts_loop(
    y, f, t, h_abs, t_bound, min_step, exponent, dop, E5, E3, E, rtol, atol, out,
    K_st, A, B, C, n_st, ys, y_new, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """``Dop853._attempts``: attempts of :func:`_stages_loop` from (t, y) with step h_abs until
    one is accepted, with the method's error norm (``dop``: DOP853's 5th/3rd-order one, else
    RK45's RMS one) and scipy's step-size control, the same operations in the same order.
    Returns ACCEPTED, COLLAPSED or NON_FINITE; out = (t_new, h, h_abs, F12x, attempts) of the
    last attempt (h_abs: the next step's when accepted)."""
    rejected = False
    attempts = 0
    t_new, h, f12, code = t, 0.0, 0.0, ACCEPTED
    while True:
        if h_abs < min_step:
            code = COLLAPSED
            break
        t_new = min(t + h_abs, t_bound)
        h = t_new - t
        h_abs = abs(h)
        f12 = _stages_loop(
            y, f, t, h, K_st, A, B, C, n_st, ys, y_new, static, direction, F0, Fk, HI, HD, wind,
            ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R,
            omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS,
            WP, TS,
        )  # fmt: skip
        attempts += 1
        if dop:
            err = _error_norm(K_st, E5, E3, h, y, y_new, rtol, atol)
        else:
            err = _rms_error_norm(K_st, E, h, y, y_new, rtol, atol)
        if not math.isfinite(err):
            if h_abs > max(MIN_STEP, 1e-9 * abs(t)):
                h_abs *= 0.1
                rejected = True
                continue
            code = NON_FINITE
            break
        if err < 1.0:
            factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err**exponent)
            if rejected:
                factor = min(1.0, factor)
            h_abs = h_abs * factor
            break
        h_abs *= max(MIN_FACTOR, SAFETY * err**exponent)
        rejected = True
    out[0], out[1], out[2], out[3], out[4] = t_new, h, h_abs, f12, attempts
    return code


@njit
@borrowing
def _dense_loop(
    y_old, K_st, A_extra, C_extra, s0, t_old, h, ys, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """``Dop853.dense_output``'s extra stages s0, s0 + 1, ... at t_old + C_extra[k] h; returns
    F12x of the last."""
    f12 = 0.0
    for k in range(A_extra.shape[0]):
        _stage_state(y_old, K_st, A_extra[k], s0 + k, h, ys)
        f12 = _right_hand_side(
            ys, K_st[s0 + k], t_old + C_extra[k] * h, static, direction, F0, Fk, HI, HD, wind,
            ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R,
            omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS,
            WP, TS,
        )  # fmt: skip
    return f12


@njit
@borrowing
def _steps_loop(
    y, f, y_old, tv, iv, E5, E3, K_ext, A, B, C, n_st, A_extra, C_extra, ys, y_new, out5, Hs,
    gth, genv, R_t, R_h, R_yold, R_y, R_f, R_K0, R_K, R_dense, cache_y, cache_dy,
    static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """DOP853 steps of a run segment, each as ``Run.integrate_segment`` takes it (``Dop853.step``
    with its attempts compiled, ``Run.take_step``'s checks, the guards and the switching
    function at the step's end, ``Run.guard_hits``' tests, ``Run.record_until``'s interpolant),
    for as long as the steps are *clean*: no guard or switching function crossed, no probe or
    search needed inside, not the segment's last step, no run guard hit. A clean step is kept
    in the R_* rows (its grid samples are taken afterwards, :func:`_grid_rows`); the first step
    that is not clean is left committed for Python to finish (status 1), an attempt failure is
    left uncommitted (status 2); at most ``iv[6]`` clean steps (status 0).

    ``tv``: t, h_abs, t_bound, rtol, atol, exponent, the run's minimum step, g_sw_old, F0,
    the moving direction, the grid step; out: t_old, h, F12x of the last stage, the cache's t
    and F12x, the failed attempt's h_abs. ``iv``: steps, max steps, switching function (0 none,
    1 static, 2 moving), envelope (0/1), next grid index, grid size, capacity; out: clean steps,
    status, right-hand sides, attempts' code, cache written (0/1). ``gth``: the singularity
    guards' and the envelope's limits (``hybrid.Guards``), ``genv`` their values at the start
    (updated); ``Hs`` the cubic Hermite basis at the probe points (``hybrid._H``)."""
    n, calls, status, cache_set = 0, 0, 0, 0
    steps, max_steps, sw_kind, has_env = iv[0], iv[1], iv[2], iv[3]
    k_grid, n_grid, cap = iv[4], iv[5], iv[6]
    t_bound, rtol, atol, exponent, min_run = tv[2], tv[3], tv[4], tv[5], tv[6]
    g_old, F0g, s, dt = tv[7], tv[8], tv[9], tv[10]
    n_env = 8 if has_env else 3
    n_y = y.shape[0]
    K_st = K_ext[: n_st + 1]  # the step's stages (DOP853's error norm sums over these rows)
    while n < cap:
        t = tv[0]
        if t >= t_bound:  # Dop853.step's finished branch: Python's
            break
        min_step = max(10.0 * abs(np.nextafter(t, np.inf) - t), MIN_STEP)
        h_abs = max(tv[1], min_step)
        code = _attempts_loop(
            y, f, t, h_abs, t_bound, min_step, exponent, True, E5, E3, E5, rtol, atol, out5,
            K_st, A, B, C, n_st, ys, y_new, static, direction, F0, Fk, HI, HD, wind,
            ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R,
            omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS,
            WP, TS,
        )  # fmt: skip
        t_new, h, h_next, f12, attempts = out5[0], out5[1], out5[2], out5[3], int(out5[4])
        calls += n_st * attempts
        if attempts:  # the cache as the last attempt's stages leave it
            cache_set = 1
            tv[14], tv[15] = t + h, f12
            for i in range(n_y):
                cache_y[i], cache_dy[i] = y_new[i], K_st[n_st, i]
        if code != ACCEPTED:
            status, tv[16], iv[10] = 2, h_next, code
            break
        for i in range(n_y):  # committed, as Dop853.step
            y_old[i], y[i], f[i] = y[i], y_new[i], K_st[n_st, i]
        tv[0], tv[1], tv[11], tv[12], tv[13] = t_new, h_next, t, h, f12
        status = 1  # unless it proves clean below
        finite = True
        for i in range(n_y):
            finite = finite and math.isfinite(y[i])
        if not finite or steps + 1 > max_steps or t_new >= t_bound or h_next < min_run:
            break  # Run.take_step's checks (and a finishing step): Python's
        if t + h != t_new:  # the cache is not at (t_new, y_new): Python evaluates there
            break
        crossed = False
        for j in range(n_env):
            g_new_j = _guard(gth, y, j)
            crossed = crossed or (genv[j] > 0.0 and g_new_j <= 0.0)
        if crossed:
            break
        g_new = g_old
        if sw_kind:
            g_new = F0g - abs(f12) if sw_kind == 1 else s * y[6 + I_L]
            if g_old > 0.0:
                if g_new <= 0.0:
                    break
                if sw_kind == 1 and not min(g_old, g_new) > 0.15 * F0g:
                    break  # F0 - |F12x| near zero at an end: the probes inside (Python's)
                hh = t_new - t
                if sw_kind == 2 and not _hermite_positive(
                    g_old, hh * (s * K_st[0, 6 + I_L]), g_new, hh * (s * f[6 + I_L]),
                    Hs[0], Hs[1], Hs[2], Hs[3],
                ):  # fmt: skip
                    break
        status = 0  # clean: kept, its interpolant's stages where the grid needs them
        steps += 1
        need, k_grid = _grid_needs_dense(k_grid, t_new, dt, n_grid)
        R_t[n, 0], R_t[n, 1], R_h[n], R_dense[n] = t, t_new, h, need
        for i in range(n_y):
            R_yold[n, i], R_y[n, i], R_f[n, i], R_K0[n, i] = y_old[i], y[i], f[i], K_st[0, i]
        if need:
            s0 = n_st + 1
            f12e = _dense_loop(
                y_old, K_ext, A_extra, C_extra, s0, t, h, ys, static, direction, F0, Fk, HI,
                HD, wind, ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B,
                R_TR, v_N_R, omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K,
                PWV, r_R, TC, WS, WP, TS,
            )  # fmt: skip
            n_extra = A_extra.shape[0]
            calls += n_extra
            tv[14], tv[15] = t + C_extra[n_extra - 1] * h, f12e
            for i in range(n_y):
                cache_y[i], cache_dy[i] = ys[i], K_ext[s0 + n_extra - 1, i]
            for r in range(K_ext.shape[0]):
                for i in range(n_y):
                    R_K[n, r, i] = K_ext[r, i]
        for j in range(n_env):
            genv[j] = _guard(gth, y, j)
        g_old = g_new
        n += 1
    iv[0], iv[4], iv[7], iv[8], iv[9], iv[11] = steps, k_grid, n, status, calls, cache_set
    tv[7] = g_old


@njit
@borrowing
def _guard(gth, y, j):
    """Guard j of ``hybrid.Guards`` at y: the singularity guards (0-2), the envelope's (3-7)."""
    if j == 0:
        return gth[0] - abs(y[I_THETA_T])
    if j == 1:
        return y[I_THETA] - gth[1]
    if j == 2:
        return gth[2] - y[I_THETA]
    if j == 3:
        return y[I_L] - gth[3]
    if j == 4:
        return gth[4] - y[I_L]
    if j == 5:
        return y[I_THETA] - gth[5]
    if j == 6:
        return gth[6] - y[I_THETA]
    return gth[7] - abs(y[I_PHI])


@njit
@borrowing
def _probe_loop(
    T, F, y_old, t_old, h, Yk, f12, dy, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """The switching function's probes inside a step: per time T[k], the step's DOP853
    interpolant (F, y_old, t_old, h: ``Dense.__call__``) into Yk[k] and F12x of a right-hand
    side there into f12[k] (``Run.rhs_f12x`` of each, in order)."""
    for k in range(T.shape[0]):
        _dense_eval(F, y_old, (T[k] - t_old) / h, Yk[k])
        f12[k] = _right_hand_side(
            Yk[k], dy, T[k], static, direction, F0, Fk, HI, HD, wind,
            ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R,
            omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS,
            WP, TS,
        )  # fmt: skip


@njit
@borrowing
def _sw_root_loop(
    a, b, xtol, rtol, maxiter, F0g, F, y_old, t_old, h, yk, out, dy, static, direction, F0, Fk,
    HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """:func:`boomdyn.numerics.roots.brent` (the same operations, in the same order) on the
    switching function along a step's DOP853 interpolant (F, y_old, t_old, h): at t,
    F0g - |F12x| of a right-hand side at ``dense(t)`` when static, ``direction u6`` when
    moving (``Run.g_sw_at``; F0g the switching function's breakaway force). Returns a status:
    0 root ``out[0]``; 1 a non-finite value ``out[2]`` at ``out[1]`` (``out[3]``: 0 f(a),
    1 f(b), 2 f(x)); 2 f(a) ``out[1]`` and f(b) ``out[2]`` of one sign; 3 no convergence, last
    iterate ``out[1]``. ``out[4]``: right-hand sides evaluated."""
    args = (ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R)
    args2 = (omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R)
    n = 0
    fa = _g_sw(a, F0g, F, y_old, t_old, h, yk, dy, static, direction, F0, Fk, HI, HD, wind,
               args, args2, TC, WS, WP, TS)  # fmt: skip
    n += 1
    if not math.isfinite(fa):
        out[1], out[2], out[3], out[4] = a, fa, 0.0, n
        return 1
    fb = _g_sw(b, F0g, F, y_old, t_old, h, yk, dy, static, direction, F0, Fk, HI, HD, wind,
               args, args2, TC, WS, WP, TS)  # fmt: skip
    n += 1
    out[4] = n
    if not math.isfinite(fb):
        out[1], out[2], out[3] = b, fb, 1.0
        return 1
    if fa == 0.0:
        out[0] = a
        return 0
    if fb == 0.0:
        out[0] = b
        return 0
    if (fa > 0.0) == (fb > 0.0):
        out[1], out[2] = fa, fb
        return 2
    c, fc = a, fa
    d = e = b - a
    for _ in range(maxiter):
        done, a, b, c, fa, fb, fc, d, e = brent_next_kernel(a, b, c, fa, fb, fc, d, e, xtol, rtol)
        if done:
            out[0] = b
            return 0
        fb = _g_sw(b, F0g, F, y_old, t_old, h, yk, dy, static, direction, F0, Fk, HI, HD, wind,
                   args, args2, TC, WS, WP, TS)  # fmt: skip
        n += 1
        out[4] = n
        if not math.isfinite(fb):
            out[1], out[2], out[3] = b, fb, 2.0
            return 1
    out[1] = b
    return 3


@njit
@borrowing
def _g_sw(t, F0g, F, y_old, t_old, h, yk, dy, static, direction, F0, Fk, HI, HD, wind, args,
          args2, TC, WS, WP, TS):  # fmt: skip
    """``Run.g_sw_at(t, dense(t))``: the interpolant into yk, a right-hand side there, the
    switching function (``hybrid.switching_function``)."""
    _dense_eval(F, y_old, (t - t_old) / h, yk)
    (ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R) = args
    (omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R) = args2
    f12 = _right_hand_side(
        yk, dy, t, static, direction, F0, Fk, HI, HD, wind, ip, il, perm, ctx, qp, vp, tau,
        zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R, X, u, PB, xg, wg, PR, G,
        buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
    )  # fmt: skip
    if static:
        return F0g - abs(f12)
    return direction * yk[6 + I_L]


@njit
@borrowing
def _sample_loop(
    T, Y, static, direction, controls, F0, Fk, HI, HD, wind, dy, nl, f12x, p,
    R_eb, R_r, F23_R, f12_B, p_NR_R,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """``PinocchioBackend.loads_at``'s loop: per sample k, the six channels into u, the
    right-hand side at (T[k], Y[k]), the RNEA joint wrenches at its accelerations and row k of
    the loads (``plant._sample_out``)."""
    for k in range(Y.shape[0]):
        for i in range(6):
            u[i] = controls[k, i]
        _right_hand_side(
            Y[k, :12], dy, T[k], static[k], direction[k], F0, Fk, HI, HD, wind,
            ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R,
            omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS,
            WP, TS,
        )  # fmt: skip
        bd_rnea(ctx, qp.ctypes.data, vp.ctypes.data, ddq.ctypes.data)
        _sample_out(R_eb, R_r, F23_R, f12_B, p_TN_T, p_NR_R, k, nl, f12x, p)


# ------------------------------------------------------------------ the entries from Python
# Each loop above is compiled without reference counting (boomdyn.base.jit.borrowing): an entry
# called from Python (and exported by an AOT build, which counts references) makes one call of it,
# so that the arrays are counted once per call from Python, not once per right-hand side.


@njit
def _rhs(
    y, dy, t, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """:func:`_right_hand_side`, the entry called from Python (the switching function's probes)."""
    return _right_hand_side(
        y, dy, t, static, direction, F0, Fk, HI, HD, wind, ip, il, perm, ctx, qp, vp, tau,
        zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R, X, u, PB, xg, wg, PR, G,
        buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
    )  # fmt: skip


@njit
def _rk_stages(
    y, f, t, h, K_st, A, B, C, n_st, ys, y_new, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """:func:`_stages_loop`, the entry called from Python (a step whose attempts are left to
    Python)."""
    return _stages_loop(
        y, f, t, h, K_st, A, B, C, n_st, ys, y_new, static, direction, F0, Fk, HI, HD, wind,
        ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R,
        omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP,
        TS,
    )  # fmt: skip


@njit
def _rk_attempts(
    y, f, t, h_abs, t_bound, min_step, exponent, dop, E5, E3, E, rtol, atol, out,
    K_st, A, B, C, n_st, ys, y_new, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """:func:`_attempts_loop`, the entry called from Python (``CompiledStages.step``)."""
    return _attempts_loop(
        y, f, t, h_abs, t_bound, min_step, exponent, dop, E5, E3, E, rtol, atol, out, K_st, A,
        B, C, n_st, ys, y_new, static, direction, F0, Fk, HI, HD, wind, ip, il, perm, ctx, qp,
        vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R, X, u, PB, xg, wg,
        PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
    )  # fmt: skip


@njit
def _dense_stages(
    y_old, K_st, A_extra, C_extra, s0, t_old, h, ys, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """:func:`_dense_loop`, the entry called from Python (``CompiledStages.dense``)."""
    return _dense_loop(
        y_old, K_st, A_extra, C_extra, s0, t_old, h, ys, static, direction, F0, Fk, HI, HD,
        wind, ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R,
        omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP,
        TS,
    )  # fmt: skip


@njit
def _probes(
    T, F, y_old, t_old, h, Yk, f12, dy, static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """:func:`_probe_loop`, the entry called from Python (``CompiledStages.f12x_on``)."""
    _probe_loop(
        T, F, y_old, t_old, h, Yk, f12, dy, static, direction, F0, Fk, HI, HD, wind, ip, il,
        perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R, X,
        u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
    )  # fmt: skip


@njit
def _sw_root(
    a, b, xtol, rtol, maxiter, F0g, F, y_old, t_old, h, yk, out, dy, static, direction, F0, Fk,
    HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """:func:`_sw_root_loop`, the entry called from Python (``CompiledStages.sw_root``)."""
    return _sw_root_loop(
        a, b, xtol, rtol, maxiter, F0g, F, y_old, t_old, h, yk, out, dy, static, direction, F0,
        Fk, HI, HD, wind, ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B,
        R_TR, v_N_R, omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R,
        TC, WS, WP, TS,
    )  # fmt: skip


@njit
def _steps(
    y, f, y_old, tv, iv, E5, E3, K_ext, A, B, C, n_st, A_extra, C_extra, ys, y_new, out5, Hs,
    gth, genv, R_t, R_h, R_yold, R_y, R_f, R_K0, R_K, R_dense, cache_y, cache_dy,
    static, direction, F0, Fk, HI, HD, wind,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """:func:`_steps_loop`, the entry called from Python (``FusedSteps.take``)."""
    _steps_loop(
        y, f, y_old, tv, iv, E5, E3, K_ext, A, B, C, n_st, A_extra, C_extra, ys, y_new, out5,
        Hs, gth, genv, R_t, R_h, R_yold, R_y, R_f, R_K0, R_K, R_dense, cache_y, cache_dy,
        static, direction, F0, Fk, HI, HD, wind, ip, il, perm, ctx, qp, vp, tau, zero6, ddq,
        Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2,
        f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
    )  # fmt: skip


@njit
def _sample_loads(
    T, Y, static, direction, controls, F0, Fk, HI, HD, wind, dy, nl, f12x, p,
    R_eb, R_r, F23_R, f12_B, p_NR_R,
    ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB, omega_TB_B, R_TR, v_N_R, omega_TR_R,
    X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T, K, PWV, r_R, TC, WS, WP, TS,
):  # fmt: skip
    """:func:`_sample_loop`, the entry called from Python (:func:`sample_loads`)."""
    return _sample_loop(
        T, Y, static, direction, controls, F0, Fk, HI, HD, wind, dy, nl, f12x, p, R_eb, R_r,
        F23_R, f12_B, p_NR_R, ip, il, perm, ctx, qp, vp, tau, zero6, ddq, Minv, R_TB,
        omega_TB_B, R_TR, v_N_R, omega_TR_R, X, u, PB, xg, wg, PR, G, buf, f1, f2, f3, p_TN_T,
        K, PWV, r_R, TC, WS, WP, TS,
    )  # fmt: skip


# ------------------------------------------------------------------ when and how they are used
_KERNELS = (_rk_attempts, _dense_stages, _sample_loads)


def _optional(kernel):
    """``kernel`` for a direct call, or None where an AOT build in use does not export it (its
    workload never called it from Python: compiled into its callers only); then the Python
    loop runs, never numba's JIT."""
    return jit.direct(kernel) if not jit.aot_in_use() or jit.aot_exported(kernel) else None


_AVAILABLE: list = []


def available() -> bool:
    """Whether the compiled loops can run in this process: the shim is built and loads, numba is
    there, and an AOT build in use has the loops (a build made without the shim lacks them: then
    the Python loops run, rather than numba compiling them at the first step)."""
    if not _AVAILABLE:
        from boomdyn.base import native

        ok = jit.HAVE_NUMBA and native.available()
        if ok and jit.aot_in_use():
            ok = all(jit.aot_exported(k) for k in _KERNELS)
        _AVAILABLE.append(ok)
    return _AVAILABLE[0]


def _float_vector(x, n: int):
    return (
        type(x) is np.ndarray
        and x.dtype == np.float64
        and x.ndim == 1
        and x.shape[0] >= n
        and x.flags.writeable
    )


_NO_HOLDS = (np.zeros(0, np.int64), np.zeros((0, 5)))
_NOT_A_MODE = object()  # is no sample's mode
_NO_E = np.zeros(0)  # the error-norm table a method does not use
#: the solvers whose attempts :func:`_rk_attempts` makes: True for DOP853's error norm
_METHODS = {Dop853: True, Rk45: False}
#: the Python right-hand side's F12x type when moving (-tau_l: a numpy float); static: a float
_F8 = np.float64
_DIRECTIONS = (int, float, np.float64)


def _plain_mode(mode):
    """(static, direction) of an EB mode the compiled right-hand side treats as the Python one
    does -- ("static", anything) or ("moving", an int or float) -- else (None, None): the
    Python loop's turn (it raises, or computes with another number type)."""
    if type(mode) is not tuple or len(mode) < 1:
        return None, None
    if mode[0] == "static":
        return True, 0.0  # the direction is not read when static
    if mode[0] == "moving" and len(mode) >= 2 and type(mode[1]) in _DIRECTIONS:
        return False, float(mode[1])
    return None, None


def bound_arguments(be, inputs):
    """(context, wind, the arguments the loops pass on to :func:`_right_hand_side`) of backend
    ``be`` with ``inputs``; the arguments hold the context's address, valid while the context (a
    capsule) lives: whoever passes them holds it. None where the compiled loops may not stand in
    for ``be.rhs``: another right-hand side (a subclass, a replaced method, a swapped model), no
    fused source (none, a subclass overriding ``fill_fext``, a wind whose sources do not
    compile), or inputs of other types than the fast path reads."""
    from boomdyn.base import native
    from boomdyn.sim.aerosource import AeroSource

    aero, wind = be.aero, inputs.wind
    if not available() or getattr(be, "rhs", None) is not getattr(be, "_rhs", None):
        return None
    h = be._hot
    if be.model is not h.coupled:  # a model swapped in: the closure still reads the first one
        return None
    if aero is None or not aero._fused or type(aero).fill_fext is not AeroSource.fill_fext:
        return None
    if wind is not None and getattr(wind, "compiled", None) is None:
        return None
    G = inputs.augmentation if inputs.augmentation is not None else aero.receiver.G
    if not (_float_vector(inputs.u, 7) and _float_vector(G, 5)):
        return None
    h.bind_aero(aero)
    if getattr(be, "_shim", None) is None:  # (context, address): freed with the backend
        be._shim = native.bind(h.M, h.D, h.fext)
    ctx, address = be._shim
    if wind is None:  # the same types as a wind's (one exported signature), never read
        terms = (np.zeros((4, 1)), np.zeros((0, 7)), np.zeros(7), np.zeros((0, 5)))
    else:
        terms = aero._fused_terms(wind)
    return ctx, wind is not None, (
        h.ip, h.il, h.perm, address, h.qp, h.vp, h.tau, h.zero6, h.ddq, h.Minv,
        *h.kin_views, h.X, inputs.u, *h.aero_consts, G, h.buf, *h.fext6, h.p_TN_T, h.K,
        h.PWV, h.r_R, *terms,
    )  # fmt: skip


def _as_python(sc, f12x):
    """F12x [N] of a compiled right-hand side as the Python one returns it: a float when the EB
    is static (``sc[0]``), a numpy float when moving (-tau_l)."""
    return f12x if sc[0] else _F8(f12x)


def _all_float(*xs) -> bool:
    """Every one a Python float (what the Python loop keeps as such; a numpy float there would
    stay one in the solver's state, where the compiled loop hands back floats)."""
    return all(type(x) is float for x in xs)


def _holds(holds):
    """(channels, (d_k, r_k, t_k, lo, hi) per hold) of the sampled holds now."""
    if not holds:
        return _NO_HOLDS
    HI = np.array([h.index for h in holds], dtype=np.int64)
    HD = np.array([(h.d_k, h.r_k, h.t_k, h.lo, h.hi) for h in holds], dtype=float)
    return HI, HD


class CompiledStages:
    """``fun.compiled`` of a run's right-hand side with sampled inputs (fixed, or held commands
    slewing: ``holds``; see the module docstring): a step's attempts and stages (DOP853, RK45),
    DOP853's interpolant stages and single right-hand sides for the switching function's
    probes, with the backend's right-hand side compiled in. ``mode_of()`` gives the run's
    current EB mode; ``cache`` is the run's last-evaluation cache, left as the Python loop leaves
    it (the last stage's t, y, dy and F12x)."""

    def __init__(self, be, inputs, bound, mode_of, cache, holds=()):
        self.be, self.inputs, self.mode_of = be, inputs, mode_of
        self.cache, self.holds = cache, holds
        self._ctx, self.wind, self.args = bound  # the context lives as long as these stages
        self.bound_to = (be.aero, be.aero.boom.P, be.aero.receiver.P, inputs.wind)
        self.friction_of = be._hot.coupled
        self._packed = (None, 0, _NO_HOLDS)  # (solver, its segment, the holds packed for it)
        self._attempts, self._dense = jit.direct(_rk_attempts), jit.direct(_dense_stages)
        self._out = np.empty(5)
        # one step's stages (a step the attempts decline) and one right-hand side (the
        # switching function's probes): where a build does not export them, the Python ones
        self._stages, self._rhs = _optional(_rk_stages), _optional(_rhs)
        self._probes, self._sw_root = _optional(_probes), _optional(_sw_root)
        self._root_out = np.empty(5)
        self._dy = np.empty(12)

    def _scalars(self, solver):
        """(static, direction, F0, Fk, HI, HD, wind) now, or None where the Python loop must run:
        the source or wind bound is no longer the one in use, or the mode is not one the loops
        know. The holds are packed once per solver segment: they change only at the controller
        samples and slew arrivals that end a segment (``ControlSystem.next_boundary``)."""
        aero, (a0, PB, PR, w0) = self.be.aero, self.bound_to
        if aero is not a0 or aero.boom.P is not PB or aero.receiver.P is not PR:
            return None
        if self.inputs.wind is not w0:
            return None
        static, direction = _plain_mode(self.mode_of())
        if static is None:
            return None
        fr = self.friction_of.friction
        solver_of, segment, (HI, HD) = self._packed
        if solver_of is not solver or segment != solver.segment:
            HI, HD = _holds(self.holds)
            self._packed = solver, solver.segment, (HI, HD)
        return static, direction, float(fr.F0), float(fr.Fk), HI, HD, self.wind

    def _leave_cache(self, t, y, dy, f12x) -> None:
        c = self.cache
        c["f12x"], c["t"] = f12x, t
        c["y"][:] = y
        c["dy"][:] = dy

    def stages(self, solver, t, y, h):
        """``solver._rk_step(t, y, h)``: (y_new, f_new), or None (the Python loop's turn)."""
        sc = self._scalars(solver) if self._stages is not None else None
        if sc is None:
            return None
        n, K = solver.n_stages, solver.K
        y_new = np.empty_like(y)
        f12x = self._stages(
            y, solver.f, float(t), float(h), K, solver.A, solver.B, solver.C, n, solver._ys,
            y_new, *sc, *self.args,
        )  # fmt: skip
        self.be.calls += n
        self._leave_cache(t + h, y_new, K[n], _as_python(sc, f12x))
        return y_new, K[n].copy()

    def step(self, solver, t, y, h_abs, min_step):
        """``solver._attempts(t, y, h_abs, min_step)`` compiled, or None (the Python loop's
        turn: another solver class, a bound or time that is no float, an unknown mode)."""
        method = _METHODS.get(type(solver))
        if method is None or not _all_float(t, h_abs, min_step, solver.t_bound):
            return None
        sc = self._scalars(solver)
        if sc is None:
            return None
        n, K, out = solver.n_stages, solver.K, self._out
        E5, E3, E = (solver.E5, solver.E3, _NO_E) if method else (_NO_E, _NO_E, solver.E)
        y_new = np.empty_like(y)
        code = self._attempts(
            y, solver.f, t, h_abs, solver.t_bound, min_step, -1 / (solver._order + 1),
            method, E5, E3, E, solver.rtol, solver.atol, out, K, solver.A, solver.B, solver.C,
            n, solver._ys, y_new, *sc, *self.args,
        )  # fmt: skip
        t_new, h, h_abs, f12x, attempts = out.tolist()
        self.be.calls += n * int(attempts)
        if attempts:  # as the last attempt's stages left it
            self._leave_cache(t + h, y_new, K[n], _as_python(sc, f12x))
        if code != ACCEPTED:
            return code, None, None, h_abs, None, None
        return code, t_new, h, h_abs, y_new, K[n].copy()

    def f12x(self, solver, t, y):
        """F12x [N] of a fresh right-hand side at (t, y) (``Run.rhs_f12x``: the switching
        function's probes and root search on the dense output), or None (the Python one's turn).
        The run's last-evaluation cache is left alone, as the Python call leaves it."""
        sc = self._scalars(solver) if self._rhs is not None else None
        if sc is None or not _float_vector(y, 12):
            return None
        f12x = self._rhs(y, self._dy, float(t), *sc, *self.args)
        self.be.calls += 1
        return _as_python(sc, f12x)

    def f12x_on(self, solver, dense, ts):
        """(Y, F12x) of fresh right-hand sides at each time of ``ts`` on the step's DOP853
        interpolant ``dense``: Y[k] = dense(ts[k]) and :meth:`f12x` there, in order, in one call
        (``Run.g_sw_on``: the probes inside a step); or None (the Python one's turn). The
        run's last-evaluation cache is left alone, as the single probes leave it."""
        got = self._interpolant(solver, dense) if self._probes is not None else None
        if got is None:
            return None
        sc, F, y_old, t_old, h = got
        T = np.array(ts, dtype=float)
        Y, f12x = np.empty((len(T), y_old.shape[0])), np.empty(len(T))
        self._probes(T, F, y_old, t_old, h, Y, f12x, self._dy, *sc, *self.args)
        self.be.calls += len(T)
        return Y, [_as_python(sc, f) for f in f12x.tolist()]

    def _interpolant(self, solver, dense):
        """(the scalars, F, y_old, t_old, h) of ``dense``, a DOP853 interpolant of float64
        arrays, or None (the Python one's turn)."""
        sc = self._scalars(solver)
        if sc is None or type(dense) is not Dense or not _float_vector(dense.y_old, 12):
            return None
        if not (type(dense.F) is np.ndarray and dense.F.dtype == np.float64):
            return None
        return sc, dense.F, dense.y_old, float(dense.t_old), float(dense.h)

    def sw_root(self, solver, dense, a, b, F0, xtol, rtol, maxiter=100):
        """``brent(g, a, b, xtol=xtol, rtol=rtol, maxiter=maxiter)`` of the switching function
        along ``dense`` (``Run.g_sw_at(t, dense(t))``, breakaway force F0) in one call: the same
        root, right-hand side count and errors; or None (the Python one's turn)."""
        got = self._interpolant(solver, dense) if self._sw_root is not None else None
        if got is None or not _all_float(xtol, rtol) or type(maxiter) is not int:
            return None
        sc, F, y_old, t_old, h = got
        a, b = _finite(a, "the bracket end a", a), _finite(b, "the bracket end b", b)
        out, yk = self._root_out, np.empty(y_old.shape[0])
        status = self._sw_root(
            a, b, xtol, rtol, maxiter, float(F0), F, y_old, t_old, h, yk, out, self._dy, *sc,
            *self.args,
        )  # fmt: skip
        root, x, v, what, calls = out.tolist()
        self.be.calls += int(calls)
        if status == 1:
            what = ("f(a)", "f(b)", "f(x)")[int(what)]
            raise NonFiniteError(f"brent: {what} = {v!r} at x = {x!r} is not finite")
        if status == 2:
            raise ValueError(f"f(a) = {x:g} and f(b) = {v:g} must have opposite signs")
        if status == 3:
            raise RuntimeError(
                f"brent: no convergence in {maxiter} evaluations (last iterate {x!r})"
            )
        return root

    def dense(self, solver) -> bool:
        """The interpolant's extra stages into ``solver.K_ext``; False: the Python loop's turn."""
        sc = self._scalars(solver)
        if sc is None:
            return False
        K, h, s0 = solver.K_ext, float(solver.h_previous), solver.n_stages + 1
        t_old, C = float(solver.t_old), solver.C_EXTRA
        f12x = self._dense(
            solver.y_old, K, solver.A_EXTRA, C, s0, t_old, h, solver._ys, *sc, *self.args
        )
        n_extra = K.shape[0] - s0
        self.be.calls += n_extra
        self._leave_cache(t_old + C[n_extra - 1] * h, solver._ys, K[-1], _as_python(sc, f12x))
        return True


class FusedSteps:
    """A run's clean DOP853 steps in compiled calls (:func:`_steps_loop`), with buffers for up to
    ``CAP`` steps a call; made by ``Run.start`` for a run whose inputs are fixed over the run
    (no held command, no continuous controller), with no progress callback, where the run's
    stages are compiled. :meth:`take` takes the clean steps (or returns None: the Python
    step's turn), :meth:`record` their grid samples."""

    CAP = 128  # clean steps a call (their rows: ~0.3 MB)

    def __init__(self, stages, guards_limits, has_env, max_steps, min_step, dt, n_grid):
        from boomdyn.sim.hybrid import _H

        self.stages = stages
        self._call = _optional(_steps)
        self._rows = _optional(_grid_rows)
        n, cap = 12, self.CAP
        self.tv, self.iv = np.zeros(17), np.zeros(12, np.int64)
        self.gth = np.array(guards_limits, dtype=float)
        self.has_env, self.n_env = int(has_env), 8 if has_env else 3
        self.max_steps, self.min_step, self.dt, self.n_grid = max_steps, min_step, dt, n_grid
        self.Hs = np.ascontiguousarray(np.array(_H, dtype=float))
        self.genv, self.out5 = np.zeros(8), np.zeros(5)
        self.y, self.f, self.y_old, self.y_new = (np.empty(n) for _ in range(4))
        self.R_t, self.R_h = np.empty((cap, 2)), np.empty(cap)
        self.R_yold, self.R_y, self.R_f, self.R_K0 = (np.empty((cap, n)) for _ in range(4))
        self.R_K = np.zeros((cap, 16, n))
        self.R_dense = np.zeros(cap, dtype=np.bool_)
        self.F, self.yk = np.empty((7, n)), np.empty(n)

    @property
    def usable(self) -> bool:
        return self._call is not None and self._rows is not None

    def take(self, solver, mode, g_sw_old, g_env_old, steps, next_k, F0, sw_on: bool):
        """Clean steps from the solver's state (its attempts, the interpolant stages the grid
        needs), the solver left at the last step taken; (clean steps, status, steps, g_sw_old,
        g_env_old) with status 0 (clean steps only), 1 (then a committed step
        Python finishes) or (2, code, h_abs) for a failed attempt; or None."""
        st = self.stages
        sc = st._scalars(solver) if type(solver) is Dop853 and len(solver.y) == 12 else None
        if sc is None or not _all_float(solver.t, solver.h_abs, solver.t_bound):
            return None
        tv, iv = self.tv, self.iv
        static, direction = sc[0], sc[1]
        tv[:11] = (
            solver.t, solver.h_abs, solver.t_bound, solver.rtol, solver.atol,
            -1 / (solver._order + 1), self.min_step, g_sw_old if sw_on else 0.0, float(F0),
            direction, self.dt,
        )  # fmt: skip
        sw = (1 if static else 2) if sw_on else 0
        iv[:7] = steps, self.max_steps, sw, self.has_env, next_k, self.n_grid, self.CAP
        iv[7:] = 0
        self.genv[: self.n_env] = g_env_old
        self.y[:], self.f[:] = solver.y, solver.f
        c = st.cache
        self._call(
            self.y, self.f, self.y_old, tv, iv, solver.E5, solver.E3, solver.K_ext, solver.A,
            solver.B, solver.C, solver.n_stages, solver.A_EXTRA, solver.C_EXTRA, solver._ys,
            self.y_new, self.out5, self.Hs, self.gth, self.genv, self.R_t, self.R_h,
            self.R_yold, self.R_y, self.R_f, self.R_K0, self.R_K, self.R_dense, c["y"], c["dy"],
            *sc, *st.args,
        )  # fmt: skip
        n, status, calls = int(iv[7]), int(iv[8]), int(iv[9])
        st.be.calls += calls
        if iv[11]:  # the last right-hand side's (t, F12x), as the Python loops leave them
            c["t"], c["f12x"] = float(tv[14]), _as_python(sc, float(tv[15]))
        if n or status == 1:  # committed to the last step taken, as Dop853.step leaves it
            solver.h_previous, solver.y_old, solver._dense = float(tv[12]), self.y_old.copy(), None
            solver.t_old, solver.t, solver.h_abs = float(tv[11]), float(tv[0]), float(tv[1])
            solver.y, solver.f = self.y.copy(), self.f.copy()
            solver.status = "finished" if solver.t >= solver.t_bound else "running"
        genv = tuple(self.genv[: self.n_env].tolist())
        head = (n, status, int(iv[0]), float(tv[7]), genv)
        if status == 2:
            return head[:1] + ((2, int(iv[10]), float(tv[16])),) + head[2:]
        return head

    def record(self, samples, n, D, k, held_u, mode):
        """The grid samples of the n clean steps just taken into ``samples`` (the rows
        ``Run.record_until`` writes for each, the same numbers: the interpolants' rows 3-6 by
        numpy, ``h * (D @ K)``, one stacked product); returns the next grid index."""
        idx = np.flatnonzero(self.R_dense[:n])
        F3 = self.R_h[idx, None, None] * np.matmul(D, self.R_K[idx])
        fidx = np.zeros(n, np.int64)
        fidx[idx] = np.arange(len(idx))
        t_last = float(self.R_t[n - 1, 1])
        k_max = min(self.n_grid, int((t_last + 1e-12 * max(1.0, t_last)) / self.dt) + 1)
        r0 = samples.n
        samples._grow(r0 + max(0, k_max - k + 2))  # a bound on the rows (+1 for rounding)
        k, r = self._rows(
            n, self.R_t, self.R_h, self.R_yold, self.R_y, self.R_f, self.R_K0, self.R_dense,
            F3, fidx, self.dt, k, self.n_grid, samples.t, samples.y, r0, self.F, self.yk,
        )  # fmt: skip
        samples.controls[r0:r] = held_u[:6]
        samples.mode.extend([mode] * (r - r0))
        samples.n = r
        return k


def compiled_stages(plant, mode_of, inputs, cache, holds=()):
    """A :class:`CompiledStages` for a run of ``plant`` whose right-hand side reads ``inputs``
    (with ``holds``, the run's sampled holds, slewing channels of it), or None."""
    be = plant.impl
    if plant.rhs is not getattr(be, "_rhs", None):  # the plant's rhs is not the fast closure
        return None
    bound = bound_arguments(be, inputs)
    return None if bound is None else CompiledStages(be, inputs, bound, mode_of, cache, holds)


def sample_loads(be, t, Y, modes, controls, inputs, nl, f12x, p):
    """``PinocchioBackend.loads_at`` in one compiled call; None where it may not stand in (see
    :func:`bound_arguments`) or the arrays are not the float64 tables it writes."""
    bound = bound_arguments(be, inputs)
    if bound is None or type(Y) is not np.ndarray or Y.dtype != np.float64 or Y.ndim != 2:
        return None
    if Y.shape[1] < 12 or len(t) != Y.shape[0] or len(modes) != Y.shape[0]:
        return None
    T = np.ascontiguousarray(t, dtype=float)
    controls = np.ascontiguousarray(controls, dtype=float)
    if controls.shape != (Y.shape[0], 6) or T.ndim != 1:
        return None
    n = Y.shape[0]
    static, direction = np.zeros(n, bool), np.zeros(n)
    md_prev, st, d = _NOT_A_MODE, None, None
    for k, md in enumerate(modes):
        if md is not md_prev:  # samples between events share their mode's object
            md_prev, (st, d) = md, _plain_mode(md)
        if st is None:  # a mode the Python loop refuses or reads otherwise: its turn, whole
            return None
        static[k], direction[k] = st, d
    m = be._hot.coupled  # be.model (bound_arguments declines another)
    fr = m.friction
    views = (m.v_R_eb, m.v_R_r, m.v_f_r, m.v_f_eb, m.geometry.p_NR_R)
    ctx, wind, args = bound  # ctx held until the call returns
    HI, HD = _NO_HOLDS
    jit.direct(_sample_loads)(
        T, Y, static, direction, controls, float(fr.F0), float(fr.Fk), HI, HD, wind,
        np.empty(12), nl, f12x, p, *views, *args,
    )  # fmt: skip
    return np.ones(n, dtype=bool)  # every sample evaluated (a mode it cannot take: None above)
