"""Lean embedded Runge-Kutta solvers for the simulator's hot loop.

- :class:`Dop853`: Dormand-Prince 8(5,3) (Hairer's DOP853), for free runs;
- :class:`Rk45`: Dormand-Prince 5(4), for runs whose steps are capped by a sampled controller
  (one 12-stage DOP853 step per 20 ms sample is far more accurate than asked; see benchmarks).

Same methods, coefficient tables, error norms, step-size control and first-step choice as scipy's
``DOP853`` and ``RK45`` (tables in :mod:`.rk_tables`); the stage arithmetic is compiled
(numba) and a solver restarts in place (a new segment after an event or a controller sample) without
being rebuilt. scipy's generic solvers spend about 12 us of Python per stage, as much as the coupled
model's whole right-hand side. Nothing here imports scipy (see :mod:`.roots` for why).
"""

from __future__ import annotations

import math

import numpy as np

from boomdyn.base.jit import njit
from boomdyn.numerics import rk_tables as _T

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
#: how a step's attempts ended (:func:`_attempts_loop`)
ACCEPTED, COLLAPSED, NON_FINITE = 0, 1, 2
#: smallest step [s]: nothing in the coupled system is faster than microseconds, so a step that
#: collapses below this is a failure (a singularity), reported at once instead of after ~1e5
#: ever-shorter steps down to scipy's 10-ulp floor
MIN_STEP = 1e-10


@njit
def min_step_at(t):
    """The smallest step from time t [s]: ten ulps of t, at least :data:`MIN_STEP`."""
    return max(10.0 * abs(np.nextafter(t, np.inf) - t), MIN_STEP)


@njit
def _stage_state(y, K, a, s, h, out):
    """out = y + h * sum_{j < s} a[j] K[j]."""
    n = y.shape[0]
    for i in range(n):
        acc = 0.0
        for j in range(s):
            acc += a[j] * K[j, i]
        out[i] = y[i] + h * acc


@njit
def _error_norm(K, E5, E3, h, y, y_new, rtol, atol):
    """DOP853's combined 5th/3rd order error norm (as scipy)."""
    n = y.shape[0]
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
        a5 = 0.0
        a3 = 0.0
        for j in range(K.shape[0]):
            a5 += K[j, i] * E5[j]
            a3 += K[j, i] * E3[j]
        a5 /= sc
        a3 /= sc
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


@njit
def _dense_eval(F, y_old, x, out):
    """DOP853 interpolant at x = (t - t_old) / h (scipy's Dop853DenseOutput)."""
    n = y_old.shape[0]
    m = F.shape[0]
    for i in range(n):
        out[i] = 0.0
    for k in range(m):
        f = F[m - 1 - k]
        fac = x if k % 2 == 0 else 1.0 - x
        for i in range(n):
            out[i] = (out[i] + f[i]) * fac
    for i in range(n):
        out[i] += y_old[i]


@njit
def _dense_head(y, y_old, f, K0, h, F):
    """Rows 0-2 of DOP853's interpolant coefficients (scipy's Dop853DenseOutput): dy = y -
    y_old, h K0 - dy, 2 dy - h (f + K0), element by element as numpy computes them."""
    for i in range(y.shape[0]):
        dy = y[i] - y_old[i]
        F[0, i] = dy
        F[1, i] = h * K0[i] - dy
        F[2, i] = 2.0 * dy - h * (f[i] + K0[i])


@njit
def _dense_grid(F, y_old, t_old, h, dt, k0, k1, out, r0):
    """:func:`_dense_eval` at the grid times k * dt, k0 <= k < k1, into rows r0... of out (the
    same operations as ``Dense.__call__`` for each)."""
    for k in range(k0, k1):
        _dense_eval(F, y_old, (k * dt - t_old) / h, out[r0 + k - k0])


@njit
def _grid_count(k, t_hi, dt, n_grid):
    """The end index of the grid samples a step takes in one call: k, k+1, ... strictly before
    t_hi and not within 1e-13 (relative, at least 1) of it."""
    lim = t_hi - 1e-13 * max(1.0, t_hi)
    while k <= n_grid and k * dt < lim:
        k += 1
    return k


