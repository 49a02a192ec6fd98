"""The Pinocchio extension (boomdyn.base._pinshim, built by setup.py during pip install) and its
loader (boomdyn.base.native): where it was built it loads, and its C functions on a bound
context give what pin.forwardKinematics, pin.aba, pin.computeMinverse and pin.rnea give on the
project's model; an extension built for another Pinocchio is refused with one line; where it is
missing one line says why, once per process; an install without a compiler installs without
it."""

import ctypes
import importlib.machinery
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from conftest import random_state

from boomdyn.base import native

ROOT = Path(__file__).resolve().parents[1]

needs_ext = pytest.mark.skipif(
    not native.available(), reason=f"no Pinocchio extension here: {native.why_missing()}"
)


@pytest.fixture
def fresh(monkeypatch):
    """The loader as in a new process (nothing looked for, nothing noted yet)."""
    for name in ("_LOADED", "_REASON", "_NOTED"):
        monkeypatch.setattr(native, name, [])
    return native


@pytest.mark.skipif(
    os.environ.get("BOOMDYN_BUILDS_EXPECTED") != "1",
    reason="only where make test runs on a machine with a compiler",
)
def test_make_built_the_extension():
    """``make test`` installs boomdyn with its extension first; on a machine with g++ it must
    be there and load (else the tests that need it would skip unseen)."""
    assert native.available(), native.why_missing()


def _close(got, want) -> bool:
    got, want = np.asarray(got), np.asarray(want)
    return got.shape == want.shape and np.max(np.abs(got - want)) <= 1e-12 * max(
        1.0, np.max(np.abs(want))
    )


def _c_functions():
    lib = ctypes.CDLL(native.load().__file__)
    c, p = ctypes.c_int64, ctypes.c_void_p
    for name, n in (("bd_fk", 2), ("bd_aba", 3), ("bd_minv", 1), ("bd_rnea", 3)):
        getattr(lib, name).argtypes = [c] + [p] * n
        getattr(lib, name).restype = None
    return lib


def _forces(pin, rng, n):
    f = pin.StdVec_Force()
    for _ in range(n):
        f.append(pin.Force(np.concatenate([rng.normal(0, 3e3, 3), rng.normal(0, 1e4, 3)])))
    return f


@needs_ext
def test_c_functions_agree_with_pinocchio(model):
    """bd_fk, bd_aba, bd_minv and bd_rnea on a bound context against pin's own functions on
    random states, rates, torques and external forces of the project model (1e-12 relative)."""
    import pinocchio as pin

    lib = _c_functions()
    M = model.model
    rng = np.random.default_rng(25)

    def addr(x):
        return ctypes.c_void_p(x.ctypes.data)

    for _ in range(20):
        d, ref = M.createData(), M.createData()
        f = _forces(pin, rng, M.njoints)
        ctx, a = native.bind(M, d, f)
        x = ctypes.c_int64(a)
        q, v = random_state(rng)
        tau, acc = rng.normal(0, 1e3, M.nv), rng.normal(0, 1.0, M.nv)
        lib.bd_fk(x, addr(q), addr(v))
        pin.forwardKinematics(M, ref, q, v)
        for i in range(M.njoints):
            assert _close(d.oMi[i].homogeneous, ref.oMi[i].homogeneous), i
            assert _close(d.v[i].vector, ref.v[i].vector), i
        lib.bd_aba(x, addr(q), addr(v), addr(tau))
        assert _close(d.ddq, pin.aba(M, ref, q, v, tau, f))
        lib.bd_minv(x, addr(q))
        pin.computeMinverse(M, ref, q)
        assert _close(np.triu(d.Minv), np.triu(ref.Minv))
        lib.bd_rnea(x, addr(q), addr(v), addr(acc))
        assert _close(d.tau, pin.rnea(M, ref, q, v, acc, f))
        for i in range(M.njoints):
            assert _close(d.f[i].vector, ref.f[i].vector), i
        del ctx


