"""Where boomdyn keeps what it makes for this machine (numba's cache of this source tree), and
how it reads what is kept there."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """Folder of boomdyn's caches: ``$BOOMDYN_CACHE`` (the Kane model's cache folder too), else
    ``$XDG_CACHE_HOME/boomdyn``, else ``~/.cache/boomdyn``. It may be a user's own folder:
    boomdyn removes only what it made."""
    if os.environ.get("BOOMDYN_CACHE"):
        return Path(os.environ["BOOMDYN_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "boomdyn"


def read_regular(path) -> bytes | None:
    """The bytes of ``path`` if it is a regular file (not a link, FIFO, device or folder), else
    None: what a cache holds is read without ever blocking on a FIFO put in its place."""
    import stat

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        chunks = []
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError:
        return None
    finally:
        os.close(fd)
