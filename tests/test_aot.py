"""The ahead-of-time kernels (boomdyn.base.jit, boomdyn.study.aot): used only when valid for this
exact source tree, every argument's type checked at every call (anything else goes to numba's
JIT), the same bytes as the JIT, installed atomically."""

from __future__ import annotations

import copy
import importlib
import json
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

from boomdyn.base import jit
from boomdyn.study import aot

needs_numba = pytest.mark.skipif(not jit.HAVE_NUMBA, reason="needs numba")
needs_build = pytest.mark.skipif(
    not jit.aot_in_use(), reason="no AOT build of this tree in use (make test builds one)"
)


def _mix(x, k, flag, a, out):
    """out = a x + k (+ 1 if flag): a test kernel with each exported scalar type, an array it
    only reads and one it writes."""
    for i in range(a.shape[0]):
        out[i] = a[i] * x + k + (1.0 if flag else 0.0)


MIX_SPEC = [
    ["scalar", "float64"],
    ["scalar", "int64"],
    ["scalar", "bool"],
    ["array", "float64", 1, False],
    ["array", "float64", 1, True],
]


def _unaligned(n):
    """A writeable float64 vector at an odd address."""
    return np.frombuffer(bytearray(8 * n + 1), dtype=np.float64, offset=1, count=n)


def _readonly(x):
    x = np.array(x)
    x.flags.writeable = False
    return x


class _Sub(np.ndarray):
    pass


def A():
    return np.arange(4.0)


def OUT():
    return np.zeros(4)


#: (what, fresh arguments, True if they are exactly the exported types: served by the AOT function)
MIX_CALLS = [
    ("exported types", lambda: (1.5, 2, True, A(), OUT()), True),
    (
        "np.float64, np.int64, np.bool_ scalars",
        lambda: (np.float64(1.5), np.int64(2), np.True_, A(), OUT()),
        1,
    ),
    ("strided vectors", lambda: (1.5, 2, True, np.arange(8.0)[::2], np.zeros(8)[::2]), True),
    ("a read-only array it only reads", lambda: (1.5, 2, True, _readonly(A()), OUT()), True),
    (
        "an unpickled array (equal, not identical dtype)",
        lambda: (1.5, 2, True, pickle.loads(pickle.dumps(A())), OUT()),
        1,
    ),
    ("int for float64", lambda: (2, 2, True, A(), OUT()), False),
    ("bool for float64", lambda: (True, 2, True, A(), OUT()), False),
    ("np.float32 for float64", lambda: (np.float32(1.1), 2, True, A(), OUT()), False),
    ("0-d array for float64", lambda: (np.array(1.5), 2, True, A(), OUT()), False),
    ("float for int64 (AOT: truncated)", lambda: (1.5, 2.7, True, A(), OUT()), False),
    ("bool for int64", lambda: (1.5, True, True, A(), OUT()), False),
    ("np.int32 for int64", lambda: (1.5, np.int32(2), True, A(), OUT()), False),
    ("int beyond int64 (JIT: uint64)", lambda: (1.5, 2**63, True, A(), OUT()), True),
    ("int for bool", lambda: (1.5, 2, 2, A(), OUT()), False),
    ("int64 array", lambda: (1.5, 2, True, np.arange(4), OUT()), False),
    ("float32 array", lambda: (1.5, 2, True, A().astype(np.float32), OUT()), False),
    ("big-endian array", lambda: (1.5, 2, True, A().astype(">f8"), OUT()), False),
    ("2-D array", lambda: (1.5, 2, True, A().reshape(4, 1), OUT()), False),
    ("list", lambda: (1.5, 2, True, A().tolist(), OUT()), False),
    ("ndarray subclass", lambda: (1.5, 2, True, A().view(_Sub), OUT()), False),
    (
        "read-only output (AOT: written anyway)",
        lambda: (1.5, 2, True, A(), _readonly(OUT())),
        False,
    ),
    ("unaligned output", lambda: (1.5, 2, True, A(), _unaligned(4)), False),
]


