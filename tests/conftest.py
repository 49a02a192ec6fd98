import numpy as np
import pytest

import boomdyn
from boomdyn.dynamics.kinematics import I_L


@pytest.fixture(scope="module")
def system():
    """The reference system (built once per test module)."""
    from boomdyn.sim.system import System

    return System.build()


@pytest.fixture(scope="module")
def tr(system):
    """Its trim (an error if it does not trim)."""
    from boomdyn.analysis.trim import trim

    return trim(system, raise_on_failure=True)


@pytest.fixture(scope="session")
def model():
    """Reference model (default friction)."""
    return boomdyn.CoupledModel.from_urdf()


@pytest.fixture(scope="session")
def model_nofriction():
    return boomdyn.CoupledModel.from_urdf(friction=(0.0, 0.0))


def random_state(rng, spread=1.0):
    """A random state near the paper's trim: angles within tens of degrees, rates ~0.3 rad/s."""
    q = np.radians([0.0, 33.7, 0.0, 0.0, 32.1, 0.0]) + spread * rng.uniform(-0.4, 0.4, 6)
    q[I_L] = rng.uniform(0.3, 5.0)
    v = spread * rng.normal(0.0, 0.3, 6)
    return q, v


def random_applied(rng):
    """Random wrenches of realistic size on each body: force_T [N], moment_T [N m]."""
    return {
        "fixed_boom": (rng.normal(0, 5e3, 3), rng.normal(0, 2e4, 3)),
        "extension_boom": (rng.normal(0, 1e3, 3), rng.normal(0, 2e3, 3)),
        "receiver": (rng.normal(0, 3e4, 3), rng.normal(0, 5e4, 3)),
    }


@pytest.fixture
def python_calls():
    """:func:`_python_calls`, for a test that shows work does not grow with an input."""
    return _python_calls


def _python_calls(fn, *args, **kwargs):
    """(what ``fn(*args, **kwargs)`` raised or None, the number of Python lines and calls it
    executed): a deterministic measure of the work done, where a test must show that work does
    not grow with an input (timings belong in ``make bench``, never in assertions)."""
    import sys

    count = [0]

    def trace(frame, event, arg):
        count[0] += 1
        return trace

    raised = None
    old = sys.gettrace()
    sys.settrace(trace)
    try:
        fn(*args, **kwargs)
    except Exception as exc:
        raised = exc
    finally:
        sys.settrace(old)
    return raised, count[0]


# ------------------------------------------------------------------ no test writes into the tree
_ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _untracked() -> set | None:
    """The files of the source tree git does not know and does not ignore (None: no git)."""
    import subprocess

    try:
        p = subprocess.run(
            ["git", "ls-files", "--others", "--exclude-standard", "-z"],
            cwd=_ROOT,
            capture_output=True,
            check=True,
        )
    except (OSError, subprocess.CalledProcessError):
        return None
    return {n for n in p.stdout.decode("utf-8", "replace").split("\0") if n}


def pytest_sessionstart(session):
    """With ``BOOMDYN_TREE_CHECK=1`` (``make test``): note the untracked files of the tree."""
    import os

    if os.environ.get("BOOMDYN_TREE_CHECK"):
        session.config._boomdyn_untracked = _untracked()


def pytest_sessionfinish(session, exitstatus):
    """... and fail the run if a test left a new one there (tests write under tmp_path)."""
    before = getattr(session.config, "_boomdyn_untracked", None)
    after = _untracked() if before is not None else None
    if before is None or after is None:
        return
    new = sorted(after - before)
    if new:
        print(f"\nthe tests wrote into the source tree: {', '.join(new[:20])}")
        session.exitstatus = 1
