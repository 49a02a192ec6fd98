"""``njit``: the compiled kernels, from an ahead-of-time build, numba's JIT, or plain Python.

The aerodynamic, dynamics and integrator kernels are written once, in plain scalar Python that
numba compiles. Where they come from, in order:

1. **an ahead-of-time (AOT) build** of exactly this source tree (``make aot``, i.e. ``python -m
   boomdyn.study.aot``; numba's ``pycc`` turns the same kernels into an ordinary extension
   module). Loading it costs ~1 ms and needs no numba at all; numba's JIT costs ~0.2 s of import
   and ~0.35 s of first load from its cache (its type registries, which import scipy.linalg) in
   every process, which was most of a short ``boomdyn run``. The build is used only when the
   SHA-256 of every ``.py`` file of ``boomdyn`` and ``aero`` and the numba, numpy and Python
   versions match the ones it was built and validated from (the build checks that a run gives the
   same bytes as with the JIT); any edit falls back to 2. Each AOT function checks the dtype and
   dimension of its array arguments at every call (an AOT function has one signature and, unlike
   the JIT, does not check them itself) and hands any other call to the JIT;
2. **numba's JIT** with its on-disk cache, as before (imported only when a kernel needs it when
   an AOT build is in use);
3. **plain Python** (``BOOMDYN_NO_NUMBA=1``, or numba not installed): same code, slower.

1 is opt-in: ``BOOMDYN_AOT=1`` (``tests/test_aero.py::test_receiver_signs`` fails with it, a
defect not yet found); ``BOOMDYN_NO_AOT=1`` skips 1 in any case (the build itself runs so).
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
import types
from pathlib import Path

_NO_NUMBA = bool(os.environ.get("BOOMDYN_NO_NUMBA"))
#: the AOT build is opt-in (``BOOMDYN_AOT=1``): one unit test (tests/test_aero.py receiver signs)
#: still differs with it, so it is not the default until that is understood
_NO_AOT = _NO_NUMBA or bool(os.environ.get("BOOMDYN_NO_AOT")) or not os.environ.get("BOOMDYN_AOT")

#: every decorated kernel, key -> plain Python function (the build compiles these)
KERNELS: dict = {}

_ROOT = Path(__file__).resolve().parents[2]  # holds the boomdyn and aero packages


def kernel_key(fn) -> str:
    """``module:qualname`` of a kernel, its name in the AOT build."""
    return f"{fn.__module__}:{fn.__qualname__}"


def export_name(key: str) -> str:
    return key.replace(".", "_").replace(":", "__")


def cache_dir() -> Path:
    """Folder of the AOT builds: ``$BOOMDYN_AOT_DIR``, else ``$XDG_CACHE_HOME/boomdyn``, else
    ``~/.cache/boomdyn``."""
    if os.environ.get("BOOMDYN_AOT_DIR"):
        return Path(os.environ["BOOMDYN_AOT_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "boomdyn"


def _numba_version_bytes() -> bytes:
    """numba's ``_version.py`` as bytes (its version, read without importing numba or the ~0.1 s
    of importlib.metadata)."""
    spec = importlib.util.find_spec("numba")
    if spec is None or spec.origin is None:
        return b"none"
    f = Path(spec.origin).parent / "_version.py"
    return f.read_bytes() if f.is_file() else spec.origin.encode()


def source_hash() -> str:
    """SHA-256 (hex, first 16) over every .py file of boomdyn and aero (relative path and bytes)
    and the numba, numpy and Python versions: the identity an AOT build is valid for."""
    import numpy as np

    h = hashlib.sha256()
    for top in ("boomdyn", "aero"):
        for p in sorted((_ROOT / top).rglob("*.py")):
            h.update(str(p.relative_to(_ROOT)).encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(_numba_version_bytes() + f"{np.__version__} {sys.version}".encode())
    return h.hexdigest()[:16]


def module_name(digest: str) -> str:
    return f"boomdyn_kernels_{digest}"


def _load_aot():
    """(module, specs) of the AOT build of this source tree, or (None, {})."""
    if _NO_AOT:
        return None, {}
    try:
        name = module_name(source_hash())
        d = cache_dir()
        spec_file = d / f"{name}.json"
        if not spec_file.is_file():
            return None, {}
        specs = json.loads(spec_file.read_text())
        suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
        path = d / f"{name}{suffix}"
        if not path.is_file() or not specs.get("validated"):
            return None, {}
        loader = importlib.machinery.ExtensionFileLoader(name, str(path))
        spec = importlib.util.spec_from_file_location(name, str(path), loader=loader)
        mod = importlib.util.module_from_spec(spec)
        loader.exec_module(mod)
        return mod, specs["kernels"]
    except Exception:  # an unreadable or foreign build: the JIT does the same work
        return None, {}


_AOT: list = []  # [(module, specs)] once loaded


def _aot():
    if not _AOT:
        _AOT.append(_load_aot())
    return _AOT[0]


def aot_in_use() -> bool:
    """True when the kernels come from an AOT build of this source tree."""
    return _aot()[0] is not None


_DISPATCHERS: dict = {}  # key -> numba dispatcher (JIT), made on demand


def _numba_njit():
    from numba import njit as numba_njit

    return numba_njit


def jit_dispatcher(fn):
    """The numba JIT dispatcher of kernel ``fn``. Kernels it calls are bound to their JIT
    dispatchers too (in a copy of its globals), since numba cannot call an AOT function."""
    key = kernel_key(fn)
    if key not in _DISPATCHERS:  # at a first call (its module loaded)
        g = dict(fn.__globals__)
        for name in fn.__code__.co_names:  # the globals the kernel reads
            inner = getattr(g.get(name), "__boomdyn_kernel__", None)
            if inner is not None and inner is not fn:
                g[name] = jit_dispatcher(inner)
        clone = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
        clone.__qualname__, clone.__module__, clone.__doc__ = (
            fn.__qualname__,
            fn.__module__,
            fn.__doc__,
        )
        _DISPATCHERS[key] = _numba_njit()(cache=True, fastmath=False, nogil=True)(clone)
    return _DISPATCHERS[key]


def _checked(fn, aot_fn, spec):
    """``aot_fn`` behind a check of each array argument's dtype and ndim (generated code: one
    ``is`` and one ``==`` per array, ~40 ns each); any other call goes to the JIT."""
    import numpy as np

    args = ", ".join(f"a{i}" for i in range(len(spec)))
    conds = [
        f"a{i}.dtype is _dt{i} and a{i}.ndim == {s[2]}"
        for i, s in enumerate(spec)
        if s[0] == "array"
    ]
    env = {"_aot": aot_fn, "_jit": lambda: jit_dispatcher(fn)}
    env.update({f"_dt{i}": np.dtype(s[1]) for i, s in enumerate(spec) if s[0] == "array"})
    src = f"def {fn.__name__}({args}):\n"
    if conds:
        src += f"    if {' and '.join(conds)}:\n        return _aot({args})\n"
        src += f"    return _jit()({args})\n"
    else:
        src += f"    return _aot({args})\n"
    exec(src, env)  # noqa: S102 - generated from the build's own signature table
    w = env[fn.__name__]
    w.__doc__, w.__qualname__, w.__module__ = fn.__doc__, fn.__qualname__, fn.__module__
    w.__boomdyn_kernel__ = fn
    w.__boomdyn_aot__ = aot_fn
    return w


def direct(kernel):
    """The callable behind ``kernel`` (a function made by :func:`njit`) without the per-call
    argument check of the AOT build: the AOT function itself, else numba's dispatcher (which
    dispatches on the types itself), else the plain function.

    Only for a caller that passes the types the kernel is always called with from that call
    site (its own float64 buffers, checked once), on a hot path where the check of every array
    (~60 ns each) is a real share; a wrong dtype or dimension reads garbage from an AOT function.
    """
    aot_fn = getattr(kernel, "__boomdyn_aot__", None)
    if aot_fn is not None:
        return aot_fn
    fn = getattr(kernel, "__boomdyn_kernel__", kernel)
    return jit_dispatcher(fn) if HAVE_NUMBA else fn


def _lazy(fn):
    """A kernel compiled by the JIT at its first call (missing from the AOT build, or no AOT
    build: then numba is imported only when a kernel first runs, not when a module defining one
    is imported, e.g. for ``--help``). The first call rebinds the module's name to the numba
    dispatcher, so later calls from that module go to numba directly."""

    def call(*args):
        disp = jit_dispatcher(fn)
        mod = sys.modules.get(fn.__module__)
        if mod is not None and getattr(mod, fn.__name__, None) is call:
            setattr(mod, fn.__name__, disp)
        return disp(*args)

    call.__doc__, call.__qualname__, call.__module__ = fn.__doc__, fn.__qualname__, fn.__module__
    call.__boomdyn_kernel__ = fn
    return call


try:
    if _NO_NUMBA or importlib.util.find_spec("numba") is None:
        raise ImportError
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised with BOOMDYN_NO_NUMBA=1
    HAVE_NUMBA = False


def njit(fn):
    """Compile kernel ``fn`` (see the module docstring for where the machine code comes from)."""
    KERNELS[kernel_key(fn)] = fn
    if not HAVE_NUMBA:
        return fn
    mod, specs = _aot()
    key = kernel_key(fn)
    if mod is None:
        return _lazy(fn)
    if key in specs:
        return _checked(fn, getattr(mod, export_name(key)), specs[key])
    return _lazy(fn)