def _outcome(f, make):
    """(the arguments after the call, returned value) or the exception's type, on fresh
    arguments ``make()`` (a copy would lose their layout and flags)."""
    args = make()
    try:
        return args, f(*args)
    except LookupError:  # _refused: the check sent the call to the (disabled) JIT
        raise
    except Exception as e:  # noqa: BLE001 - the JIT's own typing errors are outcomes too
        return type(e).__name__


def _same_outcome(x, y) -> bool:
    if isinstance(x, str) or isinstance(y, str):
        return x == y
    (ax, rx), (ay, ry) = x, y
    return aot._same(rx, ry) and all(
        aot._same(np.asarray(u), np.asarray(v)) if not isinstance(u, list) else u == v
        for u, v in zip(ax, ay, strict=True)
    )


@pytest.fixture(scope="module")
def mix_pycc(tmp_path_factory):
    """``_mix`` compiled by numba's pycc with the exported signature of MIX_SPEC (the raw AOT
    function: one signature, no checks)."""
    pytest.importorskip("numba")
    from numba.core import types
    from numba.pycc import CC

    d = tmp_path_factory.mktemp("mix")
    cc = CC("boomdyn_test_mix")
    cc.output_dir, cc.verbose = str(d), False
    vec = types.Array(types.float64, 1, "A")
    sig = types.void(types.float64, types.int64, types.boolean, vec, vec)
    cc.export("mix", sig)(_mix)
    cc.compile()
    sys.path.insert(0, str(d))
    try:
        return importlib.import_module("boomdyn_test_mix").mix
    finally:
        sys.path.remove(str(d))


@pytest.fixture(scope="module")
def c_check(tmp_path_factory):
    """The build's argument check in C (boomdyn.study.aot.CHECKER_C), compiled here."""
    pytest.importorskip("numba")
    path = aot.build_checker(tmp_path_factory.mktemp("check"))
    if path is None:
        pytest.skip("no C compiler: the kernels check their arguments in Python")
    chk = jit._load_extension("_boomdyn_argcheck", path)
    chk.setup(np.float64, np.int64, np.bool_)
    return chk.ok


@needs_numba
@pytest.mark.parametrize("check", ["python", "c"])
@pytest.mark.parametrize("what,args,exact", MIX_CALLS, ids=[c[0] for c in MIX_CALLS])
def test_checked_wrapper_gives_the_jits_result_for_any_argument(
    mix_pycc, request, check, what, args, exact
):
    """The real pycc function behind the generated check, against numba's JIT, on exactly
    exported arguments and on hostile ones: the AOT function serves only the former (a float
    for its int64 is truncated, a read-only output written, a wrong dtype read as garbage),
    every other call goes to the JIT; the outcome (outputs, returned value, or the JIT's error)
    is the JIT's in every case."""
    served = []

    def aot_fn(*a):
        served.append(True)
        return mix_pycc(*a)

    ok = request.getfixturevalue("c_check") if check == "c" else None
    w = jit._checked(_mix, aot_fn, MIX_SPEC, ok)
    assert ("_ok" in w.__globals__) == (check == "c")  # which check was generated
    got = _outcome(w, args)
    # an int beyond int64: the C check refuses it, the Python one lets the AOT conversion raise
    # OverflowError and then calls the JIT
    beyond = what.startswith("int beyond")
    assert bool(served) == (bool(exact) and not (beyond and check == "c")), what
    assert _same_outcome(got, _outcome(jit.jit_dispatcher(_mix), args)), (what, got)


@needs_numba
def test_raw_aot_function_is_wrong_on_other_types(mix_pycc):
    """Why the check exists: the pycc function converts instead of refusing."""
    out = np.zeros(4)
    mix_pycc(1.5, 2.7, True, A(), out)  # int64 slot: 2.7 truncated to 2
    ref = np.zeros(4)
    jit.jit_dispatcher(_mix)(1.5, 2.7, True, A(), ref)
    assert out[0] == 3.0 + 0.0 and ref[0] == 3.7
    ro = _readonly(np.zeros(4))
    mix_pycc(1.5, 2, True, A(), ro)  # a read-only array is written
    assert ro[1] == 4.5


def _refused(*args):
    raise LookupError("refused")


