"""What a user waits for at the command line (issue 18), measured in this one run.

1. ``boomdyn --help``: wall time, and whether Pinocchio, numba or matplotlib were imported;
2. ``boomdyn run fig5a`` end to end with its plot and with ``--no-plots``: simulated seconds (the
   sum over the cases of each case's end time, from summary.json) per wall second;
3. ``boomdyn run fig5b --no-plots`` minus ``boomdyn trim`` (the fixed cost: start-up, model,
   trim), against right-hand-side calls x a bare ``pin.aba`` on the same model;
4. a sweep case as a sweep worker runs it (``run_case`` and its summary row, in process), per
   case against its right-hand-side calls x ``pin.aba``, for 8 cases of bench_sweep's grid.

Whether the Pinocchio extension (``boomdyn.base._pinshim``, built by ``pip install``) is loaded
is printed.

The commands run as subprocesses in interleaved rounds (every round runs each command once) and
each figure is the best of the rounds, so that load from other jobs on the machine hits every
command alike; ``pin.aba`` is timed in this process between the rounds, best of all readings.
Nine rounds: the fig5b figure is the difference of two ~0.2-0.3 s process timings whose spread
on a shared two-core machine is ~15 ms; with five, its best-of readings of one build varied by
~20 ms from run to run (benchmarks/README.md).

Run: ``.venv/bin/python benchmarks/bench_startup.py [rounds]`` (part of ``make bench``).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

HEAVY = ("pinocchio", "numba", "matplotlib")
ROUNDS = int(sys.argv[1]) if len(sys.argv) > 1 else 9


def cli(*args, env=None) -> tuple:
    """(wall [s], CPU user + system [s]) of ``boomdyn ARGS`` in a fresh interpreter (output
    discarded). CPU time is the figure that load from other jobs disturbs least."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "boomdyn.cli", *args],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=None if env is None else {**os.environ, **env},
    )
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def help_imports() -> list:
    p = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "boomdyn.cli", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    names = {
        ln.rsplit("|", 1)[1].strip().split(".")[0] for ln in p.stderr.splitlines() if "|" in ln
    }
    return sorted(names & set(HEAVY))


def aba_us(cpu: bool = False) -> float:
    """Best time [us] of a bare ``pin.aba`` (with external forces) on the packaged model, by the
    wall clock or (``cpu``) by this process's CPU time (the unit of the CPU-time ratios)."""
    import pinocchio as pin

    from boomdyn.sim.system import System

    m = System.build(aero=False).model
    rng = np.random.default_rng(0)
    qp, vp = m.to_pin(rng.normal(0, 0.3, 6)), m.to_pin(rng.normal(0, 0.3, 6))
    tau = np.zeros(6)
    fext = pin.StdVec_Force()
    for _ in range(m.model.njoints):
        fext.append(pin.Force(rng.normal(0, 1e3, 6)))
    timer = time.process_time if cpu else time.perf_counter
    return (
        min(
            timeit.timeit(
                lambda: pin.aba(m.model, m.data, qp, vp, tau, fext), number=20000, timer=timer
            )
            / 20000
            for _ in range(5)
        )
        * 1e6
    )


def sweep_case_ratios(aba_us_now) -> list:
    """(case, wall [s], rhs calls) per case of an 8-case sweep grid, best of 3 interleaved rounds,
    each case as a sweep worker runs it (simulation and summary row)."""
    from boomdyn.study import sweep as sw

    grid = (
        'name = "bench"\ntitle = "bench"\nhorizon_s = 20.0\n[grid]\n'
        "displacement_z_m = [-0.5, 0.3]\ndisplacement_y_m = [0.0, 0.3]\n"
        "velocity_x_m_s = [-0.1, 0.1]\n"
    )
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "g.toml"
        f.write_text(grid)
        sweep = sw.load_sweep(f)
    sw.prepare(sweep, None, None, "pinocchio", None)
    n = len(sweep.scenario.cases)
    best, best_cpu, nfev = [float("inf")] * n, [float("inf")] * n, [0] * n
    aba, aba_cpu = [aba_us_now], [float("inf")]
    for _ in range(3):
        for k in range(n):
            t0, c0 = time.perf_counter(), time.process_time()
            row = sw._run_one(k)
            best[k] = min(best[k], time.perf_counter() - t0)
            best_cpu[k] = min(best_cpu[k], time.process_time() - c0)
            nfev[k] = row["rhs_calls"]
        aba.append(aba_us())
        aba_cpu.append(aba_us(cpu=True))
    rows = [(sweep.scenario.cases[k].name, best[k], best_cpu[k], nfev[k]) for k in range(n)]
    return rows, min(aba), min(aba_cpu)


