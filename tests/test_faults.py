"""Faults and outputs (issue 13, classes 2, 5, 10, 13, 14; issue 12's output-folder items):
real worker kills, real locks held by another process, real file-size limits and a real full
file system, strict JSON of an overflowing run. Each test failed on the code before the fix."""

import csv
import json
import math
import os
import re
import resource
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from cliutil import cli, one_line

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "boomdyn.cli"]


def strict_json(text: str):
    """json.loads that refuses NaN, Infinity and -Infinity (RFC 8259)."""

    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def children(pid: int) -> list:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


# cases long enough (~60 ms each with the compiled loops) that a signal sent after the first
# rows lands while workers are inside cases, not between them or after the last (10 s cases,
# ~10 ms each, let the sweep finish or a worker sit idle before the kill landed)
SWEEP = """name = "kill"
title = "worker kill"
horizon_s = 60.0
[grid]
displacement_z_m = [-0.3, -0.2, -0.1, 0.1, 0.2, 0.3, 0.4, 0.5]
"""


def _start_sweep(tmp_path, out, workers=2):
    f = tmp_path / "kill.toml"
    f.write_text(SWEEP)
    return subprocess.Popen(
        [*CLI, "sweep", str(f), "--out", str(out), "--workers", str(workers), "--no-plots"],
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )


def _wait_line(proc, pattern, limit_s=60.0):
    t0, seen = time.monotonic(), []
    for line in proc.stderr:
        seen.append(line)
        if re.search(pattern, line) or time.monotonic() - t0 > limit_s:
            return seen
    return seen


def _finish(proc, limit_s) -> str:
    """The rest of ``proc``'s stderr once it ends; fails (killing it) if it runs past limit_s."""
    try:
        return proc.communicate(timeout=limit_s)[1]
    except subprocess.TimeoutExpired:
        for k in children(proc.pid):
            os.kill(k, signal.SIGKILL)
        proc.kill()
        proc.communicate()
        pytest.fail(f"the sweep did not end by itself within {limit_s} s of the kill")


