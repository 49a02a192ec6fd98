"""Output files and folders.

- :func:`atomic_writer`: every file is written through a temporary file in the same folder, synced
  and renamed (no torn file, ever); an error names the real file, never the temporary one.
- :func:`atomic_write_json`: standard JSON only (``allow_nan=False``): a non-finite number becomes
  ``null`` and is named, with its value, under ``"non_finite"`` in the enclosing object.
- :class:`OutputFolder`: an output folder locked for one writer (``fcntl.flock`` on
  ``DIR/.boomdyn.lock``), with a manifest of what the writer owns (``DIR/manifest.json``). Taking
  it removes what the folder's previous writer owned (its files, its sub-folders' files, its stale
  temporaries: the lock proves that writer is dead) and nothing else.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import math
import os
import stat
import tempfile

from boomdyn.base.cache import read_regular
from boomdyn.base.errors import ConfigError

TMP_PREFIX = ".tmp-"
LOCK_NAME = ".boomdyn.lock"
MANIFEST_NAME = "manifest.json"
_TMP_RANDOM = 8  # length of tempfile's random part of a name (CPython's _RandomNameSequence)
#: longest target name [bytes] a temporary's name carries whole (prefix + random + name <= 255)
_TMP_NAME_KEPT = 200
_ACTIVE: dict = {}  # real path of a folder held by this process -> its OutputFolder


def _named(exc: OSError, path: str) -> OSError:
    """``exc`` as an OSError naming ``path`` (the file the user asked for), not a temporary."""
    if exc.errno is None:
        return exc
    return type(exc)(exc.errno, exc.strerror or os.strerror(exc.errno), path)


def target_kind(path, flag: str | None = None) -> str:
    """What is at output path ``path`` for a writer: ``"new"`` (nothing), ``"file"`` (a regular
    file, or a symbolic link to one), or ``"sink"`` (a FIFO, the null device or a terminal,
    through a link or not: written through, never replaced). Anything else (a directory, a
    socket, a block device, another character device, a loop of symbolic links, a name longer
    than the file system allows) is refused: :class:`~boomdyn.base.errors.ConfigError` naming
    ``flag`` (the option that named the path) and the path, or, without ``flag`` (a writer met
    it), an OSError naming the path.
    """
    path = os.fspath(path)

    def refuse(reason: str, code: int = errno.EINVAL):
        if flag is None:  # met while writing: a fault of the run (the CLI: exit 1, one line)
            return OSError(code, reason, path)
        return ConfigError("<command line>", flag, f"{path} {reason}")

    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            raise refuse("is a symbolic link to nothing", errno.ENOENT) from None
        _check_name_length(path, refuse)
        return "new"
    except OSError as exc:
        raise refuse(f"cannot be written: {exc.strerror}") from None
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return "file"
    if stat.S_ISFIFO(mode) or (stat.S_ISCHR(mode) and _is_sink_device(st.st_rdev)):
        return "sink"
    if stat.S_ISDIR(mode):
        raise refuse(os.strerror(errno.EISDIR), errno.EISDIR)
    raise refuse(
        f"is {_kind_name(mode)}, not a file: boomdyn writes regular files, FIFOs, the null "
        "device and terminals only"
    )


def _kind_name(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISCHR, "a character device"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _is_sink_device(rdev: int) -> bool:
    """The null device, or a terminal (Linux: ttys 4, /dev/tty and the console 5:0-1, pseudo-
    terminal slaves 136-143; not the pseudo-terminal master 5:2, which opens a new terminal)."""
    try:
        if rdev == os.stat(os.devnull).st_rdev:
            return True
    except OSError:
        pass
    major, minor = os.major(rdev), os.minor(rdev)
    return major in (4, *range(136, 144)) or (major == 5 and minor in (0, 1))


def _check_name_length(path: str, refuse) -> None:
    """A name longer than its file system's limit (NAME_MAX bytes) is refused up front."""
    name = os.path.basename(path) or path
    folder = os.path.dirname(os.path.abspath(path))
    try:
        limit = os.pathconf(folder if os.path.isdir(folder) else "/", "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(os.fsencode(name)) > limit:
        raise refuse(f"has a file name of {len(os.fsencode(name))} bytes; at most {limit}")


def _tmp_suffix(name: str) -> str:
    """The part of a temporary's name that identifies its target ``name`` (the name itself, or
    a digest of it for a name too long to carry inside another)."""
    if len(os.fsencode(name)) <= _TMP_NAME_KEPT:
        return name
    return "~" + hashlib.sha256(os.fsencode(name)).hexdigest()[:24]


@contextlib.contextmanager
def atomic_writer(path, binary: bool = False, claim: bool = True, sink_ok: bool = True):
    """A file (text, or bytes if ``binary``) to write ``path`` through: a temporary file in the
    same folder, synced and renamed onto ``path`` when the block ends, removed if it raises (no
    partial file ever). An OSError (disk full, file-size limit, a directory in the way) names
    ``path``. Inside a held :class:`OutputFolder` the file is first claimed in its manifest
    (``claim=False``: the manifest itself, which is the claim).

    A FIFO, the null device or a terminal at ``path`` is written through and stays what it is
    (a sink is never replaced, nor claimed; ``sink_ok=False``: refused too); any other
    non-regular file there is refused (:func:`target_kind`)."""
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    held = _ACTIVE.get(os.path.realpath(d))
    kind = target_kind(path)
    if held is not None and (kind == "sink" or os.path.islink(path)):
        raise OSError(errno.EINVAL, "is not a regular file of boomdyn's; nothing written", path)
    if kind == "sink":
        if not sink_ok:
            raise OSError(errno.EINVAL, "is not a regular file; nothing written", path)
        with _sink(path, binary) as fh:
            yield fh
        return
    if os.path.islink(path):  # a link to a file (target_kind refused a dangling one): its target
        path = os.path.realpath(path)
        d = os.path.dirname(path)
    folder = held if claim else None
    if folder is not None:
        folder.claim(os.path.basename(path))
    try:
        fd, tmp = tempfile.mkstemp(
            dir=d, prefix=TMP_PREFIX, suffix=_tmp_suffix(os.path.basename(path))
        )
    except OSError as exc:
        raise _named(exc, path) from None
    try:
        with os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", newline="") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        _usual_mode(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename in (None, tmp):
            raise _named(exc, path) from None
        raise


@contextlib.contextmanager
def _sink(path: str, binary: bool):
    """``path`` (a FIFO, the null device, a terminal) opened for writing as it is: no temporary,
    no rename, no truncation of anything."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_NOCTTY | os.O_CLOEXEC)
        st = os.fstat(fd)
    except OSError as exc:
        raise _named(exc, path) from None
    if not (stat.S_ISFIFO(st.st_mode) or stat.S_ISCHR(st.st_mode)):  # swapped since the check
        os.close(fd)
        raise OSError(errno.EINVAL, "changed while being opened; nothing written", path)
    try:
        with os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", newline="") as fh:
            yield fh
            fh.flush()
    except OSError as exc:
        if exc.filename is None:
            raise _named(exc, path) from None
        raise


def _usual_mode(tmp: str) -> None:
    """mkstemp makes 0600; results get the mode the umask gives a new file."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file in the same folder and a rename."""
    with atomic_writer(path) as fh:
        fh.write(text)


# ------------------------------------------------------------------ strict JSON
def _plain(x, where: str, bad: dict):
    """``x`` with numpy scalars and arrays as Python values and non-finite floats as None; each
    non-finite value's place (relative to the enclosing object) and text go into ``bad``."""
    if isinstance(x, dict):
        out, mine = {}, {}
        for k, v in x.items():
            out[k] = _plain(v, str(k), mine)
        if mine:
            out["non_finite"] = {**out.get("non_finite", {}), **mine}
        return out
    if hasattr(x, "tolist") and not isinstance(x, str | bytes):  # numpy array or scalar
        x = x.tolist()
    if isinstance(x, list | tuple):
        return [_plain(v, f"{where}[{i}]", bad) for i, v in enumerate(x)]
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, int):
        return int(x)
    if isinstance(x, float):
        if math.isfinite(x):
            return float(x)
        bad[where] = repr(x)  # 'nan', 'inf', '-inf'
        return None
    return x