@njit
def _grid_needs_dense(k, t_hi, dt, n_grid):
    """(whether ``Run.record_until(t_hi, solver, include_hi=True, y_hi)`` builds the step's
    interpolant, the next grid index after it): the samples in one call when two or more lie
    inside, then each one left up to t_hi (+1e-12) that is not within 1e-13 of t_hi."""
    k1 = _grid_count(k, t_hi, dt, n_grid)
    need = k1 - k >= 2
    if need:
        k = k1
    tol_hi, tol_at = 1e-12 * max(1.0, t_hi), 1e-13 * max(1.0, t_hi)
    while k <= n_grid and k * dt <= t_hi + tol_hi:
        if abs(k * dt - t_hi) > tol_at:
            need = True
        k += 1
    return need, k


@njit
def _grid_rows(
    n, R_t, R_h, R_yold, R_y, R_f, R_K0, R_dense, F3, fidx, dt, k, n_grid, T, Y, r, F, yk
):  # fmt: skip
    """The grid samples of n accepted DOP853 steps, each as ``Run.record_until(t_new, solver,
    include_hi=True, y_hi=y_new)`` records them (those strictly inside in one call, then each
    one left, the step's end state within 1e-13 of it): step i from R_t[i] = (t_old, t_new)
    with h = R_h[i], y_old, y_new, f_new and its first stage R_K0[i]; where R_dense[i], its
    interpolant's rows 3-6 are F3[fidx[i]] (``h * (D @ K)``, made by numpy) and rows 0-2
    ``_dense_head``'s. Rows from r into (T, Y); returns (next grid index, next row)."""
    for i in range(n):
        t_old, t_hi, h = R_t[i, 0], R_t[i, 1], R_h[i]
        hd = t_hi - t_old  # Dense.h
        if R_dense[i]:
            _dense_head(R_y[i], R_yold[i], R_f[i], R_K0[i], h, F)
            for a in range(F3.shape[1]):
                for j in range(F3.shape[2]):
                    F[3 + a, j] = F3[fidx[i], a, j]
        k1 = _grid_count(k, t_hi, dt, n_grid)
        if k1 - k >= 2:
            _dense_grid(F, R_yold[i], t_old, hd, dt, k, k1, Y, r)
            for j in range(k1 - k):
                T[r + j] = (k + j) * dt
            r += k1 - k
            k = k1
        tol_hi, tol_at = 1e-12 * max(1.0, t_hi), 1e-13 * max(1.0, t_hi)
        while k <= n_grid and k * dt <= t_hi + tol_hi:
            tk = k * dt
            if abs(tk - t_hi) <= tol_at:
                for j in range(Y.shape[1]):
                    Y[r, j] = R_y[i, j]
            else:
                _dense_eval(F, R_yold[i], (tk - t_old) / hd, yk)
                for j in range(Y.shape[1]):
                    Y[r, j] = yk[j]
            T[r] = tk
            r += 1
            k += 1
    return k, r


@njit
def all_finite(y) -> bool:
    """No NaN or infinity in the vector ``y`` (``np.all(np.isfinite(y))`` without its ~3 us)."""
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return False
    return True


def _rms(x) -> float:
    return float(np.linalg.norm(x)) / x.size**0.5


def initial_step(fun, t0, y0, f0, t_bound, order, rtol, atol) -> float:
    """First step size [s] of a forward integration from (t0, y0) with f0 = fun(t0, y0).

    Hairer, Norsett & Wanner, *Solving ODEs I*, section II.4 ("starting step size"): a step
    h0 = 0.01 |y0| / |f0| in the weighted RMS norm (1e-6 if either is tiny), one explicit
    Euler step to estimate |y''| from the change of f, and h1 with h1^(order+1) max(|f0|, |y''|)
    = 0.01; the result is min(100 h0, h1), never past t_bound (the rule scipy uses).
    """
    span = t_bound - t0
    if y0.size == 0:
        return math.inf
    if span <= 0.0:
        return 0.0
    scale = atol + np.abs(y0) * rtol
    d0, d1 = _rms(y0 / scale), _rms(f0 / scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, span)
    f1 = fun(t0 + h0, y0 + h0 * f0)
    d2 = _rms((f1 - f0) / scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1 / (order + 1))
    return min(100 * h0, h1, span)


class Dense:
    """Interpolant over the last step: ``dense(t)`` for t_old <= t <= t."""

    def __init__(self, t_old, t, y_old, F):
        self.t_old, self.t, self.h, self.y_old, self.F = t_old, t, t - t_old, y_old, F

    def __call__(self, t):
        out = np.empty_like(self.y_old)
        _dense_eval(self.F, self.y_old, (t - self.t_old) / self.h, out)
        return out