# ------------------------------------------------------------------ class 2: a killed worker
def test_sweep_worker_sigkill_is_retried_and_the_sweep_completes(tmp_path):
    """SIGKILL one worker mid-case (what the OOM killer does): the sweep ends by itself within
    30 s, retries that case once in a new worker, names it and the signal, and its sweep.csv is
    byte-identical to an undisturbed serial run (deterministic whatever the workers)."""
    (tmp_path / "kill.toml").write_text(SWEEP)
    ref = subprocess.run(
        [*CLI, "sweep", "kill.toml", "--out", "ref", "--no-plots"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert ref.returncode == 0, ref.stderr
    proc = _start_sweep(tmp_path, tmp_path / "o")
    _wait_line(proc, r"1/8 cases")
    kids = children(proc.pid)
    assert len(kids) == 2, kids
    t_kill = time.monotonic()
    os.kill(kids[0], signal.SIGKILL)
    err = _finish(proc, 30)
    assert time.monotonic() - t_kill < 30
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "BrokenProcessPool" not in err
    assert re.search(r"case_\d: worker process killed by SIGKILL.*run again", err), err
    meta = strict_json((tmp_path / "o" / "sweep.json").read_text())
    assert meta["finished"] == 8 and meta["statuses"]["lost"] == 0 and len(meta["retried"]) == 1
    assert (tmp_path / "o" / "sweep.csv").read_bytes() == (
        tmp_path / "ref" / "sweep.csv"
    ).read_bytes()


def test_sweep_workers_killed_again_and_again_lose_only_their_cases(tmp_path):
    """Every worker SIGKILLed as soon as it appears, after some rows are done: the sweep still
    ends by itself (within 30 s), keeps every finished row, gives each case up after two dead
    workers, names every lost case and why (stderr and sweep.json) and exits non-zero."""
    out = tmp_path / "o"
    proc = _start_sweep(tmp_path, out)
    _wait_line(proc, r"2/8 cases")
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < 30:
        for k in children(proc.pid):
            try:
                os.kill(k, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(0.01)
    err = _finish(proc, 5)
    assert proc.returncode == 1 and "Traceback" not in err, err
    meta = strict_json((out / "sweep.json").read_text())
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == 8 == meta["finished"]
    done = [r for r in rows if r["status"] == "completed"]
    lost = [r for r in rows if r["status"] == "lost"]
    assert len(done) >= 2 and len(done) + len(lost) == 8 and lost
    assert all(float(r["peak_abs_fz_N"]) > 0 for r in done)  # finished rows kept whole
    assert set(meta["lost"]) == {r["case"] for r in lost}
    for r in lost:  # given up after two dead workers, or after 20 dying before they start
        assert re.search(r"killed by SIGKILL.*(2 times|20 times in a row): given up", r["message"])
        assert f"{r['case']}: LOST: worker process killed by SIGKILL" in err
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


# ------------------------------------------------------------------ class 5: bounded samples
BOMB = 'name = "bomb"\ntitle = "b"\nhorizon_s = {h}\noutput_dt_s = {dt}\n'
CASE = '[[cases]]\nname = "c{k}"\n'


@pytest.mark.parametrize(
    "kind,text,keys",
    [
        ("run", BOMB.format(h=3600, dt=1e-4) + CASE.format(k=0), "horizon_s, output_dt_s"),
        (
            "run",
            BOMB.format(h=3600, dt=0.002) + "".join(CASE.format(k=k) for k in range(2)),
            "horizon_s, output_dt_s, cases",
        ),
        (
            "sweep",
            BOMB.format(h=3600, dt=1e-4) + "[grid]\nthrust_change = [0.0]\n",
            "horizon_s, output_dt_s",
        ),
    ],
    ids=["per_case_36M", "per_run_3.6M", "sweep_per_case"],
)
def test_sample_bomb_refused_up_front(tmp_path, kind, text, keys):
    """horizon_s = 3600 with output_dt_s = 1e-4 (36 M samples, ~15 GB before the fix): one line
    naming the file, the keys and the limit, exit 2, nothing written, at once."""
    f = tmp_path / "bomb.toml"
    f.write_text(text)
    p = subprocess.run(
        [*CLI, kind, str(f), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=30,
    )
    line = one_line(p.stderr)
    assert p.returncode == 2 and str(f) in line and keys in line and "2000000" in line, line
    assert not (tmp_path / "o").exists()


def test_sweep_workers_times_samples_bounded(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(BOMB.format(h=3000, dt=0.002) + "[grid]\nthrust_change = [0.0, 0.1]\n")
    p = subprocess.run(
        [*CLI, "sweep", str(f), "--workers", "2", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=30,
    )
    line = one_line(p.stderr)
    assert p.returncode == 2 and "--workers" in line and "3000002" in line, line
    assert not (tmp_path / "o").exists()


def test_disk_estimate_refused_on_a_small_file_system(tmp_path, capsys):
    """A real 300 kB tmpfs (root) as --out: the run's CSVs need ~1 MB, so it refuses up front,
    one line naming --out, the estimate and the free space (exit 2)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=300k", "tmpfs", str(mnt)]).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        rc, err = cli(capsys, "run", "fig5b", "--out", mnt / "o")
        line = one_line(err)
        assert rc == 2 and "--out" in line and "MB free" in line, line
        assert not list(mnt.iterdir())
    finally:
        subprocess.run(["umount", str(mnt)])


# ------------------------------------------------------------------ class 10: strict JSON
def test_json_text_is_strict_and_names_non_finite_values():
    from boomdyn.base.io import json_text

    obj = {
        "a": np.float64("nan"),
        "b": [1.0, np.inf, -math.inf],
        "c": {"d": np.bool_(True), "e": np.arange(2), "f": float("inf")},
        "g": 0.1,
    }
    d = strict_json(json_text(obj))
    assert d["a"] is None and d["b"] == [1.0, None, None] and d["c"]["f"] is None
    assert d["non_finite"] == {"a": "nan", "b[1]": "inf", "b[2]": "-inf"}
    assert d["c"]["non_finite"] == {"f": "inf"} and d["c"]["d"] is True and d["c"]["e"] == [0, 1]
    assert strict_json(json_text([math.nan])) == {"value": [None], "non_finite": {"[0]": "nan"}}
    finite = {"x": [0.1, 2.5e-300, -3.0], "y": {"z": 1}}  # finite data: json.dumps's bytes
    assert json_text(finite) == json.dumps(finite, indent=2, sort_keys=True) + "\n"


def test_json_list_text_is_json_text_of_the_list():
    """A summary joined from its rows' texts is the bytes of encoding the whole list: nested
    objects and lists, non-finite values (named in their row), text with quotes, line breaks
    and non-ASCII characters, empty objects and lists, no rows."""
    from boomdyn.base.io import json_list_text, json_text

    rng = np.random.default_rng(11)
    rows = []
    for k in range(7):
        row = {"case": f'c{k} "q"\nline\u00e9', "x": float(rng.normal()), "empty": {}, "l": []}
        row["nested"] = {"a": [1, {"b": [2.5, None, True]}], "f": np.float64(rng.normal())}
        row["bad"] = [math.nan, math.inf][k % 2] if k % 3 else 1.0
        rows.append(row)
    for n in range(len(rows) + 1):
        assert json_list_text([json_text(r) for r in rows[:n]]) == json_text(rows[:n])


def test_every_json_writer_goes_through_the_strict_helper():
    """One writer of JSON files and JSON on stdout (boomdyn.base.io.json_text): no json.dump,
    and no json.dumps inside a write, print or atomic_write_text call anywhere else (json.dumps
    for a hash key is not output)."""
    import ast

    import boomdyn

    src = Path(boomdyn.__file__).resolve().parents[1]  # the code under test
    writers = {"atomic_write_text", "print", "write"}

    def name(f):
        return f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")

    def is_json(call, attr):
        f = call.func
        return isinstance(f, ast.Attribute) and f.attr == attr and name(f.value) == "json"

    offenders = []
    for p in [*(src / "boomdyn").rglob("*.py"), *(src / "viewer").rglob("*.py")]:
        if p.name == "io.py" and p.parent.name == "base":
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            if not isinstance(node, ast.Call):
                continue
            inner = [n for n in ast.walk(node) if isinstance(n, ast.Call) and n is not node]
            if is_json(node, "dump") or (
                name(node.func) in writers and any(is_json(n, "dumps") for n in inner)
            ):
                offenders.append(f"{p.relative_to(src)}:{node.lineno}")
    assert not offenders, offenders


OV = (
    'name = "ov"\ntitle = "ov"\nhorizon_s = 1.0\n'
    '[[cases]]\nname = "a"\ndisplacement_m = [0.0, 0.0, 0.1]\n'
)


def _overflow_after(monkeypatch, t_fault):
    """Make the plant's derivatives overflow (a numpy scalar product beyond 1.8e308) after
    ``t_fault`` [s], as a hostile gain would."""
    from boomdyn.sim import plant

    # the plant's backends (Plant.rhs forwards to them); the old Plant had the method itself
    classes = list(getattr(plant, "BACKENDS", {}).values()) or [plant.Plant]
    for cls in classes:
        orig = cls.rhs

        def rhs(self, t, y, mode, inputs, dy, orig=orig):
            f = orig(self, t, y, mode, inputs, dy)
            if t > t_fault:
                dy[:] = dy * (np.float64(1e300) * np.float64(1e300))
            return f

        monkeypatch.setattr(cls, "rhs", rhs)


def test_overflowing_run_fails_cleanly_with_strict_json(tmp_path, monkeypatch, capfd):
    """An overflow inside the run: no RuntimeWarning reaches the terminal, the case is failed
    with the reason, its trajectory up to the fault is kept, and every JSON file parses with a
    strict parser."""
    from boomdyn.cli import main

    _overflow_after(monkeypatch, 0.3)
    (tmp_path / "ov.toml").write_text(OV)
    out = tmp_path / "o"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rc = main(["run", str(tmp_path / "ov.toml"), "--out", str(out), "--no-plots"])
    assert rc == 1
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert "RuntimeWarning" not in capfd.readouterr().err
    files = sorted(out.glob("*.json"))
    assert {p.name for p in files} == {"manifest.json", "summary.json", "trim.json"}
    docs = {p.name: strict_json(p.read_text()) for p in files}
    (case,) = docs["summary.json"]
    assert case["status"] == "failed" and "overflow" in case["message"], case
    rows = list(csv.DictReader((out / "a.csv").open()))
    assert 0.2 <= float(rows[-1]["t_s"]) <= 0.3 and len(rows) >= 11


def test_non_finite_loads_are_a_failure_and_null_with_the_reason(tmp_path, monkeypatch):
    """A run whose loads come back infinite without any floating-point trap (compiled code):
    the case is failed, never completed, and summary.json says null plus why."""
    from boomdyn.cli import main
    from boomdyn.study import runner

    orig = runner.simulate

    def simulate(*a, **kw):
        res = orig(*a, **kw)
        res.nozzle_load_B[5:, 0] = np.inf
        return res

    monkeypatch.setattr(runner, "simulate", simulate)
    (tmp_path / "ov.toml").write_text(OV)
    out = tmp_path / "o"
    assert main(["run", str(tmp_path / "ov.toml"), "--out", str(out), "--no-plots"]) == 1
    (case,) = strict_json((out / "summary.json").read_text())
    assert case["status"] == "failed" and "non-finite" in case["message"]
    assert case["peak_abs_fx_N"] is None and case["non_finite"]["peak_abs_fx_N"] == "inf"


def test_sweep_with_an_overflowing_case_writes_strict_json(tmp_path, monkeypatch):
    from boomdyn.cli import main

    _overflow_after(monkeypatch, 0.3)
    f = tmp_path / "s.toml"
    f.write_text('name = "s"\ntitle = "s"\nhorizon_s = 1.0\n[grid]\nthrust_change = [0.0, 0.1]\n')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--no-plots"]) == 1
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)]
    meta = strict_json((tmp_path / "o" / "sweep.json").read_text())
    assert meta["statuses"]["failed"] == 2
    rows = list(csv.DictReader((tmp_path / "o" / "sweep.csv").open()))
    assert all("overflow" in r["message"] and float(r["t_end_s"]) > 0 for r in rows), rows


def test_modes_json_is_standard_json():
    p = subprocess.run([*CLI, "modes", "--json"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    modes = strict_json(p.stdout)
    assert modes and all(isinstance(m["stable"], bool) for m in modes)


# ------------------------------------------------------------------ class 13: locks, manifest
def test_second_writer_of_a_folder_refused_for_every_command(tmp_path, capsys):
    """While another process holds DIR (a real flock from a separate process), run, study and
    sweep into DIR refuse with one line naming --out and the holder's pid (exit 2), and leave
    the holder's files alone."""
    out = tmp_path / "busy"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from boomdyn.base.io import OutputFolder\n"
            f"with OutputFolder({str(out)!r}, 'test', 'holder'):\n"
            "    print('held', flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        sw = tmp_path / "s.toml"
        sw.write_text('name = "s"\ntitle = "s"\nhorizon_s = 0.2\n[grid]\nthrust_change = [0.0]\n')
        mc = tmp_path / "mc.toml"
        mc.write_text(
            'name = "m"\ntitle = "m"\nhorizon_s = 0.2\nsamples = 2\nseed = 1\nsettle_s = 0.1\n'
            '[[inputs]]\nkey = "case.displacement_m[2]"\ndist = "uniform"\nlow = 0.0\n'
            "high = 0.1\n[limits]\nfz_N = 500.0\n"
        )
        for args in (["run", "fig4"], ["study"], ["sweep", sw], ["montecarlo", mc]):
            rc, err = cli(capsys, *args, "--out", out)
            line = one_line(err)
            assert rc == 2, (args, line)
            assert "--out" in line and "in use by another boomdyn process" in line, line
            assert f"pid {holder.pid}" in line, line
        assert sorted(x.name for x in out.iterdir()) == [".boomdyn.lock", "manifest.json"]
    finally:
        holder.kill()
        holder.wait()


def test_concurrent_runs_never_mix(tmp_path):
    """Two real runs started together into one --out: exactly one writes, the other refuses;
    the folder holds one scenario's files only."""
    out = tmp_path / "o"
    procs = [
        subprocess.Popen(
            [*CLI, "run", s, "--out", str(out), "--no-plots"], stderr=subprocess.PIPE, text=True
        )
        for s in ("fig5b", "fig4")
    ]
    res = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    codes = sorted(rc for rc, _ in res)
    if codes == [0, 0]:  # one finished before the other started: sequential, still no mixture
        pass
    else:
        assert codes == [0, 2], res
    names = {c["case"] for c in strict_json((out / "summary.json").read_text())}
    assert {p.stem for p in out.glob("*.csv")} == names


def test_new_run_removes_what_the_previous_run_owned_and_nothing_else(tmp_path, capsys):
    """run fig5b then run fig4 into the same folder: fig5b's CSVs are gone (its manifest owned
    them), the user's own file stays, summary.json and the CSVs describe one run."""
    out = tmp_path / "o"
    for scen in ("fig5b", "fig4"):
        rc, err = cli(capsys, "run", scen, "--out", out, "--no-plots")
        assert rc == 0, err
        if scen == "fig5b":
            (out / "notes.txt").write_text("mine")
            (out / "up_0.3.csv.bak").write_text("mine too")
    names = {c["case"] for c in strict_json((out / "summary.json").read_text())}
    assert {p.stem for p in out.glob("*.csv")} == names == {"static", "moving", "switching"}
    assert (out / "notes.txt").read_text() == "mine" and (out / "up_0.3.csv.bak").exists()
    m = strict_json((out / "manifest.json").read_text())
    assert m["written_by"] == "boomdyn run" and m["name"] == "fig4"
    assert set(m["files"]) == {f"{n}.csv" for n in names} | {"summary.json", "trim.json"}
    assert "removed 6 file(s)" in err


def test_owned_subfolders_removed_by_their_own_manifests(tmp_path):
    """A study-like folder (sub-folders owned by the top manifest) overwritten by another
    writer: the owned sub-folders' files go, a sub-folder with a user's file in it stays."""
    from boomdyn.base.io import OutputFolder, atomic_write_json

    top = tmp_path / "o"
    with OutputFolder(top, "test", "study") as f:
        for name in ("fig4", "fig5a"):
            with f.subfolder(name):
                atomic_write_json(top / name / "summary.json", [])
        atomic_write_json(top / "findings.json", [])
    (top / "fig5a" / "mine.txt").write_text("keep")
    with OutputFolder(top, "test", "other") as f:
        assert sorted(Path(p).name for p in f.removed) == [
            "findings.json",
            "manifest.json",
            "manifest.json",
            "manifest.json",
            "summary.json",
            "summary.json",
        ]
    assert sorted(x.name for x in top.iterdir()) == ["fig5a", "manifest.json"]
    assert [x.name for x in (top / "fig5a").iterdir()] == ["mine.txt"]


def test_files_claimed_ahead(tmp_path):
    """claim_ahead (one manifest write for a run's files): the names are owned before any is
    created, so a writer killed with one torn and one never begun leaves nothing the next writer
    cannot clean; a writer leaving the folder (an error, a signal) drops the names it never
    wrote, so that a user's file made under such a name later is kept; a user's file of a
    claimed name is claimed only when it is overwritten; unsafe names and the manifest itself
    are never claimed."""
    from boomdyn.base import io
    from boomdyn.base.io import TMP_PREFIX, OutputFolder, atomic_write_text, read_manifest

    out = tmp_path / "o"
    out.mkdir()
    (out / "mine.csv").write_text("mine")
    f = OutputFolder(out, "test", "x").__enter__()
    f.claim_ahead(["a.csv", "b.csv", "c.csv", "mine.csv", "../up.csv", "manifest.json", "."])
    assert read_manifest(str(out))["files"] == ["a.csv", "b.csv", "c.csv"]
    atomic_write_text(out / "a.csv", "a")
    (out / f"{TMP_PREFIX}abcdefghb.csv").write_text("torn")  # b.csv's temporary, cut off
    io._ACTIVE.clear()  # killed outright (no __exit__): the kernel drops its lock
    os.close(f._fd)
    assert read_manifest(str(out))["files"] == ["a.csv", "b.csv", "c.csv"]
    with OutputFolder(out, "test", "y") as f:
        assert sorted(Path(p).name for p in f.removed) == [
            f"{TMP_PREFIX}abcdefghb.csv",
            "a.csv",
            "manifest.json",
        ]
        f.claim_ahead(["mine.csv"])
        assert read_manifest(str(out))["files"] == []
        atomic_write_text(out / "mine.csv", "overwritten")  # claimed as it is written
        assert read_manifest(str(out))["files"] == ["mine.csv"]
    assert sorted(x.name for x in out.iterdir()) == ["manifest.json", "mine.csv"]
    (out / "user.csv").write_text("mine")
    with OutputFolder(out, "test", "z", ahead=["c.csv", "mine.csv", "user.csv"]):
        # claimed in the manifest the folder starts with: the previous writer's mine.csv was
        # removed first, the user's file is not claimed
        assert read_manifest(str(out))["files"] == ["c.csv", "mine.csv"]
        atomic_write_text(out / "c.csv", "c")
    # left with mine.csv never written: no longer claimed
    assert read_manifest(str(out))["files"] == ["c.csv"]
    assert sorted(x.name for x in out.iterdir()) == ["c.csv", "manifest.json", "user.csv"]
    with pytest.raises(KeyboardInterrupt), OutputFolder(out, "test", "w", ahead=["d.csv"]):
        raise KeyboardInterrupt  # a run cut short before its file
    assert read_manifest(str(out))["files"] == []
    (out / "d.csv").write_text("the user's, made after the interrupted run")
    with OutputFolder(out, "test", "v") as f:
        assert [Path(p).name for p in f.removed] == ["manifest.json"]
    assert (out / "d.csv").read_text().startswith("the user's")


def test_files_claimed_ahead_are_what_a_run_writes(tmp_path):
    """scenario_files names exactly the files write_scenario writes, for every built-in scenario
    (still air, turbulence, the tanker's wake) and for one with its figure: a run's manifest
    owns no file it did not write, and claims every file it wrote."""
    from dataclasses import replace

    from boomdyn.analysis.trim import trim
    from boomdyn.sim.system import System
    from boomdyn.study import runner
    from boomdyn.study.scenario import builtin_names, load_scenario

    system = System.build()
    tr = trim(system)
    for name in [*builtin_names(), "fig4 with its figure"]:
        plots = name.endswith("figure")
        sc = load_scenario(name.split()[0])
        sc = replace(sc, horizon=0.05, cases=sc.cases[:1] + sc.cases[-1:])
        out = tmp_path / name.split()[0] / str(plots)
        srun = runner.run_scenario(system, sc, tr)
        runner.write_scenario(srun, out, plots=plots, fmt="svg")
        written = sorted(p.name for p in out.iterdir())
        assert sorted(runner.scenario_files(sc, plots, "svg")) == written, name


def test_stale_temporaries_of_a_killed_writer_are_cleaned(tmp_path, capsys):
    """A writer SIGKILLed in the middle of a file (a real torn temporary and a lock file left
    behind): the next run takes the folder (the kernel dropped the dead writer's lock), removes
    the dead writer's temporaries and files, keeps the user's file, and leaves no dot-file."""
    out = tmp_path / "o"
    writer = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import time; from boomdyn.base.io import OutputFolder, atomic_writer\n"
            f"with OutputFolder({str(out)!r}, 'boomdyn run', 'x'):\n"
            f"    with atomic_writer({str(out / 'case.csv')!r}) as fh:\n"
            "        fh.write('t_s\\n0.0\\n'); fh.flush()\n"
            "        print('torn', flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert writer.stdout.readline().strip() == "torn"
    (out / ".tmp-notmine").write_text("a user's dot-file that only looks like a temporary")
    writer.kill()
    writer.wait()
    left = sorted(x.name for x in out.iterdir())
    assert ".boomdyn.lock" in left and any(
        n.startswith(".tmp-") and n.endswith("case.csv") for n in left
    )
    rc, err = cli(capsys, "run", "fig5b", "--out", out, "--no-plots")
    assert rc == 0, err
    left = sorted(x.name for x in out.iterdir())
    assert [n for n in left if n.startswith(".")] == [".tmp-notmine"], left
    assert "case.csv" not in left


# ------------------------------------------------------------------ class 14: messages name files
def _fsize_limit(nbytes):
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return limit


def test_file_size_limit_names_the_real_file(tmp_path):
    """ulimit -f (RLIMIT_FSIZE) below a CSV's size: one line naming that CSV (not '?', not a
    temporary), exit 1, no torn file and no temporary left."""
    out = tmp_path / "o"
    p = subprocess.run(
        [*CLI, "run", "fig5b", "--out", str(out), "--no-plots"],
        capture_output=True,
        text=True,
        preexec_fn=_fsize_limit(150_000),
    )
    line = p.stderr.strip().splitlines()[-1]
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert line == f"boomdyn: error: {out / 'up_0.3.csv'}: File too large", line
    assert not [x for x in out.iterdir() if x.name.startswith(".")]
    assert not (out / "up_0.3.csv").exists()


def test_disk_full_names_the_real_file(tmp_path):
    """ENOSPC on a real 64 kB tmpfs: the error names the file being written, no temporary is
    left, an earlier version of the file is untouched."""
    from boomdyn.base.io import atomic_writer

    mnt = tmp_path / "full"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)]).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        target = mnt / "summary.json"
        target.write_text("old\n")
        with pytest.raises(OSError) as exc, atomic_writer(target) as fh:
            for _ in range(100):
                fh.write("x" * 4096)
        assert exc.value.filename == str(target) and "No space left" in exc.value.strerror
        assert target.read_text() == "old\n" and sorted(x.name for x in mnt.iterdir()) == [
            "summary.json"
        ]
    finally:
        subprocess.run(["umount", str(mnt)])


def test_directory_blocking_an_output_names_that_output(tmp_path, capsys):
    out = tmp_path / "o"
    (out / "summary.json").mkdir(parents=True)
    rc, err = cli(capsys, "run", "fig5b", "--out", out, "--no-plots")
    line = one_line(err)  # refused before any case runs: nothing of the run is written
    assert rc == 2, err
    assert str(out / "summary.json") in line and "is a directory" in line, line
    assert sorted(x.name for x in out.iterdir()) == ["summary.json"]


# ------------------------------------------------------------------ issue 12: run's progress
def test_run_progress_counts_equal_summary_and_wall_time_in_ms(tmp_path, capsys):
    """fig5a (disconnects) and fig5b (reversals): each progress line's event and reversal counts
    are summary.json's, and the wall time is in milliseconds."""
    for scen, wanted in (("fig5a", "disconnect"), ("fig5b", "reversals")):
        out = tmp_path / scen
        _, err = cli(capsys, "run", scen, "--out", out, "--no-plots")
        summary = {c["case"]: c for c in strict_json((out / "summary.json").read_text())}
        pattern = scen + r"/(\S+): (\w+) \((\d+) events, (\d+) reversals; (\d+) ms\)"
        lines = re.findall(pattern, err)
        assert len(lines) == len(summary) == 3, err
        for name, status, n_ev, n_rev, ms in lines:
            c = summary[name]
            assert (status, int(n_ev), int(n_rev)) == (
                c["status"],
                len(c["events"]),
                len(c["reversals"]),
            )
            assert int(ms) > 0
        assert any(c["status"] == wanted or c.get(wanted) for c in summary.values()), summary


def test_resuming_writer_keeps_its_own_files_only(tmp_path):
    """A campaign (resume=True) continues its own earlier files, still owned and cleaned of stale
    temporaries; a different writer (another campaign, or a run) removes them first."""
    from boomdyn.base.io import OutputFolder, atomic_write_json

    out = tmp_path / "o"
    with OutputFolder(out, "boomdyn montecarlo", "m", resume=True):
        atomic_write_json(out / "campaign.json", {})
    (out / ".tmp-abcdefghcampaign.json").write_text("torn")
    with OutputFolder(out, "boomdyn montecarlo", "m", resume=True) as f:
        assert [Path(p).name for p in f.removed] == [".tmp-abcdefghcampaign.json"]
        assert (out / "campaign.json").exists() and "campaign.json" in f.files
    with OutputFolder(out, "boomdyn montecarlo", "other", resume=True):
        assert not (out / "campaign.json").exists()
