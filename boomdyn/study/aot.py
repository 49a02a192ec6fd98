"""``python -m boomdyn.study.aot``: the kernels compiled ahead of time (AOT) for this source tree.

Every ``boomdyn`` process used to spend ~0.55 s CPU importing numba and loading its cached
kernels (numba's type registries import scipy.linalg) before the first step: more than a short
scenario's whole simulation. This build compiles the same kernels with numba's ``pycc`` into one
extension module that :mod:`boomdyn.base.jit` loads in ~1 ms without numba. ``make venv``,
``make demo``, ``make test`` and ``make bench`` run it with ``--auto`` (build only if no valid
build of this source tree exists; a failed build prints one line and the JIT is used); ``make
aot`` runs it unconditionally.

1. **workload**: numba's JIT runs trim, one second of every case of every built-in scenario, half
   a second in a steady wind and a forward-dynamics call with applied wrenches, while every call
   of a kernel *from Python* is recorded (:data:`boomdyn.base.jit.CALL_HOOK`): the Python type of
   each argument, and a sample of the calls (the 1st, 2nd, 4th, 8th, ... of each kernel: copies
   of the arguments). Kernels called only from other kernels are compiled into their callers and
   need no export;
2. **export**: each kernel called from Python with exactly one signature made of float64, int64
   and bool scalars and native numeric arrays is exported with that signature (arrays of any
   memory layout). Literal types never enter (an earlier build exported ``receiver_kernel`` with
   the signature numba had typed for a call from another kernel, ``k0`` the literal 12: compiled
   for that constant, a call with ``k0 = 0`` wrote past its 6-vector; kernels called with two
   signatures are not exported). For each array argument the source is read to find whether
   the kernel may write it (:func:`written_params`, conservative); only those are checked for
   being writeable at each call. The check itself is compiled in C with the build
   (:data:`CHECKER_C`; where that fails, :mod:`boomdyn.base.jit` checks in Python);
3. **validation**: the module is compiled into a temporary folder, then a fresh interpreter
   loads it and (a) calls every exported kernel, through the same argument check as in use, on
   the sampled arguments: outputs and returned values must be the JIT's bit for bit, and no call
   may be refused by the check; (b) runs two cases (fig5b down_0.5 and fig7 with_alas, 2 s each):
   their CSVs must be the JIT's byte for byte. Otherwise nothing is installed;
4. **install** into :func:`boomdyn.base.jit.cache_dir` under :func:`boomdyn.base.jit.source_hash`:
   the module under a name no other build uses, then its signature table (JSON, naming the
   module file) atomically by rename, so that concurrent builds and processes loading a build
   see one complete pair. An edit of any source file makes the build stale (the JIT is used
   again) until this is rerun.
"""

from __future__ import annotations

import ast
import contextlib
import copy
import hashlib
import inspect
import json
import os
import pickle
import re
import secrets
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import replace
from pathlib import Path

from boomdyn.base.heartbeat import heartbeat

VALIDATION = (("fig5b", "down_0.5"), ("fig7", "with_alas"))


def _runs(horizon: float, only=None):
    """CSV texts of the built-in cases (``only``: (scenario, case) pairs) over ``horizon`` s."""
    from boomdyn.analysis.trim import trim
    from boomdyn.sim.system import System
    from boomdyn.study.runner import run_case
    from boomdyn.study.scenario import builtin_names, load_scenario

    s = System.build()
    tr = trim(s)
    out = {}
    for name in builtin_names():
        sc = load_scenario(name)
        sc = replace(sc, horizon=min(sc.horizon, horizon))
        for c in sc.cases:
            if only is None or (name, c.name) in only:
                out[f"{name}/{c.name}"] = run_case(s, tr, sc, c).result.to_csv()
    if only is None:  # a run in a steady wind (the wind kernels), forward dynamics (_to_local)
        sc = replace(load_scenario("fig5b"), horizon=0.5)
        run_case(s, tr, sc, sc.cases[0], wind=_SteadyWind())
        w = {"receiver": ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])}
        s.model.forward_dynamics(tr.q, tr.q * 0.0, "static", w)
        _stages_alone(s, tr)
    return out


