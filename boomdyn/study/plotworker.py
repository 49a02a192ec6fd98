"""Draw ``boomdyn run``'s figure in a child process that imports matplotlib while the cases run.

Importing matplotlib (~0.3 s CPU) and drawing the figure cost more than a short run's
simulation. :class:`FigureWorker` starts ``python -m boomdyn.study.plotworker`` when the run
begins; the child imports matplotlib on the other core while the parent builds the system and
simulates. At the end the parent sends the figure's data (:class:`boomdyn.study.plots.FigureData`:
text and arrays, no simulator objects, so the child never imports Pinocchio) through the child's
stdin and reads the figure's bytes (:func:`boomdyn.study.plots.figure_bytes`, the same bytes as
drawn in process) from its stdout; the parent writes the file itself (``atomic_writer``, claimed
in the folder's manifest), so the child never touches the output folder. If the child cannot
start, dies, hangs or answers anything but a figure, the parent draws the figure itself, as
without a worker: the run's files are the same either way. The child ignores Ctrl-C (the
parent, interrupted, kills it).
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys

#: longest wait for the child's figure before the parent draws it itself [s]
ANSWER_TIMEOUT_S = 120.0
_MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "svg": b"<?xml", "pdf": b"%PDF"}


def worth_a_worker() -> bool:
    """A child pays only with a second core to import matplotlib on (``BOOMDYN_PLOT_WORKER=0``
    in the environment: never, the figure is drawn in process)."""
    if os.environ.get("BOOMDYN_PLOT_WORKER") == "0":
        return False
    try:
        return len(os.sched_getaffinity(0)) >= 2
    except AttributeError:  # no sched_getaffinity (macOS)
        return (os.cpu_count() or 1) >= 2


class FigureWorker:
    """A child process that will draw one scenario figure (see the module's doc).

    Use as a context manager: leaving the block ends the child if it still runs."""

    def __init__(self, command=None):
        cmd = command or [sys.executable, "-m", "boomdyn.study.plotworker"]
        self.failure = ""
        try:
            self.proc = subprocess.Popen(
                cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE
            )
        except OSError:
            self.proc = None  # e.g. no executable: the figure is drawn in process

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """End the child if it still runs (nothing of it is left on disk)."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
        if self.proc is not None:
            self.proc.wait()
            for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
                if f is not None and not f.closed:
                    f.close()

    def figure(self, data, fmt: str):
        """The bytes of the figure of ``data`` (:class:`~boomdyn.study.plots.FigureData`) drawn
        by the child, or None (the child failed, :attr:`failure` says how: draw it here)."""
        if self.proc is None:
            self.failure = "could not start"
            return None
        try:
            out, err = self.proc.communicate(
                pickle.dumps((data, fmt), protocol=pickle.HIGHEST_PROTOCOL),
                timeout=ANSWER_TIMEOUT_S,
            )
        except subprocess.TimeoutExpired:
            self.close()
            self.failure = f"no answer in {ANSWER_TIMEOUT_S:g} s"
            return None
        except (OSError, ValueError) as exc:  # its pipes broke
            self.close()
            self.failure = f"{type(exc).__name__}: {exc}"
            return None
        if self.proc.returncode != 0 or not out.startswith(_MAGIC[fmt]):
            last = err.decode(errors="replace").strip().splitlines()[-1:] or ["no message"]
            self.failure = f"exit {self.proc.returncode}: {last[0][:200]}"
            return None
        return out


def write_figure(worker, srun, path, fmt: str) -> str:
    """Write ``srun``'s figure to ``path``: the worker's bytes, else drawn in this process (and
    one line on stderr says why). Returns who drew it ("worker" or "in process")."""
    from boomdyn.base.io import atomic_writer
    from boomdyn.study.plots import draw_scenario, figure_bytes, figure_data

    data = figure_data(srun)
    out = worker.figure(data, fmt) if worker is not None else None
    drew = "worker"
    if out is None:
        if worker is not None:
            print(
                f"  figure drawn in this process: its worker failed ({worker.failure})",
                file=sys.stderr,
            )
        out, drew = figure_bytes(draw_scenario(data), fmt), "in process"
    with atomic_writer(path, binary=True) as fh:
        fh.write(out)
    return drew


def main() -> int:
    """The child: import matplotlib, wait for the data, draw, answer."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    import matplotlib.backends.backend_agg  # noqa: F401  (the imports this child is for)
    import matplotlib.figure  # noqa: F401

    from boomdyn.study import figlayout  # noqa: F401
    from boomdyn.study.plots import draw_scenario, figure_bytes

    message = sys.stdin.buffer.read()
    if not message:
        return 1  # the parent left without asking
    data, fmt = pickle.loads(message)
    sys.stdout.buffer.write(figure_bytes(draw_scenario(data), fmt))
    sys.stdout.buffer.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