# ------------------------------------------------------------------ the step loops, written once
# A step's stages, its attempts with scipy's step-size control and DOP853's interpolant stages
# are the three loops below. They call the right-hand side as ``_right_hand_side(S, W, y, dy,
# t)`` (dy written in place, F12x [N] returned): S the scalars of the current segment, W the
# workspace. Run as Python (:class:`Loops`), that name is the function just below, which calls
# ``W.rhs(S, t, y, dy)``: any right-hand side, a user's plug-in included. The simulator compiles
# the very same functions with its own right-hand side bound to that name
# (:mod:`boomdyn.sim.engine`, :func:`boomdyn.base.jit.instantiate`).


def _right_hand_side(S, W, y, dy, t):
    """The generic right-hand side of the loops: ``W.rhs(S, t, y, dy)``."""
    return W.rhs(S, t, y, dy)


def _stages_loop(S, W, y, f, t, h, K_st, A, B, C, n_st, ys, y_new):
    """One Runge-Kutta step of size h from (t, y) with f = f(t, y): K_st[0] = f, the stages
    1 ... n_st - 1 at t + C[s] h, y_new and K_st[n_st] = f(t + h, y_new) (the FSAL stage).
    Returns F12x of the last right-hand side."""
    for i in range(f.shape[0]):  # K_st[0] = f, element by element (no temporary)
        K_st[0, i] = f[i]
    for s in range(1, n_st):
        _stage_state(y, K_st, A[s], s, h, ys)
        _right_hand_side(S, W, ys, K_st[s], t + C[s] * h)
    _stage_state(y, K_st, B, n_st, h, y_new)
    return _right_hand_side(S, W, y_new, K_st[n_st], t + h)


def _attempts_loop(
    S, W, y, f, t, h_abs, t_bound, min_step, exponent, dop, E5, E3, E, rtol, atol, out,
    K_st, A, B, C, n_st, ys, y_new,
):  # fmt: skip
    """Attempts of :func:`_stages_loop` from (t, y) with step h_abs until one is accepted, with
    the method's error norm (``dop``: DOP853's 5th/3rd-order one, else RK45's RMS one) and
    scipy's step-size control (Hairer, Norsett & Wanner, *Solving ODEs I*, section II.4, eq.
    4.13: factor ``SAFETY err^(-1/(order+1))`` within [MIN_FACTOR, MAX_FACTOR], no growth right
    after a rejection). A non-finite error shrinks the step tenfold until it is at its floor.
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
        f12 = _stages_loop(S, W, y, f, t, h, K_st, A, B, C, n_st, ys, y_new)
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


def _dense_loop(S, W, y_old, K_st, A_extra, C_extra, s0, t_old, h, ys):
    """DOP853's interpolant stages s0, s0 + 1, ... at t_old + C_extra[k] h; returns F12x of the
    last."""
    f12 = 0.0
    for k in range(A_extra.shape[0]):
        _stage_state(y_old, K_st, A_extra[k], s0 + k, h, ys)
        f12 = _right_hand_side(S, W, ys, K_st[s0 + k], t_old + C_extra[k] * h)
    return f12


class Loops:
    """How a solver's loops run: as Python around ``rhs(S, t, y, dy) -> F12x`` (this class, for
    any right-hand side), or compiled with the simulator's right-hand side
    (:class:`boomdyn.sim.engine.RunLoops`, the same functions). ``rhs`` writes the derivative
    into ``dy`` in place."""

    compiled = False
    attempts_loop, dense_loop = staticmethod(_attempts_loop), staticmethod(_dense_loop)

    def __init__(self, rhs):
        self.rhs = rhs
        self._out = np.empty(5)

    def frame(self, solver):
        """(S, W): the loops' scalars and workspace for the solver's current segment."""
        return (), self

    def stages_done(self, solver, t, y, dy, f12x, calls) -> None:
        """After a loop: its last right-hand side was at (t, y) -> (dy, F12x); ``calls``
        right-hand sides were evaluated (a compiled loop reports them here)."""

    def attempts(self, solver, t, y, h_abs, min_step):
        """Attempts from (t, y) until one is accepted: (ACCEPTED, t_new, h, the next h_abs,
        y_new, f_new) or (COLLAPSED or NON_FINITE, None, None, the last h_abs, None, None)."""
        S, W = self.frame(solver)
        n, K, out = solver.n_stages, solver.K, self._out
        y_new = np.empty_like(y)
        code = self.attempts_loop(
            S, W, y, solver.f, t, h_abs, solver.t_bound, min_step, -1 / (solver._order + 1),
            solver.dop, solver.E5, solver.E3, solver.E, solver.rtol, solver.atol, out, K,
            solver.A, solver.B, solver.C, n, solver._ys, y_new,
        )  # fmt: skip
        t_new, h, h_abs, f12x, attempts = out.tolist()
        if attempts:
            self.stages_done(solver, t + h, y_new, K[n], f12x, n * int(attempts))
        if code != ACCEPTED:
            return code, None, None, h_abs, None, None
        return code, t_new, h, h_abs, y_new, K[n].copy()

    def dense(self, solver) -> None:
        """DOP853's interpolant stages of the last step into ``solver.K_ext``."""
        S, W = self.frame(solver)
        K, h, s0 = solver.K_ext, float(solver.h_previous), solver.n_stages + 1
        t_old, C = float(solver.t_old), solver.C_EXTRA
        f12x = self.dense_loop(S, W, solver.y_old, K, solver.A_EXTRA, C, s0, t_old, h, solver._ys)
        n_extra = K.shape[0] - s0
        self.stages_done(solver, t_old + C[n_extra - 1] * h, solver._ys, K[-1], f12x, n_extra)