def json_text(obj, *, sort_keys: bool = True) -> str:
    """Standard JSON text of ``obj`` (indent 2, a final newline; RFC 8259, no NaN/Infinity).

    numpy values become Python values; a NaN or infinity becomes ``null`` and is listed with its
    value under ``"non_finite"`` of the object that holds it (``{"peak_abs_fx_N": null, ...,
    "non_finite": {"peak_abs_fx_N": "inf"}}``), so the reader sees the value is missing and why.
    Finite data give the bytes of ``json.dumps(obj, indent=2, sort_keys=sort_keys)``.
    """
    return json.dumps(_strict(obj), indent=2, sort_keys=sort_keys, allow_nan=False) + "\n"


def _strict(obj):
    """``obj`` as plain JSON values, its non-finite numbers named (see :func:`json_text`)."""
    bad: dict = {}
    clean = _plain(obj, "", bad)
    return {"value": clean, "non_finite": bad} if bad else clean  # bad: outside any object


def json_line(obj) -> str:
    """:func:`json_text` of ``obj`` on one line (compact, keys sorted, a final newline): a line
    of a JSON Lines file, as strict as every other JSON boomdyn writes."""
    return json.dumps(_strict(obj), sort_keys=True, allow_nan=False, separators=(",", ":")) + "\n"


