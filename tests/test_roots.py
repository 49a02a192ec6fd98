"""boomdyn.numerics.roots against scipy.optimize (the reference implementations the run path
replaces), and the run path's import weight (why the replacements exist)."""

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq, root

from boomdyn.numerics.roots import brent, newton

XTOL, RTOL = 1e-14, 4 * np.finfo(float).eps


def _counted(f):
    calls = [0]

    def g(x):
        calls[0] += 1
        return f(x)

    return g, calls


SCALAR_CASES = [
    (lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0),  # Wallis' equation
    (lambda x: math.cos(x) - x, 0.0, 1.0),
    (lambda x: x**3, -1.0, 4.0),  # a triple root at 0: interpolation is slow, bisection steps in
    (lambda x: math.expm1(x) - 1e-3, -1.0, 50.0),  # very asymmetric bracket
    (lambda x: math.atan(1e6 * (x - 0.3)), 0.0, 1.0),  # a near step
    (lambda x: 1e-300 * (x - 0.25), 0.0, 1.0),  # tiny values
]


@pytest.mark.parametrize("k", range(len(SCALAR_CASES)))
def test_brent_matches_brentq(k):
    f, a, b = SCALAR_CASES[k]
    g, calls = _counted(f)
    x = brent(g, a, b, xtol=XTOL, rtol=RTOL, maxiter=200)
    g_ref, calls_ref = _counted(f)
    x_ref = brentq(g_ref, a, b, xtol=XTOL, rtol=RTOL, maxiter=200)
    # both stop when the bracket is narrower than xtol + rtol |x|: they may differ by that much
    assert abs(x - x_ref) <= 2 * (XTOL + RTOL * abs(x_ref))
    # the answer brackets a sign change within the same width (or is an exact zero)
    w = XTOL + RTOL * abs(x)
    assert f(x) == 0.0 or (f(x - w) > 0) != (f(x + w) > 0) or f(x - w) == 0 or f(x + w) == 0
    # the same algorithm: as many evaluations as scipy's (its C code is Brent's too); for the
    # simple roots fewer than bisection would take
    assert calls[0] <= calls_ref[0] + 2
    if k != 2:
        assert calls[0] <= math.log2((b - a) / XTOL) + 3


def test_brent_random_cubics_match_brentq():
    rng = np.random.default_rng(20261214)
    for _ in range(200):
        r = rng.uniform(-2, 2)
        c1, c2 = rng.uniform(0.1, 3, size=2)

        def f(x, r=r, c1=c1, c2=c2):
            return (x - r) * (c1 + c2 * (x - r) ** 2)  # a single real root at r

        a, b = r - rng.uniform(0.01, 5), r + rng.uniform(0.01, 5)
        x = brent(f, a, b, xtol=XTOL, rtol=RTOL)
        assert abs(x - brentq(f, a, b, xtol=XTOL, rtol=RTOL)) <= 2 * (XTOL + RTOL * abs(r))
        assert abs(x - r) <= 2 * (XTOL + RTOL * abs(r))


def test_brent_rejects_a_bracket_without_sign_change():
    with pytest.raises(ValueError, match="opposite signs"):
        brent(lambda x: x * x + 1.0, -1.0, 1.0)
    assert brent(lambda x: x - 1.0, 1.0, 2.0) == 1.0  # an exact zero at an end


def test_newton_matches_scipy_root_on_a_random_system():
    rng = np.random.default_rng(7)
    n = 12  # the size of the coupled trim
    A = rng.normal(size=(n, n)) / math.sqrt(n)
    b = rng.normal(size=n)
    scale = 10.0 ** rng.uniform(-2, 4, size=n)  # unknowns of very different sizes, as in trim

    def fun(x):
        z = x / scale
        return z + 0.3 * np.tanh(A @ z) - b

    x0 = np.zeros(n)
    sol = newton(fun, x0, xtol=1e-14)
    ref = root(fun, x0, method="hybr", options=dict(xtol=1e-14))
    assert sol.success and ref.success
    assert np.max(np.abs(sol.fun)) < 1e-14
    assert np.allclose(sol.x, ref.x, rtol=1e-12, atol=0)
    assert sol.nit <= 10


