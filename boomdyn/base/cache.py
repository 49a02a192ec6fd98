"""Where boomdyn keeps what it builds for this machine (kernel builds, the Pinocchio shim,
numba's cache of this source tree)."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """Folder of the builds: ``$BOOMDYN_AOT_DIR``, else ``$XDG_CACHE_HOME/boomdyn``, else
    ``~/.cache/boomdyn``. It may be a user's own folder: boomdyn removes only what it made."""
    if os.environ.get("BOOMDYN_AOT_DIR"):
        return Path(os.environ["BOOMDYN_AOT_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "boomdyn"