def _served(w, make):
    """Call the AOT-served kernel ``w`` with its JIT fallback replaced: (True, outcome) if the
    AOT function took the call, (False, None) if the check refused it."""
    g = w.__globals__
    fallback, g["_jit"] = g["_jit"], lambda: _refused
    try:
        return True, _outcome(w, make)
    except LookupError:
        return False, None
    finally:
        g["_jit"] = fallback


def _strided(x):
    big = np.zeros(tuple(2 * n + 1 for n in x.shape), dtype=x.dtype)
    v = big[tuple(slice(1, None, 2) for _ in x.shape)]
    v[...] = x
    return v


def _other_types(x, item):
    """Arguments of other types for slot ``item`` (``["scalar", name]`` or ``["array", dtype,
    ndim, written]``)."""
    if item[0] == "scalar":
        return {
            "float64": [int(x), np.float32(x), bool(x)],
            "int64": [float(x), bool(x), np.int32(x)],
            "bool": [int(x), float(x)],
        }[item[1]]
    other = np.float32 if x.dtype != np.float32 else np.float64
    out = [x.astype(other), x[..., None], x.tolist()]
    if item[3]:
        out.append(_readonly(x))
    return out


def _recorded_calls():
    found = jit.find_build()
    assert found is not None
    _, path, table = found
    return table, pickle.loads((path.parent / table["calls_file"]).read_bytes())


@needs_build
@pytest.mark.parametrize("check", ["as in use", "python"])
def test_every_exported_kernel_refuses_other_types_and_takes_any_layout(check):
    """For every kernel of the build in use, on the last recorded call of the build's workload:
    each scalar of another Python type and each array of another dtype or ndim, a list, or a
    read-only array where the kernel writes goes to the JIT; strided copies of every array, and
    read-only copies of the arrays it only reads, are served by the AOT function with the JIT's
    outputs bit for bit."""
    table, calls = _recorded_calls()
    # the compiled loops' calls are not kept (aot.NOT_REPLAYED: a Pinocchio context inside,
    # valid only in the recording process); tests/test_compiled.py checks them
    assert calls and set(calls) == {
        k for k in table["kernels"] if not k.startswith(aot.NOT_REPLAYED)
    }
    for key, recorded in sorted(calls.items()):
        spec = table["kernels"][key]
        module, name = key.split(":")
        w = getattr(importlib.import_module(module), name)
        if check == "python":  # the same AOT function behind the check in Python
            w = jit._checked(w.__boomdyn_kernel__, w.__globals__["_aot"], spec)
        args, after, ret = recorded[-1]
        for i, item in enumerate(spec):
            for bad in _other_types(args[i], item):

                def hostile(i=i, bad=bad, args=args):
                    return (*copy.deepcopy(args[:i]), bad, *copy.deepcopy(args[i + 1 :]))

                assert not _served(w, hostile)[0], (key, i, type(bad), getattr(bad, "dtype", ""))

        def strided(args=args):
            return tuple(_strided(a) if isinstance(a, np.ndarray) else a for a in args)

        def readonly(args=args, spec=spec):
            pairs = zip(copy.deepcopy(args), spec, strict=True)
            return tuple(_readonly(a) if it[0] == "array" and not it[3] else a for a, it in pairs)

        for variant in (strided, readonly):
            taken, outcome = _served(w, variant)
            assert taken, key
            got_args, got_ret = outcome
            assert aot._same(got_ret, ret) and aot._same(tuple(got_args), after), key


@needs_build
def test_the_build_in_use_exports_only_checkable_types():
    """No literal or other type the argument check cannot test enters the signature table, and
    every table entry has its recorded calls."""
    table, calls = _recorded_calls()
    for key, spec in table["kernels"].items():
        for item in spec:
            assert item[0] in ("scalar", "array"), (key, item)
            if item[0] == "scalar":
                assert item[1] in jit._SCALARS, (key, item)
            else:
                assert len(item) == 4 and isinstance(item[3], bool), (key, item)
        assert key.startswith(aot.NOT_REPLAYED) or calls[key], key


