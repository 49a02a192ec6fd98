"""What the batch commands share (``boomdyn sweep``, ``boomdyn montecarlo``): a worker bound to
its parent, the identity of the code a worker computes with, and a case's summary row."""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

#: how often a worker checks that its parent is still there [s] (the fallback of PDEATHSIG)
WATCHDOG_PERIOD_S = 0.5
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def bind_to_parent(parent_pid: int) -> None:
    """Call first in a worker process: never hold what the parent holds, and die with it.

    Closes the output folders' lock descriptors inherited by a fork
    (:func:`boomdyn.base.io.release_inherited`: an ``flock`` is shared by every descriptor of
    its open file, so a child keeping one would keep the folder locked after the parent died),
    asks the kernel to SIGKILL this process when its parent ends (``prctl(PR_SET_PDEATHSIG)``,
    Linux) and starts a daemon thread that ends the process when its parent pid is no longer
    ``parent_pid`` (every platform; also covers a parent gone before the ``prctl``). A worker
    has nothing of its own to save: its results are the parent's to write.

    Parameters
    ----------
    parent_pid : the pid of the process that started this worker (``os.getpid()`` there)
    """
    import signal

    from boomdyn.base.io import release_inherited

    release_inherited()  # the output folder's lock stays the parent's alone
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent_pid:  # gone already (before the prctl took effect)
        os._exit(1)
    threading.Thread(
        target=_watch_parent, args=(parent_pid,), name="boomdyn-parent-watchdog", daemon=True
    ).start()


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(WATCHDOG_PERIOD_S)
        if os.getppid() != parent_pid:  # re-parented: the parent is dead
            os._exit(1)


def code_digest() -> str:
    """sha256 of boomdyn's and aero's Python sources and packaged data: a worker whose digest
    differs from the client's would compute other numbers."""
    import aero
    import boomdyn

    h = hashlib.sha256()
    for pkg in (boomdyn, aero):
        root = Path(pkg.__file__).parent
        for f in sorted(root.rglob("*")):
            if f.suffix in (".py", ".toml", ".urdf") and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def summary_row(result, theta_trim: float) -> dict:
    """The summary of one case result (units in the names); ``theta_trim`` [rad]."""
    from boomdyn.study.runner import load_statistics

    q = np.nan_to_num(result.q)
    return dict(
        status=result.status,
        t_end_s=float(result.t[-1]),
        switches=len(result.switches()),
        **load_statistics(result),
        peak_abs_dtheta_deg=float(np.max(np.abs(q[:, 1] - theta_trim)) * 180.0 / math.pi),
        peak_abs_phi_deg=float(np.max(np.abs(q[:, 0])) * 180.0 / math.pi),
        rhs_calls=int(result.nfev),
        message=result.message,
    )
