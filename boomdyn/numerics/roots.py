"""Root finders for the run path: Brent's bracketed scalar root and a damped Newton method.

Both are textbook algorithms written here so that a simulation process (trim + integration) does not
import ``scipy.optimize``: that import, with ``scipy.special`` and ``scipy.integrate``, adds about
25 MB to every worker's peak resident memory (benchmarks/README.md, "Memory"), more than the whole
600 s trajectory. ``tests/test_roots.py`` checks both against scipy's ``brentq`` and ``root``.

- :func:`brent`: R. P. Brent, *Algorithms for Minimization without Derivatives* (1973), ch. 4,
  procedure ``zero``: inverse quadratic interpolation or secant steps, safeguarded by bisection,
  on a sign-changing bracket. Used to locate switching and envelope events on a step's interpolant.
- :func:`newton`: Newton's method for a square system with a central-difference Jacobian and a
  backtracking line search on the residual norm (Dennis & Schnabel, *Numerical Methods for
  Unconstrained Optimization and Nonlinear Equations* (1983), Alg. 6.3.5 in its simplest form).
  Used by the trims, whose first guesses lie close to the solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from boomdyn.base.jit import njit

EPS = float(np.finfo(float).eps)


class NonFiniteError(FloatingPointError, ValueError):
    """A solver met a non-finite number (NaN or infinity) where it needs a finite one: a
    failure, never a root."""


def _finite(v, what: str, x) -> float:
    v = float(v)
    if not math.isfinite(v):
        raise NonFiniteError(f"brent: {what} = {v!r} at x = {x!r} is not finite")
    return v


def brent(
    f, a: float, b: float, args=(), xtol: float = 2e-12, rtol: float = 4 * EPS, maxiter: int = 100
):
    """A root of the scalar ``f`` in the bracket [a, b] (Brent 1973, procedure ``zero``).

    Parameters
    ----------
    f : callable ``f(x, *args) -> float``, with f(a) and f(b) of opposite signs (or one zero)
    a, b : bracket ends
    args : extra arguments of ``f``
    xtol, rtol : the root is returned once the bracket is narrower than
        ``xtol + rtol * |x|`` (the stopping rule of scipy's ``brentq``)
    maxiter : at most this many evaluations after the two ends

    Returns
    -------
    float : x with f(x) = 0 or within the tolerance of a sign change

    Raises
    ------
    ValueError if f(a) and f(b) have the same sign; :class:`NonFiniteError` (a ValueError) if a
    bracket end or any value of f is not finite; RuntimeError after ``maxiter`` evaluations.
    """
    a, b = _finite(a, "the bracket end a", a), _finite(b, "the bracket end b", b)
    out = np.empty(5)
    status = _brent_loop((), (f, args), a, b, xtol, rtol, maxiter, out)
    return brent_outcome(status, out, maxiter)


def _g(S, W, x):
    """The function :func:`_brent_loop` finds a root of, run as Python: ``f(x, *args)`` with
    W = (f, args)."""
    f, args = W
    return float(f(x, *args))


def _brent_loop(S, W, a, b, xtol, rtol, maxiter, out):
    """Brent's procedure ``zero`` on ``_g(S, W, x)`` over [a, b], written once: run as Python
    by :func:`brent`, compiled by the simulator with the switching function along a step's
    interpolant bound to ``_g`` (:mod:`boomdyn.sim.engine`). Returns a status for
    :func:`brent_outcome`: 0 root ``out[0]``; 1 a non-finite value ``out[2]`` at ``out[1]``
    (``out[3]``: 0 f(a), 1 f(b), 2 f(x)); 2 f(a) ``out[1]`` and f(b) ``out[2]`` of one sign;
    3 no convergence, last iterate ``out[1]``. ``out[4]``: evaluations of ``_g``."""
    fa = _g(S, W, a)
    out[4] = 1
    if not math.isfinite(fa):
        out[1], out[2], out[3] = a, fa, 0.0
        return 1
    fb = _g(S, W, b)
    out[4] = 2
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
    c, fc = a, fa  # c: the previous iterate or the other end of the bracket
    d = e = b - a
    for _ in range(maxiter):
        done, a, b, c, fa, fb, fc, d, e = brent_next(a, b, c, fa, fb, fc, d, e, xtol, rtol)
        if done:
            out[0] = b
            return 0
        fb = _g(S, W, b)
        out[4] += 1
        if not math.isfinite(fb):
            out[1], out[2], out[3] = b, fb, 2.0
            return 1
    out[1] = b
    return 3


def brent_outcome(status, out, maxiter) -> float:
    """The root of a :func:`_brent_loop` run, or its failure raised (see :func:`brent`)."""
    if status == 0:
        return float(out[0])
    x, v = float(out[1]), float(out[2])
    if status == 1:
        what = ("f(a)", "f(b)", "f(x)")[int(out[3])]
        raise NonFiniteError(f"brent: {what} = {v!r} at x = {x!r} is not finite")
    if status == 2:
        raise ValueError(f"f(a) = {x:g} and f(b) = {v:g} must have opposite signs")
    raise RuntimeError(f"brent: no convergence in {maxiter} evaluations (last iterate {x!r})")


@njit
def brent_next(a, b, c, fa, fb, fc, d, e, xtol, rtol):
    """One iteration of :func:`brent` on the bracket state (b the best estimate, f(b) = fb):
    (done, a, b, c, fa, fb, fc, d, e), b the root if done, else the next point to evaluate (its
    value replaces fb). Compiled (:func:`boomdyn.base.jit.njit`); plain Python where numba is
    absent."""
    if (fb > 0.0) == (fc > 0.0):  # keep the root between b and c
        c, fc = a, fa
        d = e = b - a
    if abs(fc) < abs(fb):  # b is the best estimate
        a, b, c = b, c, b
        fa, fb, fc = fb, fc, fb
    tol = 0.5 * (xtol + rtol * abs(b))
    m = 0.5 * (c - b)
    if abs(m) <= tol or fb == 0.0:
        return True, a, b, c, fa, fb, fc, d, e
    if abs(e) >= tol and abs(fa) > abs(fb):
        s = fb / fa
        if a == c:  # secant
            p, qq = 2.0 * m * s, 1.0 - s
        else:  # inverse quadratic interpolation
            qa, r = fa / fc, fb / fc
            p = s * (2.0 * m * qa * (qa - r) - (b - a) * (r - 1.0))
            qq = (qa - 1.0) * (r - 1.0) * (s - 1.0)
        if p > 0.0:
            qq = -qq
        else:
            p = -p
        if 2.0 * p < min(3.0 * m * qq - abs(tol * qq), abs(e * qq)):
            e, d = d, p / qq  # accept the interpolation
        else:
            d = e = m  # bisection
    else:
        d = e = m
    a, fa = b, fb
    b += d if abs(d) > tol else math.copysign(tol, m)
    return False, a, b, c, fa, fb, fc, d, e


@dataclass(frozen=True)
class RootResult:
    """Outcome of :func:`newton`.

    Attributes
    ----------
    x : (n,) the last iterate
    fun : (n,) the residual there
    success : bool, True if the step or the residual met its tolerance (never with a
        non-finite x or residual)
    message : str, why the iteration stopped
    nit : Newton iterations;  nfev : residual evaluations
    """

    x: np.ndarray
    fun: np.ndarray
    success: bool
    message: str
    nit: int
    nfev: int


def newton(fun, x0, *, xtol: float = 1e-14, ftol: float = 0.0, maxiter: int = 50) -> RootResult:
    """Solve ``fun(x) = 0`` (n equations, n unknowns) by damped Newton iteration.

    The Jacobian is formed by central differences with steps ``eps**(1/3) * max(1, |x_j|)``
    (truncation and rounding errors of the same size, ~1e-11 relative), so the iteration
    converges linearly at that rate, i.e. to rounding in two or three iterations once close.
    Each Newton step is halved until the residual's 2-norm decreases.

    Parameters
    ----------
    fun : callable (n,) -> (n,) residual (scale its components to comparable sizes)
    x0 : (n,) first guess
    xtol : stop when the step is smaller than ``xtol * (|x| + xtol)`` in every component
    ftol : stop when every residual component is at most ``ftol`` (0: rely on ``xtol``)
    maxiter : at most this many Newton iterations

    Returns
    -------
    RootResult (``success`` False, with the reason, if the iteration stalls before the
    tolerances, meets a singular or non-finite Jacobian, a non-finite first guess or residual,
    or runs out of iterations)
    """
    x = np.array(x0, dtype=float)
    if not np.all(np.isfinite(x)):
        return RootResult(x, np.full(x.size, np.nan), False, "non-finite first guess", 0, 0)
    n = x.size
    r = np.asarray(fun(x), dtype=float)
    nfev = 1
    if r.shape != (n,):
        raise ValueError(f"newton: residual has shape {r.shape}, expected ({n},)")
    J = np.empty((n, n))
    for it in range(1, maxiter + 1):
        if not np.all(np.isfinite(r)):
            return RootResult(x, r, False, "non-finite residual", it - 1, nfev)
        if np.max(np.abs(r)) <= ftol:
            return RootResult(x, r, True, "residual within ftol", it - 1, nfev)
        for j in range(n):
            h = EPS ** (1.0 / 3.0) * max(1.0, abs(x[j]))
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            J[:, j] = (np.asarray(fun(xp)) - np.asarray(fun(xm))) / (xp[j] - xm[j])
        nfev += 2 * n
        if not np.all(np.isfinite(J)):
            return RootResult(x, r, False, "non-finite Jacobian", it, nfev)
        try:
            dx = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            return RootResult(x, r, False, "singular Jacobian", it, nfev)
        norm0 = float(np.linalg.norm(r))
        lam = 1.0
        for _ in range(40):  # backtrack until the residual decreases
            x_new = x + lam * dx
            r_new = np.asarray(fun(x_new), dtype=float)
            nfev += 1
            finite = np.all(np.isfinite(r_new)) and np.all(np.isfinite(x_new))
            if finite and np.linalg.norm(r_new) < norm0:
                break
            lam *= 0.5
        else:
            small = np.all(np.abs(dx) <= 1e3 * xtol * (np.abs(x) + xtol))
            msg = "at the rounding floor" if small else "no decrease of the residual along the step"
            return RootResult(x, r, bool(small), msg, it, nfev)
        step = x_new - x
        x, r = x_new, r_new
        if np.all(np.abs(step) <= xtol * (np.abs(x) + xtol)):
            return RootResult(x, r, True, "step within xtol", it, nfev)
    return RootResult(x, r, False, f"no convergence in {maxiter} iterations", maxiter, nfev)


__all__ = ["NonFiniteError", "RootResult", "brent", "newton"]