@needs_build
def test_the_build_ships_its_entries_code():
    """The build's entries (the argument check and call of each exported kernel) come compiled
    with it, one per argument count, and each named as its kernel in a traceback; an entry of a
    new count is compiled then, the same text either way."""
    table, _ = _recorded_calls()
    if not table.get("checker_file"):
        pytest.skip("the build has no C argument check (no C compiler): Python entries")
    counts = {len(spec) for spec in table["kernels"].values()}
    assert {jit.entry_source(n) for n in counts} <= set(jit._ENTRY_CODE)
    from boomdyn.sim import compiled

    w = compiled._sample_loads
    assert w.__code__.co_name == "_sample_loads"
    assert w.__code__.co_qualname == compiled._sample_loads.__qualname__
    n = 1 + max(counts)
    got = jit.entry_code([jit.entry_source(n)])
    import marshal

    ((src, code),) = marshal.loads(got).items()
    assert src == jit.entry_source(n) and code.co_argcount == n


@jit.njit
def _inner(x, out, k0):
    """out[k0] = x (a test kernel, also called from _outer with a literal k0)."""
    out[k0] = x


@jit.njit
def _outer(x, out):
    _inner(x, out, 1)


@jit.njit
def _twice(x):
    return x + 1


@needs_numba
def test_export_takes_the_signatures_of_calls_from_python_only():
    """The failure of ``tests/test_aero.py::test_receiver_signs`` with an earlier build:
    ``receiver_kernel`` was exported with the signature numba had compiled for its call from
    another kernel, ``k0`` the literal 12, i.e. compiled for that constant; a call from Python
    with ``k0 = 0`` wrote past its 6-vector and left the output zero. The build now exports the
    signature of the calls from Python (recorded), never a literal one; a kernel called with two
    signatures, or only from other kernels, is not exported."""
    rec = aot.Recorder()
    jit.CALL_HOOK = rec
    try:
        _outer(1.0, np.zeros(3))
        _outer(2.0, np.zeros(3))
        _inner(3.0, np.zeros(3), 0)
        _twice(1.0)
        _twice(1)
    finally:
        jit.CALL_HOOK = None
    specs, sigs, skipped = aot._exports(rec)
    k_outer, k_inner, k_twice = (
        jit.kernel_key(f.__boomdyn_kernel__) for f in (_outer, _inner, _twice)
    )
    assert specs[k_inner] == [
        ["scalar", "float64"],
        ["array", "float64", 1, True],
        ["scalar", "int64"],
    ]
    assert specs[k_outer] == [["scalar", "float64"], ["array", "float64", 1, True]]
    assert "Literal" not in str(sigs[k_inner]) and k_twice not in specs
    assert any(s.startswith(k_twice) and "2 signatures" in s for s in skipped), skipped
    assert rec.calls[k_outer] == 2 and len(rec.kept[k_outer]) == 2


@needs_numba
def test_direct_calls_are_recorded_by_the_build():
    """``jit.direct`` (hot paths: the AOT function without its argument check) hands out the
    kernel itself while the build's workload runs, so that those calls are recorded and the
    kernel exported; otherwise the AOT function, or the JIT's dispatcher."""
    rec = aot.Recorder()
    jit.CALL_HOOK = rec
    try:
        f = jit.direct(_twice)
        f(1.0)
    finally:
        jit.CALL_HOOK = None
    assert f is _twice and rec.calls[jit.kernel_key(_twice.__boomdyn_kernel__)] == 1
    g = jit.direct(_twice)  # not in the build: numba's dispatcher
    assert g is jit.jit_dispatcher(_twice.__boomdyn_kernel__) and g(1.0) == 2.0


def _w_callee(p, q):
    q[0] = p[0]


_w_callee.__boomdyn_kernel__ = _w_callee  # what @njit marks (the analysis follows kernels only)


def _w_uses(a, b, c, d, e, f, g, h, i, j, s):
    v = a[0:2]  # a view, then written through
    v[0] = 1.0
    x = b[0, 1] + c.shape[0] + len(d) + s  # element, size and len reads
    e[0] += x
    y = f.T  # a view escapes
    for t in g:  # a vector's elements
        x += t
    _w_callee(h, e)  # h: read by the callee
    _w_callee(e, i)  # i: written by the callee
    z = np.sum(j)  # numpy code: assumed to write
    return x + y[0, 0] + z


