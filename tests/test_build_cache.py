"""What boomdyn's cache holds is never trusted unchecked, and pruning it removes only what boomdyn
made (issue 24, defects 3 and 9).

numba's cache files carry the SHA-256 of their bytes: a truncated or same-size corrupted one is
compiled again, never loaded. The Kane model's generated source carries its own digest. Nothing
waits on a FIFO put where a cache file should be. A cache folder set by the user
(``BOOMDYN_CACHE``) may hold the user's own files and folders: pruning never removes them.
"""

import os
import subprocess
import sys

import pytest

from boomdyn.base import jit
from boomdyn.base.cache import cache_dir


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
    """BOOMDYN_CACHE at a folder of the user's: the user's sub-folders and files survive every
    pruning, also when they are named like boomdyn's; boomdyn's own surplus numba caches go."""
    monkeypatch.setenv("BOOMDYN_CACHE", str(tmp_path))
    user = [
        tmp_path / "numba" / "my-notes",
        tmp_path / "numba" / "0123456789abcdef",  # a digest-like name, not marked as ours
        tmp_path / "photos",
    ]
    for d in user:
        d.mkdir(parents=True)
        (d / "keep.txt").write_text("mine")
    user_file = tmp_path / "numba" / "notes.txt"
    user_file.write_text("[1, 2]")
    ours = []
    for k in range(6):  # boomdyn's numba caches of six trees, oldest first
        d = tmp_path / "numba" / f"{k:016x}"
        d.mkdir()
        (d / jit.NUMBA_CACHE_MARK).touch()
        os.utime(d, (1000 + k, 1000 + k))
        ours.append(d)
    current = cache_dir() / "numba" / f"{99:016x}"
    current.mkdir()
    jit._prune_numba_caches(current)
    assert [d.exists() for d in ours] == [False, False, False, True, True, True]
    for d in user:
        assert (d / "keep.txt").read_text() == "mine"
    assert user_file.read_text() == "[1, 2]"


NUMBA_PROBE = """
import sys
from boomdyn.base import jit
from boomdyn.base.cache import cache_dir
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


def test_cache_reads_never_block_on_a_fifo(tmp_path):
    """A FIFO where a cache file should be is not one: nothing waits on it (every command hung
    on a FIFO put at a build's record)."""
    from boomdyn.base.cache import read_regular

    fifo = tmp_path / "index.nbi"
    os.mkfifo(fifo)
    assert read_regular(fifo) is None
    assert jit._unsealed(read_regular(fifo)) is None
    (tmp_path / "link").symlink_to(tmp_path / "missing")
    assert read_regular(tmp_path / "link") is None and read_regular(tmp_path) is None


def test_numba_pruning_leaves_a_users_files_inside_boomdyns_folders(tmp_path):
    d = tmp_path / "numba" / ("1" * 16)
    (d / "sub").mkdir(parents=True)
    (d / jit.NUMBA_CACHE_MARK).touch()
    (d / "sub" / "f-12.py311.nbi").write_bytes(b"i")
    (d / "sub" / "f-12.py311.1.nbc").write_bytes(b"d")
    (d / "notes.txt").write_text("mine")
    jit._remove_numba_files(d)
    assert sorted(p.name for p in d.rglob("*")) == ["notes.txt"]


def test_the_cache_folder(tmp_path, monkeypatch):
    """``$BOOMDYN_CACHE``, else ``$XDG_CACHE_HOME/boomdyn``, else ``~/.cache/boomdyn``; the AOT
    build's ``$BOOMDYN_AOT_DIR`` means nothing any more."""
    for var in ("BOOMDYN_CACHE", "XDG_CACHE_HOME"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "boomdyn"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "boomdyn"
    monkeypatch.setenv("BOOMDYN_AOT_DIR", str(tmp_path / "old"))
    assert cache_dir() == tmp_path / "xdg" / "boomdyn"
    monkeypatch.setenv("BOOMDYN_CACHE", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"


def test_numba_cache_follows_the_source_tree(tmp_path):
    """numba's on-disk cache lives in a folder of the source tree's identity (a caller cached
    before an edit of a callee in another file is never reused), the caches of other trees
    beyond the newest three are removed, and a NUMBA_CACHE_DIR the user set is kept."""
    import time

    others = tmp_path / "numba"
    old = [f"{i:016x}" for i in range(5)]  # boomdyn's caches of five other trees
    for i, name in enumerate(old):
        (others / name).mkdir(parents=True)
        (others / name / jit.NUMBA_CACHE_MARK).touch()
        os.utime(others / name, (time.time() - 1000 * (i + 1),) * 2)
    code = (
        "import os; from boomdyn.base import jit; jit.prepare_numba(); "
        "print(os.environ.get('NUMBA_CACHE_DIR'), jit.source_hash())"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["BOOMDYN_CACHE"] = str(tmp_path)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    where, digest = out.stdout.split()
    assert where == str(others / digest)
    assert sorted(p.name for p in others.iterdir()) == sorted([*old[:3], digest])
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split()[0] == str(tmp_path / "mine")


def test_source_hash_covers_every_source_file(tmp_path, monkeypatch):
    """Any edit of a .py file of boomdyn or aero is another numba cache folder."""
    import shutil

    for top in ("boomdyn", "aero"):
        shutil.copytree(
            jit._ROOT / top, tmp_path / top, ignore=shutil.ignore_patterns("*.so", "__pycache__")
        )
    monkeypatch.setattr(jit, "_ROOT", tmp_path)
    h0 = jit.source_hash()
    assert h0 == jit.source_hash()
    f = tmp_path / "aero" / "boom.py"
    f.write_text(f.read_text() + "\n# an edit\n")
    assert jit.source_hash() != h0
