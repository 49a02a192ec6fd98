"""CPU time of ``boomdyn run fig5a``'s figure: importing matplotlib, building the figure, saving
the PNG; the computed layout (``boomdyn.study.figlayout.grid_layout``) against
``Figure.tight_layout`` on the same figure.

Each round runs each variant in a fresh interpreter (the figure's data loaded from a pickle made
once from a real fig5a run), rounds interleaved, best of N::

    python benchmarks/bench_plot.py [N]
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import pickle, sys, time
T = time.process_time
data = pickle.load(open(sys.argv[1], "rb"))
t0 = T()
import matplotlib.figure, matplotlib.backends.backend_agg
t1 = T()
from boomdyn.study import figlayout, plots
if sys.argv[2] == "tight_layout":
    def tight(fig, axes, bottom_in=0.0):
        fig.tight_layout(rect=(0.0, (bottom_in + figlayout.PAD_IN) / fig.get_figheight(), 1, 1))
    figlayout.grid_layout = tight
t2 = T()
fig = plots.draw_scenario(data)
t3 = T()
png = plots.figure_bytes(fig, "png")
t4 = T()
print(t1 - t0, t3 - t2, t4 - t3, len(png))
"""


def figure_data_file(d: Path) -> Path:
    from boomdyn.analysis.trim import trim
    from boomdyn.sim.system import System
    from boomdyn.study.plots import figure_data
    from boomdyn.study.runner import run_scenario
    from boomdyn.study.scenario import load_scenario

    s = System.build()
    srun = run_scenario(s, load_scenario("fig5a"), trim(s, raise_on_failure=True))
    path = d / "fig5a_figure.pkl"
    path.write_bytes(pickle.dumps(figure_data(srun)))
    return path


def main(n: int = 5) -> None:
    variants = ("grid_layout", "tight_layout")
    with tempfile.TemporaryDirectory() as tmp:
        data = figure_data_file(Path(tmp))
        runs: dict = {v: [] for v in variants}
        for k in range(n):
            for v in variants if k % 2 == 0 else variants[::-1]:
                out = subprocess.run(
                    [sys.executable, "-c", CHILD, str(data), v],
                    capture_output=True,
                    text=True,
                    check=True,
                    env=dict(os.environ),
                ).stdout.split()
                runs[v].append(tuple(float(x) for x in out))
    print(f"fig5a figure, CPU time, best of {n} fresh processes (rounds interleaved)")
    print(f"{'layout':14s} {'import mpl':>11s} {'build':>8s} {'save PNG':>9s} {'build+save':>11s}")
    best = {}
    for v in variants:
        imp = min(r[0] for r in runs[v])
        build = min(r[1] for r in runs[v])
        save = min(r[2] for r in runs[v])
        both = min(r[1] + r[2] for r in runs[v])
        best[v] = both
        print(f"{v:14s} {imp:10.3f}s {build:7.3f}s {save:8.3f}s {both:10.3f}s")
    ratio = best["grid_layout"] / best["tight_layout"]
    print(f"build+save, grid_layout / tight_layout: {ratio:.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