def _w_nested(a, b):
    def inner():
        return a[0]

    return inner() + b[0]


def _w_rebind(a, b):
    b = a  # a escapes into b
    b[0] = 1.0


def test_written_params_is_conservative():
    """Only the arrays a kernel provably only reads skip the writeable check; views, escapes,
    callees that write, numpy calls, nested functions count as writes."""
    ndims = [1, 2, 1, 1, 1, 2, 1, 1, 1, 1, None]
    assert aot.written_params(_w_uses, ndims) == {0, 4, 5, 8, 9}
    assert aot.written_params(_w_nested, [1, 1]) == {0, 1}
    assert aot.written_params(_w_callee, [1, 1]) == {1}
    assert aot.written_params(_w_rebind, [1, 1]) == {0, 1}
    ns: dict = {}
    exec("def k(a, b):\n    return a[0] + b[0]\n", ns)  # noqa: S102 - no source file to read
    assert aot.written_params(ns["k"], [1, 1]) == {0, 1}


def _probe(env_extra: dict) -> list:
    code = (
        "import sys; from boomdyn.base import jit; print(jit.aot_in_use(), 'numba' in sys.modules)"
    )
    env = {k: v for k, v in os.environ.items() if k != "BOOMDYN_NO_AOT"} | env_extra
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return p.stdout.split()


def test_stale_unvalidated_or_broken_builds_are_not_used(tmp_path):
    """A build for another source tree (another hash), one not validated, one whose table names
    a missing file or a file outside the cache folder, or a broken module is never loaded: the
    JIT does the work."""
    import importlib.machinery

    name = jit.module_name(jit.source_hash())
    so = f"{name}-1-x{importlib.machinery.EXTENSION_SUFFIXES[0]}"
    env = {"BOOMDYN_AOT_DIR": str(tmp_path)}

    def table(**kw):
        return json.dumps(dict(dict(validated=True, kernels={}, module_file=so), **kw))

    (tmp_path / f"{jit.module_name('0' * 16)}.json").write_text(table())
    (tmp_path / so).write_bytes(b"not a module")
    assert _probe(env)[0] == "False"
    (tmp_path / f"{name}.json").write_text(table(validated=False))
    assert _probe(env)[0] == "False"
    (tmp_path / f"{name}.json").write_text(table(module_file="../elsewhere.so"))
    assert _probe(env)[0] == "False"
    (tmp_path / f"{name}.json").write_text(table(module_file="missing.so"))
    assert _probe(env)[0] == "False"
    (tmp_path / f"{name}.json").write_text(table())
    assert _probe(env)[0] == "False"  # the broken module
    assert _probe(env | {"BOOMDYN_NO_AOT": "1"})[0] == "False"


def test_source_hash_covers_every_source_file(tmp_path, monkeypatch):
    """Any edit of a .py file of boomdyn or aero changes the hash (a stale build is not used)."""
    import shutil

    for top in ("boomdyn", "aero"):
        shutil.copytree(jit._ROOT / top, tmp_path / top, ignore=shutil.ignore_patterns("*.pyc"))
    monkeypatch.setattr(jit, "_ROOT", tmp_path)
    h0 = jit.source_hash()
    assert h0 == jit.source_hash()
    f = tmp_path / "boomdyn" / "study" / "sweep.py"  # not a kernel file: call sites count too
    f.write_text(f.read_text() + "\n")
    assert jit.source_hash() != h0


INSTALLER = """
import sys
from pathlib import Path
from boomdyn.study import aot
tmp, tag = Path(sys.argv[1]), sys.argv[2]
for _ in range(int(sys.argv[3])):
    aot._install(tmp, "boomdyn_kernels_" + "f" * 16, dict(validated=True, kernels={}, tag=tag))
"""


