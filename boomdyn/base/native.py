"""Pinocchio's C++ algorithms for compiled callers: the ``pinshim`` extension (``pinshim.cpp``).

boomdyn's stage and sample loops (:mod:`boomdyn.sim.compiled`) are numba kernels; numba cannot
call Pinocchio's Python bindings, so this small extension, compiled against the Pinocchio of this
environment (its wheel ships the headers and ``libpinocchio_default``; Eigen's headers come from
the ``cmeel-eigen`` wheel), offers ``forwardKinematics``, ``aba``, ``computeMinverse`` and
``rnea`` as C functions on the very Model, Data and external forces the Python side holds: the
same library code as ``pin.aba`` & co., the same bits.

The build (``python -m boomdyn.base.native``, run by ``make venv``, ``make test``, ``make
demo``, ``make bench`` before the kernel build; ~100 s of g++) goes to the AOT cache folder
(:func:`boomdyn.base.cache.cache_dir`, or ``$BOOMDYN_NATIVE_DIR``) under a name made of its
identity: the SHA-256 of ``pinshim.cpp``, the Python ABI and the size and time of the Pinocchio
and boost.python libraries it links (a reinstalled or upgraded Pinocchio makes another
identity: a stale build is never loaded). Without a build (no compiler, no Eigen headers,
``BOOMDYN_NO_NATIVE=1``) nothing changes but speed: the loops stay boomdyn's Python ones.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
import sysconfig
from pathlib import Path

from boomdyn.base.cache import cache_dir, read_regular
from boomdyn.base.heartbeat import heartbeat

SOURCE = Path(__file__).with_name("pinshim.cpp")
_DISABLED = bool(os.environ.get("BOOMDYN_NO_NATIVE"))
#: the definitions Pinocchio's CMake targets give their users (pinocchioTargets.cmake): use the
#: explicit template instantiations of libpinocchio_default (the code pin.aba runs)
DEFINES = (
    "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
)
#: builds of other identities kept in the cache folder (e.g. a few checkouts or venvs)
KEEP_BUILDS = 3


def _prefix() -> Path | None:
    """The cmeel prefix of this environment (Pinocchio's headers and libraries), found without
    importing anything."""
    for entry in sys.path:
        p = Path(entry or ".") / "cmeel.prefix"
        if (p / "include" / "pinocchio").is_dir():
            return p.resolve()
    return None


def _libraries(prefix: Path) -> list:
    return [
        prefix / "lib" / "libpinocchio_default.so",
        prefix / "lib" / f"libboost_python{sys.version_info[0]}{sys.version_info[1]}.so",
    ]


def identity() -> str | None:
    """The identity of the build this environment and source need (hex, 16), or None when
    there is no Pinocchio prefix to build against: the shim's source, the Python ABI, Eigen's
    version header and the size and time of the two libraries it links. Cheap: two small files
    read and two stats."""
    p = _prefix()
    if p is None:
        return None
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(str(sysconfig.get_config_var("EXT_SUFFIX")).encode())
    eigen = p / "include" / "eigen3" / "Eigen" / "src" / "Core" / "util" / "Macros.h"
    try:  # the Eigen the shim is compiled with (the libraries' own is in their bytes)
        h.update(eigen.read_bytes())
    except OSError:
        h.update(b"no Eigen")
    for lib in _libraries(p):
        try:
            st = lib.stat()
        except OSError:
            return None
        h.update(f"{lib.name}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def shim_dir() -> Path:
    """Folder of the shim builds: ``$BOOMDYN_NATIVE_DIR``, else the AOT cache folder."""
    if os.environ.get("BOOMDYN_NATIVE_DIR"):
        return Path(os.environ["BOOMDYN_NATIVE_DIR"])
    return cache_dir()


def build_path(ident: str) -> Path:
    return shim_dir() / f"pinshim_{ident}{importlib.machinery.EXTENSION_SUFFIXES[0]}"


def _record_path(path: Path) -> Path:
    return path.with_name(path.name + ".json")


def _intact(path: Path) -> bool:
    """Whether ``path`` is the file its build installed: its size and SHA-256 as in the record
    written after it (the bytes are always hashed, ~2 ms: neither a truncated nor a same-size
    corrupted file is ever handed to the dynamic loader, whose failure on a damaged ELF file is
    a bus error or an illegal instruction, not an exception)."""
    rec = _record(path)
    if rec is None:
        return False
    data = read_regular(path)
    return data is not None and rec.get("size") == len(data) and _matches(rec, data)


def _record(path: Path) -> dict | None:
    """The install record beside build ``path`` (a regular file holding a JSON object), or
    None."""
    import json

    raw = read_regular(_record_path(path))
    try:
        rec = json.loads(raw) if raw is not None else None
    except ValueError:
        return None
    return rec if isinstance(rec, dict) else None


def _matches(rec: dict, data: bytes) -> bool:
    return rec.get("sha256") == hashlib.sha256(data).hexdigest()


def installed_identity() -> str | None:
    """The identity of the intact installed build for this environment, or None (none, or
    ``BOOMDYN_NO_NATIVE``); the AOT kernel build's identity includes it, since a build made with
    the shim holds the kernels that call it and a build made without it does not."""
    ident = None if _DISABLED else identity()
    if ident is None or not _intact(build_path(ident)):
        return None
    return ident


def find() -> Path | None:
    """The intact installed build for this environment, or None (none, or
    ``BOOMDYN_NO_NATIVE``)."""
    ident = installed_identity()
    return None if ident is None else build_path(ident)


_LOADED: list = []  # [module or None] once looked for


def preload(path: Path) -> bool:
    """Load the shim at ``path`` into the process with its symbols global (before an AOT kernel
    module whose compiled loops call them by name), if it is intact; True if loaded."""
    if not _intact(path):
        return False
    import ctypes

    try:
        ctypes.CDLL(str(path), mode=os.RTLD_GLOBAL | os.RTLD_NOW)
    except OSError:
        return False
    return True


def load():
    """The ``pinshim`` module of this environment, or None (no intact build; a build that does
    not load: then never again in this process)."""
    if not _LOADED:
        mod = None
        path = find()
        if path is not None:
            try:
                import pinocchio  # noqa: F401  (its libraries and boost.python types first)

                loader = importlib.machinery.ExtensionFileLoader("pinshim", str(path))
                spec = importlib.util.spec_from_file_location("pinshim", str(path), loader=loader)
                mod = importlib.util.module_from_spec(spec)
                loader.exec_module(mod)
                mod.path = path
            except Exception:  # an unloadable build: the Python loops do the same work
                mod = None
        _LOADED.append(mod)
    return _LOADED[0]


def available() -> bool:
    return load() is not None


def bind(model, data, fext) -> tuple:
    """(context, its address): the context of the C functions on ``model``, ``data`` and
    ``fext`` (pin.Model, pin.Data, pin.StdVec_Force with one force per joint), a capsule that
    keeps the three alive and frees itself with its last reference; the C functions take its
    address (an int: valid while the capsule lives)."""
    mod = load()
    if mod is None:
        raise RuntimeError("pinshim is not built (python -m boomdyn.base.native)")
    ctx = mod.bind(model, data, fext)
    return ctx, mod.address(ctx)


def register_for_jit() -> None:
    """Make the shim's C functions resolvable by numba's JIT (for kernels compiled in this
    process that call them; an ahead-of-time build resolves them when its module loads, the
    shim loaded globally first: :func:`preload`)."""
    mod = load()
    if mod is None:
        raise RuntimeError("pinshim is not built (python -m boomdyn.base.native)")
    import llvmlite.binding as llvm

    llvm.load_library_permanently(str(mod.path))


def _compile(prefix: Path, out: Path) -> None:
    import shutil
    import subprocess

    include = prefix / "include"
    cmd = [shutil.which("g++") or shutil.which("c++") or "g++", "-O2", "-DNDEBUG", "-shared"]
    cmd += ["-fPIC", "-std=c++17", *(f"-D{d}" for d in DEFINES)]
    cmd += [f"-I{include}", f"-I{include / 'eigen3'}", f"-I{sysconfig.get_paths()['include']}"]
    cmd += [str(SOURCE), "-o", str(out), f"-L{prefix / 'lib'}", "-lpinocchio_default"]
    cmd += [f"-lboost_python{sys.version_info[0]}{sys.version_info[1]}"]
    cmd += [f"-Wl,-rpath,{prefix / 'lib'}"]
    p = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if p.returncode != 0:
        errors = [ln for ln in p.stderr.splitlines() if "error" in ln] or ["no output"]
        raise RuntimeError(f"g++ failed: {errors[0][:300]}")


def build(verbose: bool = True) -> Path:
    """Compile and install the shim for this environment (atomic: a temporary file renamed);
    returns its path. RuntimeError with the reason when it cannot be built."""
    import secrets
    import subprocess
    import time

    prefix, ident = _prefix(), identity()
    if prefix is None or ident is None:
        raise RuntimeError("no Pinocchio headers and libraries (cmeel.prefix) in this environment")
    if not (prefix / "include" / "eigen3" / "Eigen" / "Core").is_file():
        raise RuntimeError(f"no Eigen headers in {prefix}/include/eigen3 (pip install cmeel-eigen)")
    out = build_path(ident)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".tmp-{os.getpid()}-{secrets.token_hex(6)}-{out.name}")
    t0 = time.perf_counter()
    try:
        with heartbeat(
            "native: compiling the Pinocchio shim with g++",
            "2-6 min and ~3 GB of memory on two cores; once per Pinocchio install",
        ):
            _compile(prefix, tmp)
        check = subprocess.run(  # in a fresh interpreter, before it is installed: it loads, and
            # its four functions give pin.forwardKinematics', aba's, computeMinverse's and rnea's
            # bits on a sample model
            [sys.executable, "-c", _LOAD_CHECK, str(tmp)],
            capture_output=True,
            text=True,
        )
        if check.returncode != 0:
            lines = check.stderr.strip().splitlines() or ["no output"]
            raise RuntimeError(f"the build does not load: {lines[-1][:300]}")
        os.replace(tmp, out)
        _write_record(out)
    finally:
        tmp.unlink(missing_ok=True)
    prune(out)
    if verbose:
        print(f"native: built {out} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return out


def _write_record(path: Path) -> None:
    """The install record of ``path`` (size, time, SHA-256), written atomically after it: the
    build is usable from then on."""
    import json
    import secrets

    st = path.stat()
    rec = dict(size=st.st_size, mtime_ns=st.st_mtime_ns)
    rec["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    part = path.with_name(f".tmp-{os.getpid()}-{secrets.token_hex(6)}-{path.name}.json")
    part.write_text(json.dumps(rec))
    os.replace(part, _record_path(path))


#: a fresh interpreter binds a built shim to a model and runs its four functions once
_LOAD_CHECK = """
import ctypes, sys, importlib.machinery, importlib.util
import numpy as np, pinocchio as pin
path = sys.argv[1]
loader = importlib.machinery.ExtensionFileLoader("pinshim", path)
spec = importlib.util.spec_from_file_location("pinshim", path, loader=loader)
mod = importlib.util.module_from_spec(spec); loader.exec_module(mod)
lib = ctypes.CDLL(path)
m = pin.buildSampleModelManipulator(); d = m.createData(); d2 = m.createData()
f = pin.StdVec_Force()
rng = np.random.default_rng(1)
for _ in range(m.njoints): f.append(pin.Force(rng.normal(size=6)))
c = mod.bind(m, d, f); x = ctypes.c_int64(mod.address(c))
q, v, tau, a = (pin.randomConfiguration(m), rng.normal(size=m.nv), rng.normal(size=m.nv),
                rng.normal(size=m.nv))
P = lambda z: ctypes.c_void_p(z.ctypes.data)
lib.bd_fk(x, P(q), P(v)); pin.forwardKinematics(m, d2, q, v)
assert all(np.array_equal(d.oMi[i].homogeneous, d2.oMi[i].homogeneous) for i in range(m.njoints))
lib.bd_aba(x, P(q), P(v), P(tau))
assert np.array_equal(d.ddq, pin.aba(m, d2, q, v, tau, f))
lib.bd_minv(x, P(q)); pin.computeMinverse(m, d2, q)
assert np.array_equal(np.triu(d.Minv), np.triu(d2.Minv))
lib.bd_rnea(x, P(q), P(v), P(a))
assert np.array_equal(d.tau, pin.rnea(m, d2, q, v, a, f))
assert all(np.array_equal(d.f[i].vector, d2.f[i].vector) for i in range(m.njoints))
"""


def _ours(f: Path) -> bool:
    """Whether ``f`` is a shim build that boomdyn installed: named as one, a regular file whose
    bytes are those its record vouches for (a file of the user's of that name is not)."""
    import re

    suffix = re.escape(importlib.machinery.EXTENSION_SUFFIXES[0])
    if not re.fullmatch(rf"pinshim_[0-9a-f]{{16}}{suffix}", f.name):
        return False
    rec, data = _record(f), read_regular(f)
    return rec is not None and data is not None and _matches(rec, data)


def prune(current: Path, keep: int = KEEP_BUILDS) -> list:
    """Remove shim builds of other identities beyond the ``keep`` newest (the record first: the
    build is then unusable, as if never made; then the module), and this module's temporary
    files older than ten minutes (never a concurrent build's); returns the removed paths. Only
    files named and recorded as boomdyn's builds are ever removed (the folder may be a user's,
    ``$BOOMDYN_NATIVE_DIR``). An AOT kernel build that used a removed shim is then not found,
    and is made again by the next ``--auto``."""
    import re
    import time

    builds = []
    for f in current.parent.glob("pinshim_*"):
        if f.suffix == ".json" or not _ours(f):
            continue
        try:
            builds.append((f.stat().st_mtime, f))
        except OSError:
            pass
    removed = []
    old = [f for _, f in sorted(builds, reverse=True) if f != current][keep:]
    for f in old:
        _record_path(f).unlink(missing_ok=True)
        f.unlink(missing_ok=True)
        removed.append(f)
    temporary = re.compile(r"\.tmp-\d+-[0-9a-f]{12}-pinshim_[0-9a-f]{16}.*")
    for f in current.parent.glob(".tmp-*pinshim_*"):
        try:
            if temporary.fullmatch(f.name) and time.time() - f.lstat().st_mtime > 600:
                f.unlink(missing_ok=True)
                removed.append(f)
        except OSError:
            pass
    return removed


def main(argv=None) -> int:
    """``python -m boomdyn.base.native [--auto]``: build the shim (exit 1 if it cannot be
    built); with ``--auto`` only if missing, and never fail: one line says why there is none."""
    argv = sys.argv[1:] if argv is None else argv
    auto = "--auto" in argv
    if _DISABLED:
        print("native: BOOMDYN_NO_NATIVE is set, nothing built", file=sys.stderr)
        return 0 if auto else 1
    if auto and find() is not None:
        return 0
    try:
        build()
    except (RuntimeError, OSError) as exc:
        print(f"native: no build ({exc}); boomdyn's Python loops will be used", file=sys.stderr)
        return 0 if auto else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