def json_list_text(texts: list) -> str:
    """:func:`json_text` of a list of objects (dicts) from each one's :func:`json_text`: the same
    bytes, without encoding again what a caller already encoded (a run's summary grows by a row
    a case, and json's indenting encoder is pure Python: ~0.4 ms a row). Each item's lines are
    indented one level; JSON text holds no raw line break inside a string."""
    if not texts:
        return "[]\n"
    return "[\n  " + ",\n  ".join(t[:-1].replace("\n", "\n  ") for t in texts) + "\n]\n"


def atomic_write_json(path, obj, *, sort_keys: bool = True) -> None:
    """Write ``obj`` as standard JSON (see :func:`json_text`) atomically to ``path``."""
    atomic_write_text(path, json_text(obj, sort_keys=sort_keys))


# ------------------------------------------------------------------ output folders
def _write_replace(path: str, text: str) -> None:
    """Atomic write for the manifest itself (not claimed: it is the claim)."""
    with atomic_writer(path, claim=False, sink_ok=False) as fh:
        fh.write(text)


def _plain_name(n) -> bool:
    return isinstance(n, str) and n not in ("", ".", "..") and os.path.basename(n) == n


def read_manifest(folder: str) -> dict:
    """The manifest of ``folder`` ({} if none or unreadable: then nothing is owned)."""
    raw = read_regular(os.path.join(folder, MANIFEST_NAME))  # a link, FIFO or device: not ours
    try:
        m = json.loads(raw) if raw is not None else None
    except ValueError:
        return {}
    if not isinstance(m, dict):
        return {}
    return {
        "written_by": m.get("written_by"),
        "name": m.get("name"),
        "files": [n for n in m.get("files", []) if _plain_name(n)],
        "folders": [n for n in m.get("folders", []) if _plain_name(n)],
    }


def _temporaries_of(owned: set):
    """Test of a name: is it a temporary of :func:`atomic_writer` for a file in ``owned``?"""
    suffixes = {_tmp_suffix(n) for n in owned}

    def stale(name: str) -> bool:
        return name.startswith(TMP_PREFIX) and name[len(TMP_PREFIX) + _TMP_RANDOM :] in suffixes

    return stale


def remove_owned(folder: str, flag: str = "--out") -> list:
    """Remove what ``folder``'s manifest owns: its files, the stale temporaries of those files,
    the owned sub-folders' contents (by their own manifests; a folder is removed only if that
    leaves it empty) and the manifest. Files the manifest does not name are kept. Returns the
    removed paths."""
    m = read_manifest(folder)
    owned = {*m.get("files", []), MANIFEST_NAME}
    removed = []
    for sub in m.get("folders", []):
        p = os.path.join(folder, sub)
        if os.path.isdir(p) and not os.path.islink(p):
            fd = _acquire(p, flag)  # a writer of the sub-folder still running: refuse
            try:
                removed += remove_owned(p, flag)
            finally:
                _release(p, fd)
            with contextlib.suppress(OSError):
                os.rmdir(p)  # only if empty: a user's files in it stay
    stale = _temporaries_of(owned)
    return removed + _remove_files(folder, lambda n: n in owned or stale(n))


def _remove_files(folder: str, doomed) -> list:
    """Remove the files (and symbolic links) ``n`` of ``folder`` with ``doomed(n)``."""
    removed = []
    with os.scandir(folder) as it:
        names = [e.name for e in it if e.is_file(follow_symlinks=False) or e.is_symlink()]
    for n in names:
        if doomed(n):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(os.path.join(folder, n))
                removed.append(os.path.join(folder, n))
    return removed


