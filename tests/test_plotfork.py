"""boomdyn run's figure drawn by a forked child (boomdyn.study.plotfork, issue 18): the same
bytes as drawn in process, and every failure of the child leaves the figure to the parent.

The fork is made only in a process with one OS thread, so each check runs in a fresh
interpreter with one BLAS thread (as the CLI sets it), not in pytest's own process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux")

SCEN = 'name = "tiny"\ntitle = "fork check"\nhorizon_s = 0.3\n[[cases]]\nname = "up"\n'
ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1")


def _py(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**ENV, **env},
        timeout=300,  # a hang (a timeout not kept) fails here
    )


def test_child_figure_is_the_in_process_figure(tmp_path):
    """The child draws the bytes the parent would; a killed child or no time left gives None
    (the parent then draws), and close() reaps the child."""
    code = f"""
import os, signal, sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
import numpy as np
from boomdyn.study import plots
from boomdyn.study.plotfork import FigureChild
t = np.linspace(0.0, 1.0, 50)
cur = plots.CaseCurves(name="a", t=t, columns={{"fz_N": np.sin(t)}}, events=())
data = plots.FigureData(title="t", plot=("fz_N",), cases=(cur,))
ref = plots.figure_bytes(plots.draw_scenario(data), "png")
c = FigureChild.start(); assert c is not None
got = c.figure_bytes(data, "png"); c.close()
print("same", got == ref)
c = FigureChild.start(); os.kill(c.pid, signal.SIGKILL); os.waitpid(c.pid, 0)
print("killed", c.figure_bytes(data, "png", timeout=5.0)); c.close()
c = FigureChild.start()
print("no time", c.figure_bytes(data, "png", timeout=0.0)); c.close()
try:
    os.kill(c.pid, 0); print("reaped False")
except ProcessLookupError:
    print("reaped True")
"""
    p = _py(code)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split("\n")[:4] == ["same True", "killed None", "no time None", "reaped True"]


def test_run_figure_the_same_with_and_without_the_child(tmp_path):
    (tmp_path / "tiny.toml").write_text(SCEN)
    outs = []
    for fork in ("1", "0"):
        out = tmp_path / f"o{fork}"
        p = subprocess.run(
            [sys.executable, "-m", "boomdyn.cli", "run", str(tmp_path / "tiny.toml"), "--out",
             str(out)],
            capture_output=True, text=True, env={**ENV, "BOOMDYN_PLOT_FORK": fork},
        )  # fmt: skip
        assert p.returncode == 0, p.stderr[-2000:]
        outs.append(out)
    for name in ("tiny.png", "up.csv", "summary.json", "trim.json"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name


def test_a_terminated_run_leaves_no_child(tmp_path):
    """SIGTERM while the cases run: the run stops as it does without a child, and no process of
    it (the child has the parent's command line) is left behind."""
    long = SCEN.replace("horizon_s = 0.3", "horizon_s = 50000.0\noutput_dt_s = 1.0")
    (tmp_path / "long.toml").write_text(long)  # ~1 min of work: stopped after 3 s
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "boomdyn.cli", "run", str(tmp_path / "long.toml"), "--out",
           str(out)]  # fmt: skip
    p = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(3.0)
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=60)[1].decode()
    assert p.returncode != 0, err
    time.sleep(0.5)
    mine = []
    for d in Path("/proc").iterdir():
        try:
            if str(out).encode() in (d / "cmdline").read_bytes():
                mine.append(d.name)
        except OSError:
            continue
    assert not mine, mine


def test_a_child_that_never_reads_cannot_block_the_parent():
    """A child stuck before it reads (here: stopped by SIGSTOP) leaves the parent's write of a
    figure larger than a pipe's buffer to time out: None, the parent draws."""
    code = """
import os, signal, time
import numpy as np
from boomdyn.study import plots
from boomdyn.study.plotfork import FigureChild
t = np.linspace(0.0, 1.0, 200_000)  # ~3 MB of data: more than a pipe holds
cur = plots.CaseCurves(name="a", t=t, columns={"fz_N": np.sin(t)}, events=())
data = plots.FigureData(title="t", plot=("fz_N",), cases=(cur,))
c = FigureChild.start(); os.kill(c.pid, signal.SIGSTOP)
got = c.figure_bytes(data, "png", timeout=1.0)
c.close()
print(got is None, True)
"""
    p = _py(code)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split() == ["True", "True"], p.stdout