def _stages_alone(s, tr) -> None:
    """A step whose attempts the compiled loop leaves to Python (a numpy-float step size): its
    stages still run compiled, ``_rk_stages`` called from Python (so that it is exported); and
    the probes inside it (``_probes``) and the switching root search (``_sw_root``), which one
    second of a case may not reach."""
    import numpy as np

    from boomdyn.numerics.integrators import Dop853
    from boomdyn.sim.compiled import compiled_stages

    mode, cache = ("moving", 1.0), {"y": np.empty(12), "dy": np.empty(12)}

    def fun(t, y):
        cache["f12x"] = s.plant.rhs(t, y, mode, tr.inputs, cache["dy"])
        cache["t"] = t
        cache["y"][:] = y
        return cache["dy"]

    fun.compiled = compiled_stages(s.plant, lambda: mode, tr.inputs, cache)
    if fun.compiled is not None:  # the shim is built
        solver = Dop853(fun, 0.0, tr.y0, 1.0, 1e-9, 1e-9)
        solver.h_abs = np.float64(solver.h_abs)
        solver.step()
        dense, t = solver.dense_output(), 0.5 * (solver.t_old + solver.t)
        fun.compiled.f12x_on(solver, dense, [t, t])
        try:  # a bracket with one sign at its ends: the same error as brent's
            fun.compiled.sw_root(solver, dense, t, t, 1400.0, 1e-14, 1e-15)
        except ValueError:
            pass


class _SteadyWind:
    """A uniform, steady wind (a WindSource): exercises the wind kernels in the workload."""

    def wind_T(self, t, p_T):
        import numpy as np

        return np.tile([1.0, 0.5, -0.2], (len(p_T), 1))