def _acquire(folder: str, flag: str) -> int:
    """Take the writer's lock of ``folder`` (exclusive, non-blocking); returns its descriptor.
    Busy: :class:`~boomdyn.base.errors.ConfigError` naming ``flag`` and the holder's pid."""
    lock = os.path.join(folder, LOCK_NAME)
    while True:
        with contextlib.suppress(FileNotFoundError):  # a device is not even opened
            if not stat.S_ISREG(os.lstat(lock).st_mode) and not os.path.islink(lock):
                raise ConfigError(
                    "<command line>", flag, f"{lock} is not a regular file (boomdyn's lock)"
                )
        try:  # never through a link, never onto a device or FIFO: only boomdyn's own file
            fd = os.open(
                lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644
            )
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise ConfigError(
                    "<command line>",
                    flag,
                    f"{lock} is a symbolic link, not boomdyn's lock file; remove it",
                ) from None
            raise _named(exc, lock) from None
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:  # a hard link: another's file
            os.close(fd)
            raise ConfigError(
                "<command line>",
                flag,
                f"{lock} is not boomdyn's lock file (a regular file of one link); remove it",
            )
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "?"
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise _named(exc, lock) from None
            raise ConfigError(
                "<command line>",
                flag,
                f"{folder} is in use by another boomdyn process (pid {holder}, lock "
                f"{LOCK_NAME}); wait for it to finish or choose another folder",
            ) from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd
        os.close(fd)  # the previous holder removed the file between our open and lock: again


def _release(folder: str, fd: int) -> None:
    """Drop the lock taken by :func:`_acquire`, removing the lock file while still holding it
    (safe: an acquirer checks that the file it locked is still the one at the path)."""
    with contextlib.suppress(OSError):
        os.unlink(os.path.join(folder, LOCK_NAME))
    os.close(fd)