def test_concurrent_installs_never_show_a_torn_build(tmp_path):
    """Two processes install builds of the same tree over and over while this one reads: the
    table always names a complete module file of the same build (module and recorded calls under
    names no other build uses, the table renamed into place last)."""
    import importlib.machinery

    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    name = "boomdyn_kernels_" + "f" * 16
    cache = tmp_path / "cache"
    env = dict(os.environ, BOOMDYN_AOT_DIR=str(cache))
    procs = []
    for tag in ("A", "B"):
        src = tmp_path / tag
        src.mkdir()
        (src / f"{name}{suffix}").write_bytes(tag.encode() * 200_000)
        (src / "calls.pkl").write_bytes(pickle.dumps(tag))
        procs.append(
            subprocess.Popen([sys.executable, "-c", INSTALLER, str(src), tag, "30"], env=env)
        )
    seen = set()
    old = os.environ.get("BOOMDYN_AOT_DIR")
    os.environ["BOOMDYN_AOT_DIR"] = str(cache)
    try:
        while any(p.poll() is None for p in procs) or not seen:
            found = jit.find_build("f" * 16)
            if found is None:
                continue
            _, path, table = found
            try:
                body = path.read_bytes()
                calls = pickle.loads((cache / table["calls_file"]).read_bytes())
            except FileNotFoundError:  # superseded and removed after the read of the table
                continue
            assert body == table["tag"].encode() * 200_000 and calls == table["tag"]
            seen.add(table["tag"])
    finally:
        if old is None:
            del os.environ["BOOMDYN_AOT_DIR"]
        else:
            os.environ["BOOMDYN_AOT_DIR"] = old
    assert all(p.wait() == 0 for p in procs)
    assert not list(cache.glob(".tmp-*"))