def _fun_rhs(fun):
    """``rhs(S, t, y, dy)`` of a plain ``fun(t, y) -> dy`` (F12x: 0)."""

    def rhs(S, t, y, dy):
        dy[:] = fun(t, y)
        return 0.0

    return rhs


_NO_E = np.zeros(0)  # the error-norm table a method does not use


class Dop853:
    """Forward-in-time DOP853 with the attributes the simulator uses: ``t, y, t_old, status,
    h_abs, step(), dense_output(), restart()``.

    ``loops``: how its step loops run (:class:`Loops`); by default as Python around ``fun``.
    ``fun(t, y) -> dy`` is also what the first step's size and a restart without ``f0`` use.
    """

    dop = True

    def __init__(self, fun, t0, y0, t_bound, rtol, atol, first_step=None, f0=None, loops=None):
        self.fun = fun
        self.loops = loops if loops is not None else Loops(_fun_rhs(fun))
        self.rtol, self.atol = float(rtol), float(atol)
        self.n_stages = _T.DOP853_N_STAGES
        self.A = np.ascontiguousarray(_T.DOP853_A[: self.n_stages, : self.n_stages])
        self.B = np.ascontiguousarray(_T.DOP853_B)
        self.C = np.ascontiguousarray(_T.DOP853_C[: self.n_stages])
        self.E3, self.E5 = np.ascontiguousarray(_T.DOP853_E3), np.ascontiguousarray(_T.DOP853_E5)
        self.E = _NO_E
        self.D = np.ascontiguousarray(_T.DOP853_D)
        self.A_EXTRA = np.ascontiguousarray(_T.DOP853_A[self.n_stages + 1 :])
        self.C_EXTRA = np.ascontiguousarray(_T.DOP853_C[self.n_stages + 1 :])
        n = len(y0)
        self.K_ext = np.empty((_T.DOP853_N_STAGES_EXTENDED, n))
        self.K = self.K_ext[: self.n_stages + 1]
        self._ys = np.empty(n)
        self._order = _T.DOP853_ERROR_ORDER
        self.restart(t0, y0, t_bound, first_step, f0)

    def restart(self, t0, y0, t_bound, first_step=None, f0=None):
        """Start a new segment at (t0, y0) (``f0`` = fun(t0, y0) when already known)."""
        self.segment = getattr(self, "segment", 0) + 1  # counts segments (inputs fixed within)
        self.t, self.y, self.t_bound, self.t_old = float(t0), np.array(y0, float), t_bound, None
        self.y_old = None
        self.f = np.array(f0 if f0 is not None else self.fun(self.t, self.y), float)
        if first_step is None:
            self.h_abs = initial_step(
                self.fun, self.t, self.y, self.f, t_bound, self._order, self.rtol, self.atol
            )
        else:
            self.h_abs = float(first_step)
        self.h_previous = None
        self._dense = None
        self.status = "finished" if self.t >= t_bound else "running"

    def step(self):
        """One accepted step (scipy's step-size control); returns None or a failure message."""
        if self.t >= self.t_bound:
            self.t_old, self.t, self.status = self.t, self.t_bound, "finished"
            return None
        t, y = self.t, self.y
        min_step = min_step_at(t)
        h_abs = max(self.h_abs, min_step)
        code, t_new, h, h_abs, y_new, f_new = self.loops.attempts(self, t, y, h_abs, min_step)
        if code != ACCEPTED:
            self.status = "failed"
            return self.failure_message(code, t, h_abs)
        self.h_previous, self.y_old, self._dense = h, y, None
        self.t_old, self.t, self.y, self.h_abs, self.f = t, t_new, y_new, h_abs, f_new
        if self.t >= self.t_bound:
            self.status = "finished"
        return None

    @staticmethod
    def failure_message(code, t, h_abs) -> str:
        """Why attempts from t failed (COLLAPSED or NON_FINITE; h_abs: the last attempt's)."""
        if code == COLLAPSED:
            min_step = min_step_at(t)
            return (
                f"step size collapsed below {min_step:.0e} s at t = {t:.9g} s (a singularity, "
                "or a right-hand side discontinuous in time, e.g. a controller's output "
                "jumping, that the solver cannot pass)"
            )
        if not h_abs > 0.0 or not math.isfinite(h_abs):  # f(t, y) itself: no step was sized
            return f"non-finite right-hand side at t = {t:.9g} s (at the last accepted state)"
        return (
            f"non-finite right-hand side at t = {t:.9g} s (within {h_abs:.1e} s "
            f"of the last accepted state)"
        )

    def dense_output(self) -> Dense:
        """The interpolant over the last step, made once per step (its three extra stages are
        right-hand sides: the guards, the event search and the output samples share it)."""
        if self._dense is not None:
            return self._dense
        K, h = self.K_ext, self.h_previous
        self.loops.dense(self)
        F = np.empty((_T.DOP853_INTERPOLATOR_POWER, len(self.y)))
        _dense_head(self.y, self.y_old, self.f, K[0], h, F)
        F[3:] = h * (self.D @ K)
        self._dense = Dense(self.t_old, self.t, self.y_old.copy(), F)
        return self._dense