@needs_ext
def test_numba_calls_the_c_functions_after_register_for_jit(model):
    """``register_for_jit`` makes the bd_* symbols resolvable by numba's JIT: a kernel calling
    bd_aba as an external function gives pin.aba's accelerations."""
    numba = pytest.importorskip("numba")
    import pinocchio as pin
    from numba import types as nt

    native.register_for_jit()
    bd_aba = nt.ExternalFunction("bd_aba", nt.void(nt.int64, nt.intp, nt.intp, nt.intp))

    @numba.njit(cache=False)
    def aba(ctx, q, v, tau):
        bd_aba(ctx, q.ctypes.data, v.ctypes.data, tau.ctypes.data)

    M = model.model
    rng = np.random.default_rng(7)
    d, ref = M.createData(), M.createData()
    f = _forces(pin, rng, M.njoints)
    ctx, a = native.bind(M, d, f)
    q, v = random_state(rng)
    tau = rng.normal(0, 1e3, M.nv)
    aba(a, q, v, tau)
    assert _close(d.ddq, pin.aba(M, ref, q, v, tau, f))
    del ctx


@needs_ext
def test_nothing_is_noted_when_the_extension_is_there(capsys):
    assert native.why_missing() is None
    assert native.note_missing_once() is False
    assert capsys.readouterr().err == ""


def _fake_extension(monkeypatch, version):
    """An importable stand-in for the extension, built for Pinocchio ``version``."""
    fake = types.ModuleType(native.MODULE)
    fake.__spec__ = importlib.machinery.ModuleSpec(native.MODULE, None)
    fake.pinocchio_version = version
    monkeypatch.setitem(sys.modules, native.MODULE, fake)


def test_an_extension_for_another_pinocchio_is_refused(fresh, monkeypatch, capsys):
    """An extension built for another Pinocchio than the one imported (a pip upgrade of pin
    under an editable install) is not used: one line says which is which, once."""
    import pinocchio as pin

    _fake_extension(monkeypatch, "0.0.1")
    assert fresh.load() is None and not fresh.available()
    why = fresh.why_missing()
    assert "0.0.1" in why and pin.__version__ in why and "\n" not in why
    assert fresh.note_missing_once() is True and fresh.note_missing_once() is False
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("boomdyn: ") and "slower" in err[0], err
    with pytest.raises(RuntimeError, match="0.0.1"):
        fresh.bind(None, None, None)


@needs_ext
def test_the_real_extension_is_refused_under_another_pinocchio_version():
    """The same in a fresh interpreter with the real extension (its pinocchio_version is the
    Pinocchio it was compiled against): refused, and the note printed once."""
    code = (
        "import pinocchio; built = pinocchio.__version__; pinocchio.__version__ = '0.0.1'\n"
        "from boomdyn.base import native\n"
        "print(native.available(), built in native.why_missing())\n"
        "native.note_missing_once(); native.note_missing_once()\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0 and p.stdout.split() == ["False", "True"], p.stderr[-2000:]
    err = [ln for ln in p.stderr.splitlines() if ln.startswith("boomdyn: ")]
    assert len(err) == 1 and "0.0.1" in err[0], p.stderr


def test_a_missing_extension_is_noted_once(fresh, monkeypatch, capsys):
    """Not built (no compiler at install time): one line on stderr, once per process; bind
    says it is not built."""
    monkeypatch.setattr(fresh, "MODULE", "boomdyn.base._no_such_extension")
    assert fresh.load() is None
    assert "not built" in fresh.why_missing()
    assert [fresh.note_missing_once() for _ in range(3)] == [True, False, False]
    err = capsys.readouterr().err.splitlines()
    assert err == [native.NOTE.format(fresh.why_missing())], err
    with pytest.raises(RuntimeError, match="not built"):
        fresh.bind(None, None, None)
    with pytest.raises(RuntimeError, match="not built"):
        fresh.register_for_jit()


def test_a_failed_compile_is_one_warning_line_and_no_extension(tmp_path):
    """setup.py's build_ext where the compiler fails (none installed: ``false`` stands in for
    the C and C++ compilers and linkers): exit 0, one warning line, no extension built."""
    env = dict(os.environ, CC="false", CXX="false", LDSHARED="false", LDCXXSHARED="false")
    build = tmp_path / "build"
    cmd = [sys.executable, "setup.py", "-q", "build_ext", "--force"]
    cmd += ["--build-lib", str(build / "lib"), "--build-temp", str(build / "temp")]
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    said = [ln for ln in p.stderr.splitlines() if "was not built" in ln]
    assert len(said) == 1 and said[0].startswith("boomdyn: "), p.stderr[-2000:]
    assert not list(build.rglob("_pinshim*"))