def test_auto_build_never_fails_the_install(monkeypatch, capsys):
    """``--auto`` (make venv, demo, test, bench): nothing to do when a valid build exists; a build
    that fails prints one line and exits 0 (numba's JIT is used)."""
    monkeypatch.setattr(jit, "HAVE_NUMBA", True)
    monkeypatch.setattr(jit, "find_build", lambda digest=None: None)
    monkeypatch.delenv("BOOMDYN_NO_NUMBA", raising=False)
    monkeypatch.delenv("BOOMDYN_NO_AOT", raising=False)

    class Failed:
        returncode, stderr = 1, "Traceback ...\nOSError: [Errno 28] No space left on device\n"

    monkeypatch.setattr(aot.subprocess, "run", lambda *a, **k: Failed())
    assert aot.main(["--auto"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    progress = [ln for ln in err if ln.startswith(("aot: compiling", "  ... aot: compiling"))]
    failure = [ln for ln in err if ln not in progress]  # the build's start line, then its end
    assert err[0].startswith("aot: compiling") and failure == err[-1:], err
    assert "No space left" in err[-1] and "JIT will be used" in err[-1], err
    assert aot.main([]) == 1  # make aot: the failure is the exit status
    monkeypatch.setattr(jit, "find_build", lambda digest=None: ("x", "y", {}))
    monkeypatch.setattr(aot.subprocess, "run", lambda *a, **k: pytest.fail("built again"))
    assert aot.main(["--auto"]) == 0


RUN = (
    "import sys; from boomdyn.cli import main; "
    "rc = main(['run', 'fig5b', '--out', sys.argv[1], '--no-plots']); "
    "print(rc, 'numba' in sys.modules)"
)


def _run_fig5b(out, env):
    q = subprocess.run(
        [sys.executable, "-c", RUN, str(out)], env=env, capture_output=True, text=True
    )
    assert q.returncode == 0, q.stderr[-2000:]
    return q.stdout.split()


FIG5B = ("up_0.3.csv", "down_0.3.csv", "down_0.5.csv", "summary.json")


@needs_build
def test_a_run_with_the_build_imports_no_numba_and_writes_the_jits_bytes(tmp_path):
    """``boomdyn run`` with the build in use imports no numba at all, and its files are the
    ones numba's JIT writes (``BOOMDYN_NO_AOT=1``), byte for byte."""
    env = {k: v for k, v in os.environ.items() if k != "BOOMDYN_NO_AOT"}
    assert _run_fig5b(tmp_path / "aot", env) == ["0", "False"]
    assert _run_fig5b(tmp_path / "jit", env | {"BOOMDYN_NO_AOT": "1"}) == ["0", "True"]
    for f in FIG5B:
        assert (tmp_path / "aot" / f).read_bytes() == (tmp_path / "jit" / f).read_bytes(), f


@pytest.mark.slow
@needs_numba
def test_build_validates_and_runs_without_numba(tmp_path):
    """A build from scratch into an empty cache folder: it validates (recorded calls replayed,
    validation cases the JIT's bytes), a run then imports no numba at all and writes the JIT's
    bytes; ``--auto`` then finds it and does not build again."""
    env = {k: v for k, v in os.environ.items() if k != "BOOMDYN_NO_AOT"}
    env["BOOMDYN_AOT_DIR"] = str(tmp_path / "aot")
    p = subprocess.run(
        [sys.executable, "-m", "boomdyn.study.aot"], env=env, capture_output=True, text=True
    )
    assert p.returncode == 0 and "validated" in p.stderr, p.stderr[-2000:]
    assert _probe({"BOOMDYN_AOT_DIR": str(tmp_path / "aot")}) == ["True", "False"]
    assert _run_fig5b(tmp_path / "o0", env) == ["0", "False"]
    assert _run_fig5b(tmp_path / "o1", env | {"BOOMDYN_NO_AOT": "1"}) == ["0", "True"]
    for f in FIG5B:
        assert (tmp_path / "o0" / f).read_bytes() == (tmp_path / "o1" / f).read_bytes(), f
    q = subprocess.run(
        [sys.executable, "-m", "boomdyn.study.aot", "--auto"], env=env, capture_output=True
    )
    assert q.returncode == 0 and q.stderr == b""


def test_recorded_calls_stay_small():
    """A call with large arrays (the fused wind kernel's turbulence table, ~17 MB) is kept only
    as its kernel's first: the calls file of a build stays a few MB, not 200 MB."""
    import numpy as np

    from boomdyn.base import jit
    from boomdyn.numerics import integrators  # noqa: F401 - defines the kernel used
    from boomdyn.study import aot

    rec = aot.Recorder()
    big = np.zeros(aot.LARGE_CALL_BYTES // 8 + 1)
    small = np.zeros(3)
    fn = jit.KERNELS["boomdyn.numerics.integrators:all_finite"]
    for _ in range(64):
        rec(fn, (big,))
    for _ in range(64):
        rec(fn, (small,))
    kept = rec.kept[jit.kernel_key(fn)]  # calls 1 (big: the first), 128 (small); 2..64 big
    assert [k[0].nbytes for k in kept] == [big.nbytes, small.nbytes]
    rec2 = aot.Recorder()
    for _ in range(8):
        rec2(fn, (small,))
    assert len(rec2.kept[jit.kernel_key(fn)]) == 4  # calls 1, 2, 4, 8


def test_prune_keeps_the_newest_builds(tmp_path):
    """Builds of other source trees beyond the newest KEEP_BUILDS are removed, table first,
    with every file of theirs; the current tree's build is never among them."""
    import os

    from boomdyn.study import aot

    names = [f"boomdyn_kernels_{i:016x}" for i in range(7)]
    for k, n in enumerate(names):
        so, calls = f"{n}-1-ab.cpython-311.so", f"{n}-1-ab.cpython-311.so.calls.pkl"
        table = dict(validated=True, source_hash=n[-16:], module_file=so, calls_file=calls)
        (tmp_path / f"{n}.json").write_text(json.dumps(table))
        for f in (so, calls):
            (tmp_path / f).write_text("x")
        for f in (f"{n}.json", so, calls):
            os.utime(tmp_path / f, (1000 + k, 1000 + k))
    current = names[0]  # the oldest, yet the one in use: kept
    removed = aot.prune(tmp_path, current, keep=3)
    assert sorted(removed) == sorted(names[1:4])
    left = {p.name.split(".")[0].split("-")[0] for p in tmp_path.iterdir()}
    assert left == {names[0], *names[4:]}
