"""The figure worker of ``boomdyn run`` (boomdyn/study/plotworker.py): the same bytes as a
figure drawn in process; a worker that dies, hangs or answers garbage still leaves the figure
(drawn in process, said on stderr); Ctrl-C ends the child and leaves no file behind."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from boomdyn.study import plotworker
from boomdyn.study.plots import CaseCurves, FigureData, draw_scenario, figure_bytes


def _data(title="worker test"):
    t = np.linspace(0.0, 20.0, 401)
    cases = tuple(
        CaseCurves(
            name=f"case_{k}",
            t=t,
            columns={"fx_N": (k + 1) * 100.0 * np.sin(t), "fz_N": (k + 1) * 50.0 * np.cos(t)},
            events=(("static_to_moving", 1.0 + k), ("disconnect", 15.0 + k)),
        )
        for k in range(3)
    )
    return FigureData(title=title, plot=("fx_N", "fz_N"), cases=cases)


class _Run:
    """What write_figure takes: a ScenarioRun stand-in whose figure_data is given."""


@pytest.fixture
def data_run(monkeypatch):
    data = _data()
    monkeypatch.setattr("boomdyn.study.plots.figure_data", lambda srun: data)
    return data, _Run()


@pytest.mark.parametrize("fmt", ["png", "svg", "pdf"])
def test_worker_bytes_are_the_in_process_bytes(data_run, tmp_path, fmt):
    data, srun = data_run
    with plotworker.FigureWorker() as w:
        assert plotworker.write_figure(w, srun, tmp_path / f"f.{fmt}", fmt) == "worker"
    assert (tmp_path / f"f.{fmt}").read_bytes() == figure_bytes(draw_scenario(data), fmt)


@pytest.mark.parametrize(
    "code,why",
    [
        ("import sys; sys.stderr.write('boom\\n'); sys.exit(3)", "exit 3: boom"),
        ("import sys; sys.stdin.read(); print('not a figure')", "exit 0"),
        ("import os; os.kill(os.getpid(), 9)", "exit -9"),
    ],
)
def test_failed_worker_figure_drawn_in_process(data_run, tmp_path, capsys, code, why):
    data, srun = data_run
    with plotworker.FigureWorker([sys.executable, "-c", code]) as w:
        assert plotworker.write_figure(w, srun, tmp_path / "f.png", "png") == "in process"
    assert (tmp_path / "f.png").read_bytes() == figure_bytes(draw_scenario(data), "png")
    assert f"its worker failed ({why}" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]  # no temporary left


def test_hung_worker_is_killed(data_run, tmp_path, monkeypatch):
    _, srun = data_run
    monkeypatch.setattr(plotworker, "ANSWER_TIMEOUT_S", 0.5)
    w = plotworker.FigureWorker([sys.executable, "-c", "import time; time.sleep(60)"])
    t0 = time.monotonic()
    assert plotworker.write_figure(w, srun, tmp_path / "f.png", "png") == "in process"
    assert time.monotonic() - t0 < 30 and w.proc.poll() is not None
    assert "no answer in 0.5 s" in w.failure


def test_unstartable_worker(data_run, tmp_path):
    _, srun = data_run
    w = plotworker.FigureWorker([str(tmp_path / "no-such-program")])
    assert plotworker.write_figure(w, srun, tmp_path / "f.png", "png") == "in process"
    assert (tmp_path / "f.png").exists()


def test_worker_left_without_data_exits():
    """The parent gone (its end of the pipe closed) before asking: the child ends by itself."""
    w = plotworker.FigureWorker()
    w.proc.stdin.close()
    assert w.proc.wait(timeout=60) == 1
    w.close()


def test_worker_off_by_environment(monkeypatch):
    monkeypatch.setenv("BOOMDYN_PLOT_WORKER", "0")
    assert not plotworker.worth_a_worker()


def _children(pid: int) -> list:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    if int(f.read().rpartition(")")[2].split()[1]) == pid:
                        out.append(int(d))
            except OSError:
                pass
    return out


@pytest.mark.skipif(not plotworker.worth_a_worker(), reason="one core: no worker is started")
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc")
def test_ctrl_c_ends_the_worker(tmp_path):
    """SIGINT to the whole process group (a terminal's Ctrl-C) during the cases: the run says
    it was interrupted, exits 130, its worker is gone, no figure and no temporary file left."""
    f = tmp_path / "long.toml"
    f.write_text(
        'name = "long"\ntitle = "long"\nhorizon_s = 300.0\nplot = ["fz_N"]\n'
        '[[cases]]\nname = "a"\ndisplacement_m = [0.0, 0.0, 0.1]\n'
        '[[cases]]\nname = "b"\ndisplacement_m = [0.0, 0.0, 0.2]\n'
    )
    out = tmp_path / "out"
    p = subprocess.Popen(
        [sys.executable, "-m", "boomdyn.cli", "run", str(f), "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a shell job
    )
    deadline = time.monotonic() + 120
    kids: list = []
    while time.monotonic() < deadline and not (kids and (out / "a.csv").exists()):
        kids = kids or _children(p.pid)
        time.sleep(0.05)
    assert kids, "no worker started"
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130 and "interrupted" in err, err
    for k in kids:
        assert not os.path.exists(f"/proc/{k}"), "the worker outlived its run"
    assert not (out / "long.png").exists()
    assert not [x for x in out.iterdir() if x.name.startswith(".tmp")]