def _digest(texts: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(texts):
        h.update(k.encode() + b"\0" + texts[k].encode() + b"\0")
    return h.hexdigest()


# -- 1. the calls from Python -------------------------------------------------------------------


def arg_spec(x):
    """The exported type of one argument, as the signature table stores it (``("scalar",
    name)`` or ``("array", dtype, ndim)``; the build adds whether the kernel writes an array), or
    None for a type the AOT path does not take (the kernel is then not exported)."""
    import numpy as np

    t = type(x)
    if t is float or t is np.float64:
        return ("scalar", "float64")
    if t is bool or t is np.bool_:
        return ("scalar", "bool")
    if t is int or t is np.int64:
        return ("scalar", "int64") if -(2**63) <= x < 2**63 else None
    if t is np.ndarray and x.dtype.isnative and x.dtype.kind in "biuf" and x.flags.aligned:
        return ("array", str(x.dtype), x.ndim)
    return None


#: a recorded call whose arrays hold more than this is kept only as a kernel's first [bytes]
#: (the fused wind kernel's turbulence table is ~17 MB: twelve copies made a 200 MB calls file)
LARGE_CALL_BYTES = 1 << 20


def _nbytes(args) -> int:
    import numpy as np

    return sum(a.nbytes for a in args if isinstance(a, np.ndarray))


class Recorder:
    """:data:`boomdyn.base.jit.CALL_HOOK` of the build: per kernel key, the set of argument
    signatures it was called with from Python, its number of calls and copies of the arguments
    of its 1st, 2nd, 4th, 8th, ... call (at most ``samples``; a call with more than
    :data:`LARGE_CALL_BYTES` of arrays only if it is the kernel's first kept, so the calls file
    stays small: a few MB)."""

    def __init__(self, samples: int = 12):
        self.samples = samples
        self.sigs: dict = {}
        self.calls: dict = {}
        self.kept: dict = {}
        self.fns: dict = {}

    def __call__(self, fn, args):
        from boomdyn.base import jit

        key = jit.kernel_key(fn)
        self.fns[key] = fn
        self.sigs.setdefault(key, set()).add(tuple(arg_spec(a) for a in args))
        n = self.calls[key] = self.calls.get(key, 0) + 1
        kept = self.kept.setdefault(key, [])
        if n & (n - 1) == 0 and len(kept) < self.samples:
            if not kept or _nbytes(args) <= LARGE_CALL_BYTES:
                kept.append(copy.deepcopy(args))
        return jit.jit_dispatcher(fn)(*args)


# -- 2. what a kernel may write ----------------------------------------------------------------

#: array attributes that neither write nor return a view of the array
_READ_ATTRS = frozenset({"shape", "size", "ndim", "dtype", "itemsize", "nbytes", "strides"})
#: index expressions that select elements (never a slice, None, Ellipsis or a starred tuple)
_INDEX_NODES = (ast.Name, ast.Constant, ast.BinOp, ast.UnaryOp, ast.Subscript)


def _element_index(sub: ast.Subscript, ndim: int) -> bool:
    """True if ``sub`` indexes an ``ndim``-array by one element per dimension (the result is a
    scalar, or a copy for an integer-array index: never a view)."""
    idx = sub.slice
    elts = idx.elts if isinstance(idx, ast.Tuple) else [idx]
    if len(elts) != ndim:
        return False
    for e in elts:
        if not isinstance(e, _INDEX_NODES):
            return False
        if isinstance(e, ast.Constant) and not isinstance(e.value, int):
            return False  # None (a new axis), Ellipsis
    return True


def _use_is_read(node: ast.Name, parent, ndim: int, fn, stack) -> bool:
    """True if this use of an array parameter neither writes it nor lets it (or a view of it)
    escape; any use not recognized as such counts as a write."""
    if not isinstance(node.ctx, ast.Load):
        return False  # rebound: the name may then alias anything
    if isinstance(parent, ast.Attribute):
        return parent.attr in _READ_ATTRS
    if isinstance(parent, ast.Subscript) and parent.value is node:
        return isinstance(parent.ctx, ast.Load) and _element_index(parent, ndim)
    if isinstance(parent, ast.For) and parent.iter is node:
        return ndim == 1  # iterating a vector yields scalars
    if isinstance(parent, ast.Call) and any(a is node for a in parent.args):
        if parent.keywords or any(isinstance(a, ast.Starred) for a in parent.args):
            return False
        if not isinstance(parent.func, ast.Name):
            return False
        if parent.func.id == "len" and fn.__globals__.get("len", len) is len:
            return True
        inner = getattr(fn.__globals__.get(parent.func.id), "__boomdyn_kernel__", None)
        if inner is None:
            return False  # numpy or other code: may write or keep it
        pos = next(i for i, a in enumerate(parent.args) if a is node)
        ndims = [ndim if i == pos else None for i in range(len(parent.args))]
        return pos not in written_params(inner, ndims, stack)
    return False


def written_params(fn, ndims, _stack=()) -> set:
    """Indices of the array parameters (``ndims[i]`` not None: its ndim) that kernel ``fn`` may
    write, or pass on to code that may, read from its source; conservative: any use other than
    reading an element, a size attribute, ``len``, iterating a vector or passing it to a kernel
    that only reads it counts as a write (also a rebinding of the name, a nested function, a
    ``slice`` object, a source that cannot be read)."""
    arrays = {i for i, n in enumerate(ndims) if n is not None}
    try:
        fdef = ast.parse(textwrap.dedent(inspect.getsource(fn))).body[0]
    except (OSError, TypeError, SyntaxError, IndexError):
        return arrays
    if fn in _stack or not isinstance(fdef, ast.FunctionDef):
        return arrays
    params = [a.arg for a in fdef.args.args]
    nodes = [n for stmt in fdef.body for n in ast.walk(stmt)]
    if len(params) != len(ndims) or any(
        isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef))
        or (isinstance(n, ast.Name) and n.id in ("slice", "globals", "locals", "exec", "eval"))
        for n in nodes
    ):
        return arrays
    parent = {c: p for p in nodes for c in ast.iter_child_nodes(p)}
    written = set()
    for i in arrays:
        for n in nodes:
            if isinstance(n, ast.Name) and n.id == params[i]:
                if n not in parent or not _use_is_read(n, parent[n], ndims[i], fn, (*_stack, fn)):
                    written.add(i)
                    break
    return written


