"""The figure of ``boomdyn run`` drawn by a forked child while the cases run (issue 18).

matplotlib's import (~0.3 s) and one draw (~0.25 s) were most of a short ``boomdyn run``. When
the run will draw its figure, :meth:`FigureChild.start` forks the process first thing (before
the system is built): the child imports matplotlib on the other core while the parent builds,
trims and simulates, then reads the figure's data (:class:`~boomdyn.study.plots.FigureData`)
from a pipe, draws it and sends the file's bytes back. The parent writes the file itself
(atomically, claimed in the run's manifest).

The child is only a speed-up, never needed: the parent draws the figure in process (the same
code, the same bytes) when the child cannot be started (not Linux, more than one OS thread in
the process, ``BOOMDYN_PLOT_FORK=0``) or fails in any way (an exception, a signal, a short or
garbled answer, :data:`TIMEOUT_S` of silence). The child leaves through ``os._exit`` (none of
the parent's exit handlers, output folders or locks run in it), and the parent kills and reaps
it on every way out (:meth:`FigureChild.close`). A fork is made only with a single OS thread in
the process: a thread pool (e.g. a BLAS library's) does not survive a fork.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import struct
import sys
import time

#: the longest the parent waits for the child's figure before it draws it itself [s]
TIMEOUT_S = 60.0
#: the largest answer the parent accepts [bytes] (a 150 dpi figure is ~0.2 MB)
MAX_ANSWER = 64 << 20
_HEADER = struct.Struct("!Q")


def _single_thread() -> bool:
    try:
        return len(os.listdir("/proc/self/task")) == 1
    except OSError:
        return False


def _read_exact(fd: int, n: int, deadline: float) -> bytes | None:
    """``n`` bytes from ``fd`` before ``deadline`` (time.monotonic), or None."""
    out = bytearray()
    while len(out) < n:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            return None
        chunk = os.read(fd, min(n - len(out), 1 << 20))
        if not chunk:
            return None
        out += chunk
    return bytes(out)


def _write_all(fd: int, data: bytes, deadline: float = float("inf")) -> bool:
    """Write ``data`` to the pipe ``fd`` before ``deadline`` (time.monotonic); False if the
    reader takes none of it in time (a child stuck before it reads cannot block the parent)."""
    view = memoryview(data)
    while view:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([], [fd], [], min(left, 3600.0))[1]:
            return False
        view = view[os.write(fd, view[: select.PIPE_BUF]) :]  # never blocks once writable
    return True


def _child(r_data: int, w_answer: int) -> None:
    """The child's whole life: import matplotlib, draw the figure it is sent, answer, exit."""
    code = 1
    try:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        from boomdyn.study import plots

        plots.new_figure(1.0, 1.0)  # matplotlib imported while the parent simulates
        head = _read_exact(r_data, _HEADER.size, time.monotonic() + 3600.0)
        if head is not None:
            (n,) = _HEADER.unpack(head)
            blob = _read_exact(r_data, n, time.monotonic() + TIMEOUT_S)
            if blob is not None:
                data, fmt = pickle.loads(blob)  # noqa: S301 - from our own parent process
                out = plots.figure_bytes(plots.draw_scenario(data), fmt)
                _write_all(w_answer, _HEADER.pack(len(out)) + out)
                code = 0
    except BaseException:  # noqa: BLE001 - the parent draws the figure itself
        pass
    finally:
        os._exit(code)


class FigureChild:
    """A forked process that draws one figure (see the module docstring)."""

    def __init__(self, pid: int, w_data: int, r_answer: int):
        self.pid, self.w_data, self.r_answer = pid, w_data, r_answer

    @classmethod
    def start(cls) -> FigureChild | None:
        """Fork the child, or None where it cannot help (the parent then draws in process)."""
        if (
            os.environ.get("BOOMDYN_PLOT_FORK", "1") == "0"
            or not hasattr(os, "fork")
            or not sys.platform.startswith("linux")
            or not _single_thread()
        ):
            return None
        r_data, w_data = os.pipe()
        r_answer, w_answer = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            for fd in (r_data, w_data, r_answer, w_answer):
                os.close(fd)
            return None
        if pid == 0:  # the child
            os.close(w_data)
            os.close(r_answer)
            _child(r_data, w_answer)
        os.close(r_data)
        os.close(w_answer)
        return cls(pid, w_data, r_answer)

    def figure_bytes(self, data, fmt: str, timeout: float = TIMEOUT_S) -> bytes | None:
        """The file of the figure of ``data`` (a FigureData) in ``fmt``, drawn by the child;
        None if the child does not deliver it within ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        try:
            blob = pickle.dumps((data, fmt), protocol=pickle.HIGHEST_PROTOCOL)
            if not _write_all(self.w_data, _HEADER.pack(len(blob)) + blob, deadline):
                return None
        except OSError:  # the child is gone (a broken pipe)
            return None
        head = _read_exact(self.r_answer, _HEADER.size, deadline)
        if head is None:
            return None
        (n,) = _HEADER.unpack(head)
        if not 0 < n <= MAX_ANSWER:
            return None
        return _read_exact(self.r_answer, n, deadline)

    def close(self) -> None:
        """Stop the child (if it still runs) and reap it; close the pipes."""
        for fd in (self.w_data, self.r_answer):
            try:
                os.close(fd)
            except OSError:
                pass
        try:
            os.kill(self.pid, signal.SIGKILL)
        except OSError:
            pass
        try:
            os.waitpid(self.pid, 0)
        except OSError:
            pass
