"""What the build cache holds is never trusted unchecked, and pruning it removes only what boomdyn
made (issue 24, defects 3 and 9).

A truncated or same-size corrupted kernel module or Pinocchio shim is never handed to the
dynamic loader (whose failure is a bus error or an illegal instruction, not an exception): every
file is hashed against the digest recorded when it was installed, whatever its size and time
say. The Kane model's generated source carries its own digest. A cache folder set by the user
(``BOOMDYN_AOT_DIR``) may hold the user's own files and folders: pruning never removes them.
"""

import importlib.machinery
import json
import os
import shutil
import subprocess
import sys

import pytest

from boomdyn.base import jit, native
from boomdyn.study import aot

SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]


def _corrupt_same_size(path):
    """Flip bytes in the middle of ``path``, keeping its size and its time to the nanosecond."""
    st = path.stat()
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = bytes(b ^ 0xFF for b in data[mid : mid + 64])
    path.write_bytes(bytes(data))
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert path.stat().st_size == st.st_size and path.stat().st_mtime_ns == st.st_mtime_ns


def _truncate(path):
    st = path.stat()
    with open(path, "r+b") as fh:
        fh.truncate(st.st_size // 2)


# ------------------------------------------------------------------ the Pinocchio shim
@pytest.fixture
def fake_shim(tmp_path, monkeypatch):
    """A 'build' of the shim installed as the build installs one (file, then its record)."""
    monkeypatch.setenv("BOOMDYN_NATIVE_DIR", str(tmp_path))
    monkeypatch.setattr(native, "identity", lambda: "0123456789abcdef")
    monkeypatch.setattr(native, "_DISABLED", False)
    path = native.build_path("0123456789abcdef")
    path.write_bytes(os.urandom(200_000))
    native._write_record(path)
    assert native.installed_identity() == "0123456789abcdef"
    return path


@pytest.mark.parametrize("damage", [_truncate, _corrupt_same_size])
def test_a_damaged_shim_is_never_trusted(fake_shim, damage):
    damage(fake_shim)
    assert native.installed_identity() is None and native.find() is None
    assert native.preload(fake_shim) is False


# ------------------------------------------------------------------ the AOT kernel build
def _fake_build(d, digest="f" * 16):
    """A table and module as :func:`boomdyn.study.aot._install` leaves them."""
    name = jit.module_name(digest)
    src = d / "src"
    src.mkdir()
    (src / f"{name}{SUFFIX}").write_bytes(os.urandom(300_000))
    (src / "calls.pkl").write_bytes(b"calls")
    so = aot._install(src, name, dict(validated=True, source_hash=digest, kernels={}))
    return so


@pytest.mark.parametrize("damage", [_truncate, _corrupt_same_size])
def test_a_damaged_kernel_module_is_never_trusted(tmp_path, monkeypatch, damage):
    monkeypatch.setenv("BOOMDYN_AOT_DIR", str(tmp_path))
    so = _fake_build(tmp_path)
    assert jit.find_build("f" * 16) is not None
    damage(so)
    assert jit.find_build("f" * 16) is None  # so `--auto` builds again instead of "nothing to do"


def test_a_table_without_digests_is_not_trusted(tmp_path, monkeypatch):
    monkeypatch.setenv("BOOMDYN_AOT_DIR", str(tmp_path))
    so = _fake_build(tmp_path)
    t = tmp_path / f"{jit.module_name('f' * 16)}.json"
    table = json.loads(t.read_text())
    del table["sha256"]
    t.write_text(json.dumps(table))
    assert so.is_file() and jit.find_build("f" * 16) is None


def _real_build():
    found = jit.find_build()
    if found is None:
        pytest.skip("no valid AOT build of this tree (make venv builds one)")
    return found


@pytest.mark.parametrize("damage", [_truncate, _corrupt_same_size])
def test_commands_survive_a_damaged_real_build(tmp_path, damage):
    """A copy of the real build in a cache of its own, damaged: commands run on the JIT, with
    no crash and the same result (``boomdyn trim --json`` runs the aerodynamics kernels)."""
    name, path, table = _real_build()
    cache = tmp_path / "cache"
    shutil.copytree(path.parent, cache, ignore=shutil.ignore_patterns("numba", "pinshim_*"))
    env = {k: v for k, v in os.environ.items() if k != "BOOMDYN_NO_AOT"}
    env |= {"BOOMDYN_AOT_DIR": str(cache), "BOOMDYN_NATIVE_DIR": str(native.shim_dir())}
    code = "import sys; from boomdyn.base import jit; print(jit.aot_in_use())"
    probe = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert probe.stdout.split() == ["True"], probe.stderr
    good = subprocess.run(
        [sys.executable, "-m", "boomdyn.cli", "trim", "--json"], env=env, capture_output=True
    )
    damage(cache / table["module_file"])
    for argv in (["scenarios"], ["trim", "--json"]):
        p = subprocess.run(
            [sys.executable, "-m", "boomdyn.cli", *argv], env=env, capture_output=True, timeout=600
        )
        assert p.returncode == 0, (argv, p.returncode, p.stderr[-500:])
    assert p.stdout == good.stdout
    probe = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert probe.stdout.split() == ["False"]


# ------------------------------------------------------------------ the Kane model's source
def test_the_kane_cache_is_checked_by_its_digest(tmp_path):
    from boomdyn.dynamics import kane

    src = "from math import sin\n\ndef f(x):\n    return sin(x)\n"
    p = tmp_path / "kane_static_x.py"
    p.write_text(f"{src}\n{kane._DIGEST_MARK}{kane._digest(src)}\n")
    assert kane._cached_source(p) == src
    p.write_text(f"{src.replace('sin(x)', 'sin(2*x)')}\n{kane._DIGEST_MARK}{kane._digest(src)}\n")
    assert kane._cached_source(p) is None  # same length, another body
    p.write_text(src)  # written before digests, or truncated before the digest
    assert kane._cached_source(p) is None
    p.write_bytes(b"\xff\xfe")
    assert kane._cached_source(p) is None


# ------------------------------------------------------------------ pruning (defect 9)
def test_pruning_a_users_cache_folder_removes_only_boomdyns_own(tmp_path, monkeypatch):
    """BOOMDYN_AOT_DIR at a folder of the user's: the user's sub-folders and files survive every
    pruning, also when they are named like boomdyn's; boomdyn's own surplus builds go."""
    monkeypatch.setenv("BOOMDYN_AOT_DIR", str(tmp_path))
    monkeypatch.setenv("BOOMDYN_NATIVE_DIR", str(tmp_path))
    user = [
        tmp_path / "numba" / "my-notes",
        tmp_path / "numba" / "0123456789abcdef",  # a digest-like name, not marked as ours
        tmp_path / "photos",
    ]
    for d in user:
        d.mkdir(parents=True)
        (d / "keep.txt").write_text("mine")
    user_files = [
        tmp_path / "pinshim_notes.txt",
        tmp_path / f"pinshim_{'a' * 16}{SUFFIX}",  # no record: not a build of ours
        tmp_path / "boomdyn_kernels_mine.json",
        tmp_path / f"boomdyn_kernels_{'1' * 16}.json",  # not a table
        tmp_path / f"boomdyn_kernels_{'f' * 16}-notes.txt",
    ]
    for f in user_files:
        f.write_text("[1, 2]")
    ours = []
    for k in range(6):  # boomdyn's numba caches of six trees, oldest first
        d = tmp_path / "numba" / f"{k:016x}"
        d.mkdir()
        (d / jit.NUMBA_CACHE_MARK).touch()
        os.utime(d, (1000 + k, 1000 + k))
        ours.append(d)
    current = tmp_path / "numba" / f"{99:016x}"
    current.mkdir()
    jit._prune_numba_caches(current)
    assert [d.exists() for d in ours] == [False, False, False, True, True, True]
    old_aot = _fake_build(tmp_path, "e" * 16)
    t_old = tmp_path / f"{jit.module_name('e' * 16)}.json"
    os.utime(t_old, (1000, 1000))
    assert aot.prune(tmp_path, jit.module_name("f" * 16), keep=0) == [jit.module_name("e" * 16)]
    assert not old_aot.exists() and not t_old.exists()
    shim = native.build_path("b" * 16)
    shim.write_bytes(b"x" * 100)
    native._write_record(shim)
    os.utime(shim, (1000, 1000))
    assert native.prune(native.build_path("c" * 16), keep=0) == [shim]
    for d in user:
        assert (d / "keep.txt").read_text() == "mine"
    for f in user_files:
        assert f.read_text() == "[1, 2]"


@pytest.mark.skipif(
    os.environ.get("BOOMDYN_BUILDS_EXPECTED") != "1",
    reason="only where make test ran the builds on a machine with a compiler",
)
def test_make_built_and_validated_both_builds():
    """``make test`` builds the shim and the kernels before the suite (never failing the
    install); on a machine with a compiler both must be there, valid for this tree: else the
    tests that need a real build would skip, and a build that no longer validates would go
    unseen."""
    assert native.find() is not None, "no valid Pinocchio shim build"
    assert jit.find_build() is not None, "no valid AOT kernel build of this tree"


NUMBA_PROBE = """
import sys
from boomdyn.base import jit
jit.prepare_numba()
import numba

@numba.njit(cache=True)
def probe(x):
    return 3.0 * x + 1.0

print(probe(2.0))
"""


@pytest.mark.skipif(not jit.HAVE_NUMBA, reason="numba not installed")
def test_a_damaged_numba_cache_is_compiled_again_not_loaded(tmp_path):
    """numba's cache files carry their SHA-256: a truncated or same-size corrupted data or
    index file is read as missing (compiled again and rewritten), never loaded (it crashed every
    command with SIGILL or a pickle traceback)."""
    mod = tmp_path / "probe_mod.py"
    mod.write_text(NUMBA_PROBE)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def run():
        p = subprocess.run(
            [sys.executable, str(mod)], env=env, capture_output=True, text=True, timeout=300
        )
        assert p.returncode == 0 and p.stdout.split() == ["7.0"], (p.returncode, p.stderr[-800:])

    run()  # compiles and caches
    data = sorted((tmp_path / "cache").rglob("*.nbc"))
    index = sorted((tmp_path / "cache").rglob("*.nbi"))
    assert data and index
    for damage in (_corrupt_same_size, _truncate):
        for f in (*data, *index):
            damage(f)
            run()  # compiled again, the file rewritten whole
            assert jit._unsealed(f.read_bytes()) is not None


def test_cache_reads_never_block_on_a_fifo(tmp_path, monkeypatch):
    """A FIFO where a build's record, table or module should be is not a build: nothing waits
    on it (every command hung on a FIFO at the shim's record)."""
    from boomdyn.base.cache import read_regular

    monkeypatch.setenv("BOOMDYN_NATIVE_DIR", str(tmp_path))
    monkeypatch.setenv("BOOMDYN_AOT_DIR", str(tmp_path))
    monkeypatch.setattr(native, "identity", lambda: "0123456789abcdef")
    monkeypatch.setattr(native, "_DISABLED", False)
    shim = native.build_path("0123456789abcdef")
    shim.write_bytes(b"x" * 1000)
    os.mkfifo(native._record_path(shim))
    assert native.installed_identity() is None and not native._ours(shim)
    os.mkfifo(tmp_path / f"{jit.module_name('f' * 16)}.json")
    assert jit.find_build("f" * 16) is None
    assert read_regular(native._record_path(shim)) is None
    assert native.prune(native.build_path("c" * 16), keep=0) == []


def test_shim_pruning_spares_files_its_records_do_not_vouch_for(tmp_path, monkeypatch):
    monkeypatch.setenv("BOOMDYN_NATIVE_DIR", str(tmp_path))
    mine = native.build_path("a" * 16)
    mine.write_bytes(b"the user's own file")
    native._record_path(mine).write_text('{"sha256": "not-the-hash", "size": 19}')
    folder = native.build_path("d" * 16)
    folder.mkdir()
    native._record_path(folder).write_text('{"sha256": "x"}')
    old = native.build_path("b" * 16)
    old.write_bytes(b"an old build")
    native._write_record(old)
    assert native.prune(native.build_path("c" * 16), keep=0) == [old]
    assert mine.read_bytes() == b"the user's own file" and folder.is_dir()
    assert native._record_path(mine).exists() and native._record_path(folder).exists()


def test_numba_pruning_leaves_a_users_files_inside_boomdyns_folders(tmp_path):
    d = tmp_path / "numba" / ("1" * 16)
    (d / "sub").mkdir(parents=True)
    (d / jit.NUMBA_CACHE_MARK).touch()
    (d / "sub" / "f-12.py311.nbi").write_bytes(b"i")
    (d / "sub" / "f-12.py311.1.nbc").write_bytes(b"d")
    (d / "notes.txt").write_text("mine")
    jit._remove_numba_files(d)
    assert sorted(p.name for p in d.rglob("*")) == ["notes.txt"]