def _numba_type(item):
    from numba.core import types

    if item[0] == "scalar":
        return {"float64": types.float64, "int64": types.int64, "bool": types.boolean}[item[1]]
    import numpy as np
    from numba.np.numpy_support import from_dtype

    return types.Array(from_dtype(np.dtype(item[1])), item[2], "A")


def _exports(rec: Recorder):
    """(specs, signatures, skipped): the signature table entry and numba signature of each
    kernel to export, and why the others are not."""
    from boomdyn.base import jit

    specs, sigs, skipped = {}, {}, []
    for key in sorted(rec.sigs):
        fn, found = rec.fns[key], rec.sigs[key]
        (sig,) = found if len(found) == 1 else (None,)
        module = sys.modules.get(fn.__module__)
        if sig is None:
            skipped.append(f"{key} ({len(found)} signatures)")
        elif any(item is None for item in sig):
            skipped.append(f"{key} (argument types)")
        elif (
            "." in fn.__qualname__
            or getattr(getattr(module, fn.__name__, None), "__boomdyn_kernel__", None) is not fn
        ):
            skipped.append(f"{key} (not a module-level kernel)")
        else:
            argtypes = tuple(_numba_type(item) for item in sig)
            disp = jit.jit_dispatcher(fn)
            disp.compile(argtypes)
            sigs[key] = disp.overloads[argtypes].signature.return_type(*argtypes)
            ndims = [item[2] if item[0] == "array" else None for item in sig]
            w = written_params(fn, ndims)
            specs[key] = [
                [*item, i in w] if item[0] == "array" else list(item) for i, item in enumerate(sig)
            ]
    return specs, sigs, skipped


#: the argument check in C (``ok(spec, *args)``: True if every argument is exactly of its
#: exported type; ``spec``: 4 bytes per argument, kind f/i/b/a, numpy type number, ndim, written):
#: the same rules as :func:`boomdyn.base.jit._arg_check` at ~5 ns an argument instead of ~50-100
CHECKER_C = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

static PyObject *t_f64 = NULL, *t_i64 = NULL, *t_bool = NULL;

static PyObject *setup(PyObject *self, PyObject *args) {
    PyObject *f, *i, *b;
    if (!PyArg_ParseTuple(args, "O!O!O!", &PyType_Type, &f, &PyType_Type, &i, &PyType_Type, &b))
        return NULL;
    Py_XSETREF(t_f64, Py_NewRef(f));
    Py_XSETREF(t_i64, Py_NewRef(i));
    Py_XSETREF(t_bool, Py_NewRef(b));
    Py_RETURN_NONE;
}

static PyObject *ok(PyObject *self, PyObject *const *args, Py_ssize_t n) {
    if (n < 1 || !PyBytes_CheckExact(args[0]) || !t_f64) {
        PyErr_SetString(PyExc_TypeError, "ok(spec: bytes, *args) after setup()");
        return NULL;
    }
    const unsigned char *s = (const unsigned char *)PyBytes_AS_STRING(args[0]);
    if (PyBytes_GET_SIZE(args[0]) != 4 * (n - 1)) Py_RETURN_FALSE;
    for (Py_ssize_t k = 1; k < n; k++, s += 4) {
        PyObject *o = args[k];
        PyTypeObject *t = Py_TYPE(o);
        if (s[0] == 'f') {
            if (t != &PyFloat_Type && t != (PyTypeObject *)t_f64) Py_RETURN_FALSE;
        } else if (s[0] == 'i') {
            if (t == &PyLong_Type) {
                int overflow;
                long long v = PyLong_AsLongLongAndOverflow(o, &overflow);
                if (overflow || (v == -1 && PyErr_Occurred())) {
                    PyErr_Clear();
                    Py_RETURN_FALSE; /* beyond int64: the JIT types it uint64 */
                }
            } else if (t != (PyTypeObject *)t_i64) Py_RETURN_FALSE;
        } else if (s[0] == 'b') {
            if (t != &PyBool_Type && t != (PyTypeObject *)t_bool) Py_RETURN_FALSE;
        } else if (s[0] == 'a') {
            if (t != &PyArray_Type) Py_RETURN_FALSE; /* no subclass */
            PyArrayObject *a = (PyArrayObject *)o;
            PyArray_Descr *d = PyArray_DESCR(a);
            if (d->type_num != s[1] || PyArray_NDIM(a) != s[2] || !PyArray_ISNBO(d->byteorder))
                Py_RETURN_FALSE;
            if (s[3] && !(PyArray_ISALIGNED(a) && PyArray_ISWRITEABLE(a))) Py_RETURN_FALSE;
        } else Py_RETURN_FALSE;
    }
    Py_RETURN_TRUE;
}