class OutputFolder:
    """An output folder held by one writer for the length of a ``with`` block.

    Entering it creates the folder, takes an exclusive, non-blocking ``flock`` on
    ``DIR/.boomdyn.lock`` (a second writer gets :class:`~boomdyn.base.errors.ConfigError` naming
    ``flag``: one line, exit 2), removes what the folder's previous writer owned
    (:func:`remove_owned`) and starts a new manifest. Every file then written into it by
    :func:`atomic_writer` is claimed in ``DIR/manifest.json`` *before* it is created, so a writer
    killed at any instant leaves nothing the next one cannot clean. The lock file is removed on
    leaving (the acquirer checks it locked the file still at that path, so removal is safe); a
    killed writer's lock file is harmless (the kernel dropped its lock).

    Parameters
    ----------
    path : the folder
    command : what writes it (e.g. ``"boomdyn run"``), recorded in the manifest
    name : the scenario, sweep or study name, recorded in the manifest
    flag : the command-line option that named the folder (for messages)
    resume : a writer that continues its own earlier work (a Monte Carlo campaign): when the
        previous writer was the same command with the same name, its files are kept (and stay
        owned) and only its stale temporaries are removed
    ahead : names of files the writer will write, claimed in the manifest the folder starts
        with (:meth:`claim_ahead`)
    expects : names of files the writer may write (not claimed): with ``ahead`` and the
        manifest, each must be a regular file if it is there; a link, FIFO, socket, device or
        folder in its place refuses the folder before any work (ConfigError naming ``flag``)
    """

    def __init__(
        self,
        path,
        command: str,
        name: str,
        flag: str = "--out",
        resume=False,
        ahead=(),
        expects=(),
    ):
        self.path = os.path.abspath(os.fspath(path))
        self.command, self.name, self.flag, self.resume = command, name, flag, resume
        self.ahead = tuple(ahead)
        self.expects = tuple(expects)
        self._ahead: set = set()  # names claimed ahead and not written yet
        self.files: set = set()
        self.folders: set = set()
        self._fd = None
        self.removed: list = []

    def _lock(self) -> None:
        self._fd = _acquire(self.path, self.flag)

    def _unlock(self) -> None:
        if self._fd is not None:
            _release(self.path, self._fd)
            self._fd = None

    # -- manifest
    def _write_manifest(self) -> None:
        m = dict(
            written_by=self.command,
            name=self.name,
            files=sorted(self.files),
            folders=sorted(self.folders),
            note="what this writer owns: the next boomdyn writer of this folder removes these "
            "(and only these) first",
        )
        _write_replace(os.path.join(self.path, MANIFEST_NAME), json_text(m))

    def claim(self, name: str) -> None:
        """Record file ``name`` (in this folder) as written by this writer."""
        self._ahead.discard(name)  # claimed ahead: now written
        if name not in self.files and name != MANIFEST_NAME:
            self.files.add(name)
            self._write_manifest()

    def claim_ahead(self, names) -> None:
        """Claim, in one manifest write, the files (in this folder) a writer is about to write,
        rather than one write per file as each is created (``ahead``: the same, in the manifest
        the folder starts with). Only names not in the folder now: a user's file of such a name
        is claimed when it is overwritten, as ever (a writer killed before that leaves it to its
        user). Names claimed ahead and not written by the time the folder is left (a run cut
        short by an error or a signal) are dropped from the manifest then; only a writer killed
        outright leaves them claimed (the next writer's removal finds no file, or a file put
        there since under that name)."""
        new = self._unclaimed(names)
        if new:
            self.files |= new
            self._ahead |= new
            self._write_manifest()

    def _unclaimed(self, names) -> set:
        """The plain names of ``names`` not claimed yet and not in the folder."""
        return {
            n
            for n in names
            if n not in self.files
            and n != MANIFEST_NAME
            and _plain_name(n)
            and not os.path.lexists(os.path.join(self.path, n))
        }

    def subfolder(
        self, name: str, command: str | None = None, sub_name: str | None = None, ahead=()
    ):
        """An :class:`OutputFolder` for ``DIR/name``, recorded as owned by this one (enter it;
        ``ahead``: the files it claims as it starts)."""
        if not _plain_name(name):
            raise ValueError(f"not a plain folder name: {name!r}")
        if name not in self.folders:
            self.folders.add(name)
            self._write_manifest()
        return OutputFolder(
            os.path.join(self.path, name),
            command or self.command,
            sub_name or name,
            self.flag,
            self.resume,
            ahead,
        )

    def _check_entries(self) -> None:
        """The files this writer will (re)write are regular files where they exist: anything
        else in their place is the user's, refused before any work, never written through or
        replaced (a FIFO there would block a run rewriting it after every case)."""
        for n in (MANIFEST_NAME, *self.ahead, *self.expects):
            p = os.path.join(self.path, n)
            try:
                mode = os.lstat(p).st_mode
            except (FileNotFoundError, NotADirectoryError):
                continue
            except OSError as exc:
                raise ConfigError("<command line>", self.flag, f"{p}: {exc.strerror}") from None
            if not stat.S_ISREG(mode):
                raise ConfigError(
                    "<command line>",
                    self.flag,
                    f"{p} is {_kind_name(mode)}, where boomdyn writes a file of its own; remove "
                    "it or choose another folder",
                )

    def __enter__(self):
        key = os.path.realpath(self.path)
        if key in _ACTIVE:
            raise RuntimeError(f"{self.path} is already held by this process")
        try:
            os.makedirs(self.path, exist_ok=True)
        except OSError as exc:
            raise _named(exc, exc.filename or self.path) from None
        self._check_entries()
        self._lock()
        try:
            old = read_manifest(self.path)
            if self.resume and (old.get("written_by"), old.get("name")) == (
                self.command,
                self.name,
            ):
                self.files, self.folders = set(old["files"]), set(old["folders"])
                owned = {*self.files, MANIFEST_NAME}
                self.removed = _remove_files(self.path, _temporaries_of(owned))
            else:
                self.removed = remove_owned(self.path, self.flag)
            self._ahead = self._unclaimed(self.ahead)
            self.files |= self._ahead
            self._write_manifest()
        except BaseException:
            self._unlock()
            raise
        _ACTIVE[key] = self
        return self

    def __exit__(self, *exc):
        _ACTIVE.pop(os.path.realpath(self.path), None)
        try:
            if self._ahead:  # claimed ahead, never written (a run cut short): not owned
                self.files -= self._ahead
                self._ahead = set()
                with contextlib.suppress(OSError):  # else the claims stay: the old manifest
                    self._write_manifest()
        finally:
            self._unlock()
        return False


def release_inherited() -> None:
    """In a forked child: forget (and close) the folders held by the parent, so a lock never
    outlives the process that took it because a child still runs."""
    for f in list(_ACTIVE.values()):
        if f._fd is not None:
            os.close(f._fd)
            f._fd = None
    _ACTIVE.clear()