def test_newton_reports_failure_instead_of_a_false_root():
    sol = newton(lambda x: np.array([x[0] ** 2 + 1.0]), [0.5])  # no real root
    assert not sol.success and sol.message
    sol = newton(lambda x: np.array([x[0] + x[1], 2 * x[0] + 2 * x[1] - 1]), [0.0, 0.0])
    assert not sol.success  # inconsistent linear system: singular Jacobian or no decrease
    with pytest.raises(ValueError, match="shape"):
        newton(lambda x: np.zeros(3), np.zeros(2))


RUN_PATH = """
import sys
from boomdyn.cli import main
rc = main(["run", sys.argv[1], "--out", sys.argv[2]])
heavy = sorted({m.split(".")[1] for m in sys.modules
                if m.startswith(("scipy.optimize", "scipy.integrate", "scipy.special"))})
print(rc, ",".join(heavy) or "-")
"""


def test_the_run_path_imports_no_scipy_solvers(tmp_path):
    """Memory is an acceptance item (a 600 s run in <= 300 MB, benchmarks/bench_memory.py): in a
    fresh install scipy.optimize with scipy.special and scipy.integrate adds ~25 MB of resident
    pages to each process.
    A `boomdyn run` (trim, switching, events, ALAS) must not import them. (scipy.linalg stays:
    numba imports it for its BLAS bindings.)"""
    out = subprocess.run(
        [sys.executable, "-c", RUN_PATH, "fig7", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        check=True,
    )
    rc, heavy = out.stdout.split()
    assert rc == "0", out.stderr
    assert heavy == "-", f"the run path imported scipy.{heavy}"


def test_trims_by_newton_match_trims_by_hybr(monkeypatch):
    """The coupled trim with boomdyn's Newton and with scipy's hybr (the solver it replaced) on a
    grid of flight conditions and receiver positions: both converge in the same cases, to the
    same coordinates (to rounding: the residuals are scaled to O(1), the unknowns are O(1) rad
    or m). docs/perf-history.md reports the same check on a 324-case grid."""
    import itertools

    import boomdyn.analysis.trim as trim_module
    from boomdyn.base.params import FlightCondition, ReceiverPosition
    from boomdyn.numerics.roots import RootResult
    from boomdyn.sim.system import System

    def hybr(fun, x0, xtol=1e-14):
        s = root(fun, x0, method="hybr", options=dict(xtol=xtol, maxfev=4000))
        return RootResult(s.x, s.fun, bool(s.success), s.message, 0, s.nfev)

    system = System.build()
    grid = itertools.product([3000.0, 9000.0], [0.5, 0.8], [-13.0, -17.0], [-1.5, 0.0], [6.5, 9.5])
    n_converged = 0
    for alt, mach, x, y, z in grid:
        cond = (FlightCondition(altitude=alt, mach=mach), ReceiverPosition(x=x, y=y, z=z))
        ours = trim_module.trim(system, *cond)
        with monkeypatch.context() as mp:
            mp.setattr(trim_module, "newton", hybr)
            ref = trim_module.trim(system, *cond)
        converged = "did not converge" not in ours.message
        assert converged == ("did not converge" not in ref.message), (cond, ours.message)
        if converged:
            n_converged += 1
            assert np.max(np.abs(ours.q - ref.q)) < 1e-12, cond
            assert ours.success == ref.success
    # of 32, one fails in both: 9 km, Mach 0.5, x = -17 m, z = 6.5 m needs a boom elevator
    # beyond its 20 deg limit (too little dynamic pressure to hold the boom there)
    assert n_converged == 31