static PyMethodDef methods[] = {
    {"setup", setup, METH_VARARGS, "setup(np.float64, np.int64, np.bool_)"},
    {"ok", (PyCFunction)(void (*)(void))ok, METH_FASTCALL, "ok(spec, *args) -> bool"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "_boomdyn_argcheck", NULL, -1, methods};

PyMODINIT_FUNC PyInit__boomdyn_argcheck(void) {
    import_array();
    return PyModule_Create(&moddef);
}
"""


def build_checker(out_dir) -> Path | None:
    """Compile :data:`CHECKER_C` into ``out_dir`` (with the C toolchain pycc uses); its path, or
    None if it cannot be built (the kernels then check their arguments in Python)."""
    import importlib.machinery

    try:
        from numba.pycc.platform import Toolchain

        tc = Toolchain()
        src = Path(out_dir, "_boomdyn_argcheck.c")
        src.write_text(CHECKER_C)
        objs = tc.compile_objects(
            [str(src)], str(out_dir), include_dirs=tc.get_python_include_dirs()
        )
        out = Path(out_dir, "_boomdyn_argcheck" + importlib.machinery.EXTENSION_SUFFIXES[0])
        tc.link_shared(
            str(out),
            objs,
            tc.get_python_libraries(),
            tc.get_python_library_dirs(),
            export_symbols=["PyInit__boomdyn_argcheck"],
        )
        return out
    except Exception as e:  # noqa: BLE001 - no compiler or headers: the Python check remains
        print(f"aot: no C argument check ({type(e).__name__}: {e})", file=sys.stderr)
        return None


# -- 3. validation ------------------------------------------------------------------------------


def _same(x, y) -> bool:
    """Bit-for-bit equality of two kernel outputs (arrays, scalars, tuples, None)."""
    import numpy as np

    if isinstance(x, tuple) or isinstance(y, tuple):
        return (
            isinstance(x, tuple)
            and isinstance(y, tuple)
            and len(x) == len(y)
            and all(map(_same, x, y))
        )
    if x is None or y is None:
        return x is None and y is None
    x, y = np.asarray(x), np.asarray(y)
    return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


def _refuse(*args):
    raise TypeError("the argument check sent a recorded call to the JIT")


def replay(path) -> list:
    """Run each recorded call of ``path`` (pickle: key -> [(args, args after, returned)] of the
    JIT) through the kernel as the AOT build serves it, with its fallback to the JIT disabled;
    the keys whose outputs differ from the JIT's bit for bit, or whose call was refused."""
    import importlib

    bad = []
    for key, calls in sorted(pickle.loads(Path(path).read_bytes()).items()):
        module, name = key.split(":")
        w = getattr(importlib.import_module(module), name)
        g = getattr(w, "__globals__", {})
        if getattr(w, "__boomdyn_aot__", None) is None or "_jit" not in g:
            bad.append(f"{key} (not served by the AOT build)")
            continue
        fallback, g["_jit"] = g["_jit"], lambda: _refuse
        try:
            for args, after, ret in calls:
                a = copy.deepcopy(args)
                if not (_same(w(*a), ret) and _same(a, after)):
                    bad.append(f"{key} (differs from the JIT)")
                    break
        except TypeError as e:
            bad.append(f"{key} ({e})")
        finally:
            g["_jit"] = fallback
    return bad


def validate(path) -> dict:
    """In a fresh interpreter whose kernels come from the build under test: the replay of the
    recorded calls, then the validation cases."""
    from boomdyn.base import jit

    out = dict(aot=jit.aot_in_use(), c_check=jit._aot()[2] is not None, bad=replay(path))
    out["numba_after_replay"] = "numba" in sys.modules
    out["digest"] = _digest(_runs(2.0, VALIDATION))
    out["numba"] = "numba" in sys.modules
    out["jit_kernels"] = sorted(jit._DISPATCHERS)
    return out


#: kernels whose recorded calls are not replayed: their arguments hold a Pinocchio context (an
#: address valid only in the recording process) and they write Pinocchio's own data through it,
#: which copies of the arguments do not hold; the validation cases run them instead
NOT_REPLAYED = ("boomdyn.sim.compiled:",)


def _references(rec: Recorder, keys) -> dict:
    """key -> [(args, args after the JIT's call, returned value)] for the sampled calls (not
    for :data:`NOT_REPLAYED` kernels)."""
    from boomdyn.base import jit

    refs = {}
    for key in keys:
        if key.startswith(NOT_REPLAYED):
            continue
        disp, calls = jit.jit_dispatcher(rec.fns[key]), []
        for args in rec.kept[key]:
            a = copy.deepcopy(args)
            calls.append((args, a, disp(*a)))
        refs[key] = calls
    return refs


# -- 4. build and install -----------------------------------------------------------------------


def _install(tmp: Path, name: str, table: dict) -> Path:
    """Copy the validated module, its C argument check (if built) and its recorded calls
    (``tests/test_aot.py`` replays them) into the cache folder under names of their own, then the
    table (naming them) by an atomic rename; remove this tree's superseded files older than ten
    minutes (a concurrent build's fresh files are never among them)."""
    import importlib.machinery

    from boomdyn.base import jit

    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    dest = jit.cache_dir()
    dest.mkdir(parents=True, exist_ok=True)
    so = dest / f"{name}-{os.getpid()}-{secrets.token_hex(6)}{suffix}"
    files = {"module_file": (tmp / f"{name}{suffix}", so)}
    files["calls_file"] = (tmp / "calls.pkl", so.with_name(so.name + ".calls.pkl"))
    if table.get("checker_file"):
        files["checker_file"] = (
            tmp / table["checker_file"],
            so.with_name(so.name + ".check" + suffix),
        )
    if table.get("entries_file"):  # the entries' code (marshal, this Python's)
        files["entries_file"] = (tmp / table["entries_file"], so.with_name(so.name + ".entries"))
    for src, dst in files.values():
        part = dest / f".tmp-{dst.name}"
        part.write_bytes(src.read_bytes())
        os.replace(part, dst)
    table = dict(table, **{k: dst.name for k, (_, dst) in files.items()})
    table["sha256"] = {k: jit.file_digest(dst) for k, (_, dst) in files.items()}
    part = dest / f".tmp-{os.getpid()}-{secrets.token_hex(6)}-{name}.json"
    part.write_text(json.dumps(table, indent=1))
    os.replace(part, dest / f"{name}.json")  # the table last: it makes the build usable
    keep = {dst for _, dst in files.values()}
    mine = re.compile(rf"{name}-\d+-[0-9a-f]{{12}}{re.escape(suffix)}(\..*)?")
    for old in dest.glob(f"{name}-*"):
        try:  # this tree's superseded builds: named as the build names them, nothing else
            fresh = time.time() - old.lstat().st_mtime <= 600
            if old not in keep and mine.fullmatch(old.name) and not fresh:
                old.unlink()
        except OSError:
            pass
    prune(dest, name)
    return so


#: builds of other source trees kept in the cache folder (the newest; e.g. a few checkouts)
KEEP_BUILDS = 4


def _table_of(t: Path) -> dict | None:
    """The table of an AOT build that boomdyn installed at ``t`` (named as one, a JSON object
    with its source hash and the files it names), or None: anything else is not ours."""
    if not re.fullmatch(r"boomdyn_kernels_[0-9a-f]{16}\.json", t.name):
        return None
    from boomdyn.base.cache import read_regular

    raw = read_regular(t)
    try:
        table = json.loads(raw) if raw is not None else None
    except ValueError:
        return None
    if not isinstance(table, dict) or "source_hash" not in table:
        return None
    return table


def prune(dest: Path, current: str, keep: int = KEEP_BUILDS) -> list:
    """Remove the builds of other source trees beyond the ``keep`` newest (by their table's
    time): the cache folder stays bounded however often the sources change. A build's table goes
    first (the build is then unusable, as if never made), then the files it names; a process
    loading one at that moment falls back to the JIT. Only boomdyn's own builds (their tables
    and the files those name) are ever removed: the folder may be a user's
    (``$BOOMDYN_AOT_DIR``). Returns the removed builds' names."""
    from boomdyn.base import jit

    tables = []
    for t in dest.glob("boomdyn_kernels_*.json"):
        table = _table_of(t)
        if table is None:
            continue
        try:
            tables.append((t.stat().st_mtime, t, table))
        except OSError:
            pass
    tables.sort(key=lambda x: x[0], reverse=True)
    old = [(t, table) for _, t, table in tables if t.stem != current][keep:]
    for t, table in old:
        try:
            t.unlink()
        except OSError:
            continue
        for key in (*jit.BUILD_FILES, "calls_file"):
            name = table.get(key)
            if isinstance(name, str) and name.startswith(t.stem + "-") and "/" not in name:
                f = dest / name
                with contextlib.suppress(OSError):
                    if f.is_file() and not f.is_symlink():  # never a folder or a link
                        f.unlink()
    return [t.stem for t, _ in old]


def _shim_for(sigs: dict) -> str | None:
    """The file name of the Pinocchio shim (:mod:`boomdyn.base.native`) the exported kernels
    call (those of :mod:`boomdyn.sim.compiled`: recorded only where the shim is built), or None.
    The module is not linked against it (undefined symbols, resolved when it loads): the loader
    (:func:`boomdyn.base.jit._load_aot`) checks the shim and loads it first, globally."""
    from boomdyn.base import native

    if not any(k.startswith("boomdyn.sim.compiled:") for k in sigs):
        return None
    path = native.find()
    return None if path is None else path.name


def build(verbose: bool = True) -> Path | None:
    """Build, validate and install the AOT module of this source tree; returns its path, or None
    when validation failed (nothing installed)."""
    import importlib.machinery

    from boomdyn.base import jit, native

    jit.prepare_numba()  # numba's compilations (the build's source) cached for this tree only
    from numba.pycc import CC

    if jit.aot_in_use():
        raise RuntimeError("run the build with BOOMDYN_NO_AOT=1 (the JIT must do the workload)")
    t0 = time.perf_counter()
    digest = jit.source_hash()  # before the workload imports the sources; checked again below
    rec = jit.CALL_HOOK = Recorder()
    try:
        _runs(1.0)
        reference = _digest(_runs(2.0, VALIDATION))
    finally:
        jit.CALL_HOOK = None
    name = jit.module_name(digest)
    specs, sigs, skipped = _exports(rec)
    cc = CC(name)
    for key, sig in sigs.items():
        cc.export(jit.export_name(key), sig)(jit.jit_dispatcher(rec.fns[key]).py_func)
    refs = _references(rec, sigs)
    with tempfile.TemporaryDirectory() as tmp:
        cc.output_dir = tmp
        cc.verbose = False
        cc.compile()
        table = dict(validated=True, source_hash=digest, kernels=specs)
        shim = _shim_for(sigs)
        if shim is not None:
            table["native_file"] = shim
        checker = build_checker(tmp)
        if checker is not None:
            table["checker_file"] = checker.name
            texts = {jit.entry_source(len(spec)) for spec in specs.values()}
            Path(tmp, "entries.marshal").write_bytes(jit.entry_code(sorted(texts)))
            table["entries_file"] = "entries.marshal"
        suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
        staged = dict(table, module_file=name + suffix)  # as installed, for the validation
        staged["sha256"] = {
            k: jit.file_digest(Path(tmp, staged[k])) for k in jit.BUILD_FILES if staged.get(k)
        }
        Path(tmp, f"{name}.json").write_text(json.dumps(staged))
        Path(tmp, "calls.pkl").write_bytes(pickle.dumps(refs))
        env = {k: v for k, v in os.environ.items() if k != "BOOMDYN_NO_AOT"}
        env["BOOMDYN_AOT_DIR"] = tmp
        env["BOOMDYN_NATIVE_DIR"] = str(native.shim_dir())  # the shim stays where it is
        code = (
            "import json, sys; from boomdyn.study import aot\n"
            f"print(json.dumps(aot.validate({str(Path(tmp, 'calls.pkl'))!r})))"
        )
        p = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
        )
        try:
            got = json.loads(p.stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            got = {}
        ok = got.get("aot") is True and not got.get("bad") and got.get("digest") == reference
        ok = ok and p.returncode == 0 and not got.get("numba_after_replay")
        ok = ok and got.get("c_check") == (checker is not None)
        if jit.source_hash() != digest:  # edited during the build: what ran is not what hashes
            ok, got = False, dict(bad=["the sources changed during the build"])
        if verbose:
            print(
                f"aot: {len(specs)} kernels exported ({sum(map(len, refs.values()))} recorded "
                f"calls replayed), not exported: {', '.join(skipped) or '-'}",
                file=sys.stderr,
            )
        if not ok:
            if verbose:
                why = got.get("bad") or (p.stderr.strip().splitlines() or ["no output"])[-1]
                print(f"aot: validation FAILED, nothing installed: {why}", file=sys.stderr)
            return None
        so = _install(Path(tmp), name, table)
    if verbose:
        jit_used = ", ".join(got["jit_kernels"]) if got["numba"] else ""
        print(
            f"aot: validated (recorded calls and the validation cases bit for bit as with the "
            f"JIT), installed {so} ({time.perf_counter() - t0:.0f} s; argument check in "
            f"{'C' if checker is not None else 'Python'})"
            + (f"; the validation cases still used the JIT for {jit_used}" if jit_used else ""),
            file=sys.stderr,
        )
    return so


def main(argv=None) -> int:
    """``python -m boomdyn.study.aot [--auto]``: build (exit 1 if validation fails); with
    ``--auto``, only if no valid build of this source tree exists, and never fail: a failed
    build prints one line and numba's JIT does the work."""
    argv = sys.argv[1:] if argv is None else argv
    auto = "--auto" in argv
    if auto or not os.environ.get("BOOMDYN_NO_AOT"):
        from boomdyn.base import jit

        if os.environ.get("BOOMDYN_NO_NUMBA") or not jit.HAVE_NUMBA:
            print("aot: no numba, nothing to build", file=sys.stderr)
            return 0 if auto else 1
        if auto and jit.find_build() is not None:
            return 0
        env = dict(os.environ, BOOMDYN_NO_AOT="1")  # the workload must run on the JIT
        cmd = [sys.executable, "-m", "boomdyn.study.aot"]
        if not auto:
            return subprocess.run(cmd, env=env).returncode
        with heartbeat(
            "aot: compiling and validating the numba kernels of this source tree",
            "3-8 min on two cores; again after any edit of the sources",
        ):
            p = subprocess.run(cmd, env=env, capture_output=True, text=True)
        lines = p.stderr.strip().splitlines() or ["no output"]
        if p.returncode == 0:
            print(lines[-1], file=sys.stderr)
            return 0
        print(f"aot: no build ({lines[-1][:300]}); numba's JIT will be used", file=sys.stderr)
        return 0
    return 0 if build() is not None else 1


if __name__ == "__main__":
    sys.exit(main())