@njit
def _rms_error_norm(K, E, h, y, y_new, rtol, atol):
    """scipy's RK error norm: RMS of h K^T E / scale."""
    n = y.shape[0]
    acc = 0.0
    for i in range(n):
        sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
        e = 0.0
        for j in range(K.shape[0]):
            e += K[j, i] * E[j]
        e = h * e / sc
        acc += e * e
    return math.sqrt(acc / n)


class _RkDense:
    """scipy's RkDenseOutput: y_old + h Q [x, x^2, ...]."""

    def __init__(self, t_old, t, y_old, Q):
        self.t_old, self.t, self.h, self.y_old, self.Q = t_old, t, t - t_old, y_old, Q

    def __call__(self, t):
        x = (t - self.t_old) / self.h
        p = np.cumprod(np.full(self.Q.shape[1], x))
        return self.y_old + self.h * (self.Q @ p)


class Rk45(Dop853):
    """Dormand-Prince 5(4) (tables :data:`boomdyn.numerics.rk_tables.RK45_A` ...)."""

    dop = False

    def __init__(self, fun, t0, y0, t_bound, rtol, atol, first_step=None, f0=None, loops=None):
        self.fun = fun
        self.loops = loops if loops is not None else Loops(_fun_rhs(fun))
        self.rtol, self.atol = float(rtol), float(atol)
        self.n_stages = _T.RK45_N_STAGES
        self.A = np.ascontiguousarray(_T.RK45_A)
        self.B = np.ascontiguousarray(_T.RK45_B)
        self.C = np.ascontiguousarray(_T.RK45_C)
        self.E = np.ascontiguousarray(_T.RK45_E)
        self.E3 = self.E5 = _NO_E
        self.P = np.ascontiguousarray(_T.RK45_P)
        n = len(y0)
        self.K = np.empty((self.n_stages + 1, n))
        self._ys = np.empty(n)
        self._order = _T.RK45_ERROR_ORDER
        self.restart(t0, y0, t_bound, first_step, f0)

    def dense_output(self):
        """The interpolant from the step's stages (no extra right-hand side)."""
        return _RkDense(self.t_old, self.t, self.y_old.copy(), self.K.T @ self.P)