def scenario_totals(out: Path) -> tuple:
    """(simulated seconds, right-hand-side calls) summed over a run's cases."""
    s = json.loads((out / "summary.json").read_text())
    return sum(c["t_end_s"] for c in s), sum(c["right_hand_side_calls"] for c in s)


def main():
    from boomdyn.base import native

    heavy = help_imports()
    print(f"Pinocchio extension: {'loaded' if native.available() else native.why_missing()}")
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        cli("run", "fig5b", "--out", str(d / "warm"), "--no-plots")  # numba cache loaded
        cmds = {
            "help": (("--help",), None),
            "trim": (("trim",), None),
            "fig5a": (("run", "fig5a", "--out", str(d / "a")), None),
            "fig5a_noplot": (("run", "fig5a", "--out", str(d / "an"), "--no-plots"), None),
            "fig5b_noplot": (("run", "fig5b", "--out", str(d / "bn"), "--no-plots"), None),
        }
        best = {k: [float("inf"), float("inf")] for k in cmds}
        aba = aba_cpu = float("inf")
        for _ in range(ROUNDS):
            for k, (args, env) in cmds.items():
                wall, cpu = cli(*args, env=env)
                best[k] = [min(best[k][0], wall), min(best[k][1], cpu)]
            aba, aba_cpu = min(aba, aba_us()), min(aba_cpu, aba_us(cpu=True))
        sim_a, _ = scenario_totals(d / "a")
        sim_b, nfev_b = scenario_totals(d / "bn")
    print(
        f"best of {ROUNDS} interleaved rounds (wall, and CPU user+sys); bare pin.aba {aba:.2f} us "
        f"wall, {aba_cpu:.2f} us CPU"
    )
    print(
        f"boomdyn --help  {best['help'][0] * 1e3:6.0f} ms wall {best['help'][1] * 1e3:5.0f} ms CPU;"
        f" imports of {', '.join(HEAVY)}: {', '.join(heavy) or 'none'}"
    )
    print(
        f"boomdyn trim    {best['trim'][0] * 1e3:6.0f} ms wall {best['trim'][1] * 1e3:5.0f} ms CPU"
        " (start-up, model, trim)"
    )
    for k, label, bar in (
        ("fig5a", "with its plot", "50"),
        ("fig5a_noplot", "--no-plots", "100"),
    ):
        wall, cpu = best[k]
        print(
            f"boomdyn run fig5a {label:15s} {wall:5.2f} s wall {cpu:5.2f} s CPU for {sim_a:.1f} s "
            f"simulated: {sim_a / wall:5.1f}x real time by wall, {sim_a / cpu:5.1f}x by CPU "
            f"(bar {bar}x)"
        )
    net = best["fig5b_noplot"][0] - best["trim"][0]
    net_cpu = best["fig5b_noplot"][1] - best["trim"][1]
    ideal, ideal_cpu = nfev_b * aba * 1e-6, nfev_b * aba_cpu * 1e-6
    print(
        f"boomdyn run fig5b --no-plots {best['fig5b_noplot'][0]:5.2f} s - trim = "
        f"{net * 1e3:.0f} ms wall ({net_cpu * 1e3:.0f} ms CPU) for {nfev_b} rhs calls x "
        f"{aba:.2f} us = {ideal * 1e3:.1f} ms: {net / ideal:5.1f}x by wall, "
        f"{net_cpu / ideal_cpu:5.1f}x by CPU (bar 8x)"
    )
    rows, aba2, aba2_cpu = sweep_case_ratios(aba)
    ratios = [(w / (nf * aba2 * 1e-6), c / (nf * aba2_cpu * 1e-6)) for _, w, c, nf in rows]
    print(
        f"sweep cases (bare pin.aba {aba2:.2f} us wall, {aba2_cpu:.2f} us CPU): per case "
        "time / (rhs calls x pin.aba), by wall and by CPU"
    )
    for (name, w, _c, nf), (r, rc) in zip(rows, ratios, strict=True):
        print(f"  {name:40s} {w * 1e3:6.1f} ms {nf:5d} rhs calls {r:5.1f}x wall {rc:5.1f}x CPU")
    for i, how in ((0, "wall"), (1, "CPU")):
        rs = sorted(r[i] for r in ratios)
        print(f"  by {how}: worst {rs[-1]:.1f}x, median {rs[len(rs) // 2]:.1f}x (bar 5x)")


if __name__ == "__main__":
    main()
