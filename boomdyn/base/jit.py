"""``njit``: the compiled kernels, from an ahead-of-time build, numba's JIT, or plain Python.

The aerodynamic, dynamics and integrator kernels are written once, in plain scalar Python that
numba compiles. Where they come from, in order:

1. **an ahead-of-time (AOT) build** of exactly this source tree (``python -m boomdyn.study.aot``,
   run by ``make venv``, ``make demo``, ``make test`` and ``make bench`` when missing, or ``make
   aot``; numba's ``pycc`` turns the same kernels into an ordinary extension module). Loading it
   costs ~1 ms and needs no numba at all; numba's JIT costs ~0.2 s of import and ~0.35 s of first
   load from its cache (its type registries, which import scipy.linalg) in every process, which
   was most of a short ``boomdyn run``. The build is used only when the SHA-256 of every ``.py``
   file of ``boomdyn`` and ``aero`` and the numba, numpy and Python versions match the ones it was
   built and validated from (:mod:`boomdyn.study.aot`); any edit falls back to 2. An AOT function
   has one signature and, unlike the JIT, checks nothing itself (a float passed for an int64 is
   truncated, a wrong dtype reads garbage, a wrong ndim crashes, a read-only array is written), so
   each one is called through a check of the exact type of every argument (:func:`_checked`),
   and any call whose types are not exactly the exported ones goes to the JIT;
2. **numba's JIT** with its on-disk cache (imported only when a kernel first needs it);
3. **plain Python** (``BOOMDYN_NO_NUMBA=1``, or numba not installed): same code, slower.

``BOOMDYN_NO_AOT=1`` skips 1 (the build's own workload runs so).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
import types
from pathlib import Path

from boomdyn.base.cache import cache_dir, read_regular

_NO_NUMBA = bool(os.environ.get("BOOMDYN_NO_NUMBA"))
_NO_AOT = _NO_NUMBA or bool(os.environ.get("BOOMDYN_NO_AOT"))

#: every decorated kernel, key -> plain Python function (the build compiles these)
KERNELS: dict = {}

_ROOT = Path(__file__).resolve().parents[2]  # holds the boomdyn and aero packages


def kernel_key(fn) -> str:
    """``module:qualname`` of a kernel, its name in the AOT build."""
    return f"{fn.__module__}:{fn.__qualname__}"


def export_name(key: str) -> str:
    return key.replace(".", "_").replace(":", "__")


def _numba_version_bytes() -> bytes:
    """numba's ``_version.py`` as bytes (its version, read without importing numba or the ~0.1 s
    of importlib.metadata)."""
    spec = importlib.util.find_spec("numba")
    if spec is None or spec.origin is None:
        return b"none"
    f = Path(spec.origin).parent / "_version.py"
    return f.read_bytes() if f.is_file() else spec.origin.encode()


def source_hash() -> str:
    """SHA-256 (hex, first 16) over every .py file of boomdyn and aero (relative path and bytes),
    the numba, numpy and Python versions and the identity of the installed Pinocchio shim
    (:mod:`boomdyn.base.native`, or none: a build made with the shim holds the compiled loops
    that call it): the identity an AOT build is valid for."""
    import numpy as np

    from boomdyn.base.native import installed_identity

    h = hashlib.sha256()
    for top in ("boomdyn", "aero"):
        for p in sorted((_ROOT / top).rglob("*.py")):
            h.update(str(p.relative_to(_ROOT)).encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(_numba_version_bytes() + f"{np.__version__} {sys.version}".encode())
    h.update(f" shim {installed_identity()}".encode())
    return h.hexdigest()[:16]


def module_name(digest: str) -> str:
    return f"boomdyn_kernels_{digest}"


def find_build(digest: str | None = None):
    """(module name, path of the extension module, signature table) of the validated AOT build of
    this source tree (or of ``digest``) in :func:`cache_dir`, or None. The table (JSON, written
    last and atomically by the build) names the module file, which no build overwrites: two
    concurrent builds leave one complete pair."""
    name = module_name(digest or source_hash())
    d = cache_dir()
    raw = read_regular(d / f"{name}.json")  # never a FIFO's blocking read
    try:
        table = json.loads(raw) if raw is not None else None
    except ValueError:
        return None
    if not isinstance(table, dict) or not table.get("validated"):
        return None
    path = d / str(table.get("module_file", ""))
    if path.parent != d or not path.is_file() or not _files_intact(d, table):
        return None
    if table.get("native_file") and _native_file(table) is None:
        return None  # its compiled loops' shim is gone (pruned, or the cache moved): stale
    return name, path, table


#: the files of an AOT build whose bytes its table's SHA-256 digests vouch for
BUILD_FILES = ("module_file", "checker_file", "entries_file")


def file_digest(path) -> str | None:
    """SHA-256 (hex) of the bytes of regular file ``path``; None if it is none (missing, a
    link, a FIFO, a device)."""
    data = read_regular(path)
    return None if data is None else hashlib.sha256(data).hexdigest()


def _files_intact(d: Path, table: dict) -> bool:
    """Whether every file an AOT build's table names has the SHA-256 recorded when it was
    installed (always hashed, a few ms: a truncated or corrupted module is never handed to the
    dynamic loader, whose failure on a damaged ELF file is a bus error or an illegal
    instruction, not an exception). A table without digests is not trusted."""
    digests = table.get("sha256")
    if not isinstance(digests, dict):
        return False
    for key in BUILD_FILES:
        if not table.get(key) and key != "module_file":
            continue
        path = d / str(table.get(key))
        if path.parent != d or digests.get(key) is None or digests.get(key) != file_digest(path):
            return False
    return True


def _native_file(table):
    """The intact Pinocchio shim (:mod:`boomdyn.base.native`) an AOT build's compiled loops
    call, or None."""
    from boomdyn.base import native

    path = native.shim_dir() / str(table["native_file"])
    return path if path.parent == native.shim_dir() and native._intact(path) else None


def _load_extension(name: str, path) -> types.ModuleType:
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, str(path), loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def _load_aot():
    """(module, specs, C argument check or None) of the AOT build of this source tree, or
    (None, {}, None)."""
    if _NO_AOT:
        return None, {}, None
    try:
        found = find_build()
        if found is None:
            return None, {}, None
        name, path, table = found
        if table.get("native_file"):  # the shim first, its symbols global: the module calls them
            from boomdyn.base import native

            if not native.preload(_native_file(table)):
                return None, {}, None
        mod = _load_extension(name, path)
        ok = None
        if table.get("checker_file"):
            import numpy as np

            chk = _load_extension("_boomdyn_argcheck", path.parent / table["checker_file"])
            chk.setup(np.float64, np.int64, np.bool_)
            ok = chk.ok
            if table.get("entries_file"):
                _load_entry_code(path.parent / str(table["entries_file"]))
        return mod, table["kernels"], ok
    except Exception:  # an unreadable or foreign build: the JIT does the same work
        return None, {}, None


_AOT: list = []  # [(module, specs, C check)] once loaded


def _aot():
    if not _AOT:
        _AOT.append(_load_aot())
    return _AOT[0]


def aot_in_use() -> bool:
    """True when the kernels come from an AOT build of this source tree."""
    return _aot()[0] is not None


def aot_exported(kernel) -> bool:
    """Whether the AOT build in use exports ``kernel`` (a decorated kernel)."""
    fn = getattr(kernel, "__boomdyn_kernel__", kernel)
    return kernel_key(fn) in _aot()[1]


_DISPATCHERS: dict = {}  # key -> numba dispatcher (JIT), made on demand


def _numba_njit():
    prepare_numba()
    from numba import njit as numba_njit

    return numba_njit


_NUMBA_READY: list = []
#: numba caches of other source trees kept besides this one's (the newest by use)
NUMBA_CACHES_KEPT = 3


def prepare_numba() -> None:
    """Before numba compiles a kernel here: its on-disk cache goes to a folder of this source
    tree's identity, ``cache_dir()/numba/<source_hash()>``, unless ``NUMBA_CACHE_DIR`` is set.
    numba checks a cached function against its own source file only, not against the kernels
    it calls: a caller cached before an edit of a callee in another file would keep the callee's
    old code (and an AOT build, made from numba's compilations, with it). The caches of other
    trees beyond the newest :data:`NUMBA_CACHES_KEPT` are removed."""
    if _NUMBA_READY:
        return
    _NUMBA_READY.append(True)
    seal_numba_cache()
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    d = cache_dir() / "numba" / source_hash()
    try:
        d.mkdir(parents=True, exist_ok=True)
        (d / NUMBA_CACHE_MARK).touch()  # made by boomdyn: the only folders pruning may remove
        os.utime(d)
    except OSError:  # nowhere to keep it: numba's own default (next to the sources)
        return
    _prune_numba_caches(d)
    os.environ["NUMBA_CACHE_DIR"] = str(d)
    if "numba" in sys.modules:  # imported before: it read its configuration then
        from numba.core import config

        config.CACHE_DIR = str(d)


#: the end of a sealed numba cache file: this mark, then the SHA-256 of everything before it
_SEAL = b"\nboomdyn-sha256:"


def _sealed(payload: bytes) -> bytes:
    return payload + _SEAL + hashlib.sha256(payload).digest()


def _unsealed(raw: bytes | None) -> bytes | None:
    """The payload of a sealed cache file, or None if it is not one or its bytes are not the
    ones sealed (truncated, corrupted, written without a seal)."""
    n = len(_SEAL) + 32
    if raw is None or len(raw) < n or raw[-n:-32] != _SEAL:
        return None
    payload = raw[:-n]
    return payload if hashlib.sha256(payload).digest() == raw[-32:] else None


def seal_numba_cache() -> None:
    """numba's on-disk cache, checked: each index and data file numba writes carries the SHA-256
    of its bytes, and a file that does not match (truncated, corrupted at the same size, written
    by another program) is read as missing, so numba compiles the function again and rewrites it,
    instead of loading damaged machine code (a damaged data file crashed every command with an
    illegal instruction, a truncated one with a pickle traceback). numba's own load and save
    (``numba.core.caching.IndexDataCacheFile``), with the check added; left as numba has them
    where that class is not the one this was written for (numba 0.59 to 0.6x)."""
    import io
    import pickle

    try:
        from numba.core import caching
    except ImportError:
        return
    cls = getattr(caching, "IndexDataCacheFile", None)
    needed = ("_save_index", "_load_index", "_save_data", "_load_data", "_open_for_write")
    if cls is None or getattr(cls, "_boomdyn_sealed", False):
        return
    if not all(hasattr(cls, a) for a in (*needed, "_dump", "_data_path")):
        return

    def _save_index(self, overloads):
        payload = pickle.dumps(self._version, protocol=-1) + self._dump(
            (self._source_stamp, overloads)
        )
        with self._open_for_write(self._index_path) as f:
            f.write(_sealed(payload))

    def _load_index(self):
        payload = _unsealed(read_regular(self._index_path))
        if payload is None:  # missing or damaged: an empty index (compiled, then rewritten)
            return {}
        f = io.BytesIO(payload)
        try:
            if pickle.load(f) != self._version:
                return {}
            stamp, overloads = pickle.loads(f.read())
        except Exception:  # sealed by us, yet unreadable: as missing
            return {}
        return overloads if stamp == self._source_stamp else {}

    def _save_data(self, name, data):
        with self._open_for_write(self._data_path(name)) as f:
            f.write(_sealed(self._dump(data)))

    def _load_data(self, name):
        payload = _unsealed(read_regular(self._data_path(name)))
        if payload is None:  # numba's load() takes an OSError for a missing entry
            raise OSError(f"damaged or unsealed numba cache entry {name}")
        return pickle.loads(payload)

    for f in (_save_index, _load_index, _save_data, _load_data):
        setattr(cls, f.__name__, f)
    cls._boomdyn_sealed = True


#: the file that marks a numba cache folder as boomdyn's (pruning removes no other folder)
NUMBA_CACHE_MARK = ".boomdyn-numba-cache"


def _prune_numba_caches(current: Path) -> None:
    """Remove boomdyn's numba caches of other source trees beyond the newest
    :data:`NUMBA_CACHES_KEPT`: only folders named as a source hash and marked as boomdyn's
    (:data:`NUMBA_CACHE_MARK`); whatever else a user keeps beside them is never touched."""
    import re

    ours = re.compile(r"[0-9a-f]{16}")
    try:
        others = [
            p
            for p in current.parent.iterdir()
            if p != current
            and ours.fullmatch(p.name)
            and not p.is_symlink()
            and p.is_dir()
            and (p / NUMBA_CACHE_MARK).is_file()
        ]
        others.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for p in others[NUMBA_CACHES_KEPT:]:
        _remove_numba_files(p)


def _remove_numba_files(folder: Path) -> None:
    """Remove numba's cache files (index, data, their temporaries) and the mark from one of
    boomdyn's cache folders, then the folders left empty: anything else in it stays."""
    import re

    numba_file = re.compile(r".+\.(nbi|nbc)(\.tmp\.[0-9a-f]+)?")
    for root, _dirs, files in os.walk(folder, topdown=False):
        for name in files:
            f = Path(root, name)
            ours = numba_file.fullmatch(name) or f == folder / NUMBA_CACHE_MARK
            if ours and not f.is_symlink():
                with contextlib.suppress(OSError):
                    f.unlink()
        with contextlib.suppress(OSError):
            os.rmdir(root)  # only if empty


def jit_dispatcher(fn):
    """The numba JIT dispatcher of kernel ``fn``. Kernels it calls are bound to their JIT
    dispatchers too (in a copy of its globals), since numba cannot call an AOT function; a
    module's ``__boomdyn_jit_globals__()``, if it has one, adds names that exist only for numba
    (the external C functions of :mod:`boomdyn.sim.compiled`)."""
    key = kernel_key(fn)
    if key not in _DISPATCHERS:  # at a first call (its module loaded)
        prepare_numba()
        g = dict(fn.__globals__)
        extra = g.get("__boomdyn_jit_globals__")  # names that exist only for numba (externals)
        if extra is not None:
            g.update(extra())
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
        # _nrt stated for every kernel: numba lets a kernel first compiled from a borrowing
        # one inherit the caller's setting (and caches it) unless its own is set
        borrow = getattr(fn, "__boomdyn_borrowing__", False)
        options = dict(cache=True, fastmath=False, nogil=True, _nrt=not borrow)
        _DISPATCHERS[key] = _numba_njit()(**options)(clone)
    return _DISPATCHERS[key]


def borrowing(fn):
    """Mark kernel ``fn`` (under :func:`njit`) to be compiled without numba's reference counting
    of arrays (its NRT): its calls to other kernels pass their array arguments as they are,
    without an atomic increment and decrement per array and call (~0.85 us for the 44 arguments
    of the right-hand side of :mod:`boomdyn.sim.compiled`, a quarter of its cost). Only for a
    kernel that allocates no array and returns none, every array it reads being owned by its
    caller for the whole call (numba refuses to compile an allocation in it). The arithmetic is
    the same; an AOT build's exported entry of it keeps the build's own reference counting, the
    copy its callers compile in does not. Every other kernel is compiled with the counting (it
    does not inherit a borrowing caller's setting). Above or below :func:`njit`, the same."""
    getattr(fn, "__boomdyn_kernel__", fn).__boomdyn_borrowing__ = True
    return fn


#: exported scalar type -> the Python types that numba's JIT types as exactly that
_SCALARS = {"float64": ("float", "float64"), "int64": ("int", "int64"), "bool": ("bool", "bool_")}


def _arg_check(i: int, item, env: dict) -> str | None:
    """Python condition that argument ``a{i}`` is exactly of exported type ``item`` (numba's
    ``typeof`` of it would be that type), binding its constants in ``env``; None if ``item`` is
    not a type this check knows (the kernel then goes to the JIT).

    ``item`` is ``["scalar", name]`` or ``["array", dtype, ndim, written]``: an ndarray (no
    subclass, no list) of that dtype (any byte-order-equal descriptor) and ndim, in any memory
    layout; if the kernel may write it (``written``, found by the build), also aligned and
    writeable (a read-only array is a different numba type, which the JIT refuses to write)."""
    import builtins

    import numpy as np

    a = f"a{i}"
    if item[0] == "scalar" and item[1] in _SCALARS:
        py, npt = _SCALARS[item[1]]
        env[f"_t{i}"], env[f"_u{i}"] = getattr(builtins, py), getattr(np, npt)
        return f"(type({a}) is _t{i} or type({a}) is _u{i})"
    if item[0] == "array" and len(item) in (3, 4):
        try:
            env[f"_dt{i}"] = np.dtype(item[1])
        except TypeError:
            return None
        cond = (
            f"type({a}) is _nd and ({a}.dtype is _dt{i} or {a}.dtype == _dt{i})"
            f" and {a}.ndim == {int(item[2])}"
        )
        written = item[3] if len(item) == 4 else True  # an old table: assume written
        return cond + (f" and {a}.flags.behaved" if written else "")
    return None


def _spec_bytes(spec) -> bytes | None:
    """``spec`` for the C check (``boomdyn.study.aot.CHECKER_C``): kind, numpy type number, ndim,
    written, one byte each per argument; None if it holds a type the check does not know."""
    import numpy as np

    out = bytearray()
    for item in spec:
        if item[0] == "scalar" and item[1] in _SCALARS:
            out += bytes([ord({"float64": "f", "int64": "i", "bool": "b"}[item[1]]), 0, 0, 0])
        elif item[0] == "array" and len(item) == 4:
            try:
                num = np.dtype(item[1]).num
            except TypeError:
                return None
            if not (0 <= num < 256 and 0 <= item[2] < 256):
                return None
            out += bytes([ord("a"), num, item[2], bool(item[3])])
        else:
            return None
    return bytes(out)


#: the code of the generated entries by their text: with the C check, the text depends only on
#: the number of arguments, so each count is compiled once (~0.2 ms a compile of 50 arguments);
#: an AOT build ships the code of its entries with the C check (``entries_file``), loaded with it
_ENTRY_CODE: dict = {}


def _entry_text(args: str, cond: str, call: str) -> str:
    return f"def _entry({args}):\n    if {cond}:\n        {call}\n    return _jit()({args})\n"


def entry_source(n: int) -> str:
    """The text of an entry with the C argument check for a kernel of ``n`` arguments."""
    args = ", ".join(f"a{i}" for i in range(n))
    return _entry_text(args, f"_ok(_spec, {args})", f"return _aot({args})")


def entry_code(texts) -> bytes:
    """``marshal`` of {text: code} of the entry ``texts`` (the AOT build's ``entries_file``)."""
    import marshal

    out = {}
    for src in texts:
        scope: dict = {}
        exec(src, scope)  # noqa: S102 - entry_source's own text
        out[src] = scope["_entry"].__code__
    return marshal.dumps(out)


def _load_entry_code(path) -> None:
    """Add an AOT build's compiled entries to :data:`_ENTRY_CODE` (ignored if unreadable: they
    are compiled as needed)."""
    import marshal

    try:
        got = marshal.loads(path.read_bytes())
    except (OSError, ValueError, EOFError, TypeError):
        return
    if isinstance(got, dict):
        code = type(_entry_text.__code__)
        _ENTRY_CODE.update(
            {k: v for k, v in got.items() if isinstance(k, str) and isinstance(v, code)}
        )


def _checked(fn, aot_fn, spec, ok=None):
    """``aot_fn`` behind a check that every argument is exactly of its exported type (generated
    code), with the C check ``ok`` of the build (``boomdyn.study.aot.CHECKER_C``) or else the
    Python conditions of :func:`_arg_check`; any other call goes to the JIT, which handles every
    type. Per call on the 16-array aerodynamics kernel: 1.4 us with the C check, 2.3 us with the
    Python one, against 1.2 us for the bare AOT function and 1.55 us for numba's own dispatch.
    None if the table holds a type the check does not know."""
    import numpy as np

    code = fn.__code__
    if code.co_argcount != len(spec) or fn.__defaults__ or code.co_kwonlyargcount:
        return None  # defaults or keyword-only arguments: not the exported signature
    if code.co_flags & 0xC:
        return None  # *args, **kwargs
    env = {"_aot": aot_fn, "_jit": lambda: jit_dispatcher(fn), "_nd": np.ndarray}
    env["_spec"] = _spec_bytes(spec) if ok is not None else None
    if env["_spec"] is not None:
        env["_ok"] = ok
        src = entry_source(len(spec))
    else:
        args = ", ".join(f"a{i}" for i in range(len(spec)))
        call = f"return _aot({args})"
        conds = [_arg_check(i, item, env) for i, item in enumerate(spec)]
        if any(c is None for c in conds):
            return None
        cond = " and ".join(conds) or "True"
        if any(item == ["scalar", "int64"] for item in spec):
            # a Python int beyond int64 overflows the AOT function's conversion (the JIT: uint64)
            call = f"try:\n            {call}\n        except OverflowError:\n            pass"
        src = _entry_text(args, cond, call)
    code = _ENTRY_CODE.get(src)
    if code is None:  # compiled once per text (with the C check: per argument count)
        scope: dict = {}
        exec(src, scope)  # noqa: S102 - generated from the build's own signature table
        code = _ENTRY_CODE[src] = scope["_entry"].__code__
    code = code.replace(co_name=fn.__name__, co_qualname=fn.__qualname__)  # for tracebacks
    w = types.FunctionType(code, env, fn.__name__)
    w.__doc__, w.__qualname__, w.__module__ = fn.__doc__, fn.__qualname__, fn.__module__
    w.__boomdyn_kernel__ = fn
    w.__boomdyn_aot__ = aot_fn
    return w


#: set by the AOT build (boomdyn.study.aot) while its workload runs: called as ``hook(fn, args)``
#: for every call of a kernel from Python instead of the dispatcher (which it then calls itself)
CALL_HOOK = None


def float_array(x, n: int, ndim: int = 1, what: str = "values"):
    """``x`` itself if it is a float64 ndarray of ``ndim`` dimensions with at least ``n``
    entries along each, else ``x`` converted to a C-contiguous one (ValueError naming ``what``
    if it cannot be): the check of a value from outside before a :func:`direct` kernel reads
    it."""
    import numpy as np

    if type(x) is np.ndarray and x.dtype == np.float64 and x.ndim == ndim:
        if all(k >= n for k in x.shape):
            return x
    x = np.ascontiguousarray(x, dtype=float)
    if x.ndim != ndim or any(k < n for k in x.shape):
        raise ValueError(f"{what} must be {ndim}-d with {n} entries, got shape {x.shape}")
    return x


def direct(kernel):
    """The callable behind ``kernel`` (a function made by :func:`njit`) without the per-call
    argument check of the AOT build: the AOT function itself, else numba's dispatcher (which
    dispatches on the types itself), else the plain function.

    Only for a caller that passes the types the kernel is always called with from that call
    site (its own float64 buffers, checked once), on a hot path where the check of every array
    is a real share; a wrong dtype or dimension reads garbage from an AOT function, a float
    for an int64 is truncated, a read-only array is written.

    While the AOT build's workload runs (:data:`CALL_HOOK` set), ``kernel`` itself: its calls
    must be recorded, or the build would not export it (and every process would import numba
    for it).
    """
    if CALL_HOOK is not None:
        return kernel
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
        if CALL_HOOK is not None:  # the build records the calls from Python; no rebinding
            return CALL_HOOK(fn, args)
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
    mod, specs, ok = _aot()
    key = kernel_key(fn)
    if mod is None:
        return _lazy(fn)
    aot_fn = getattr(mod, export_name(key), None)
    if key in specs and aot_fn is not None:
        w = _checked(fn, aot_fn, specs[key], ok)
        if w is not None:
            return w
    return _lazy(fn)
