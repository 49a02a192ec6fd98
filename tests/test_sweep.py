"""Parameter sweeps: grid expansion, validation, determinism across worker counts, interrupts."""

import csv
import io
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from boomdyn.study.sweep import SUMMARY_COLUMNS, load_sweep, parse_sweep

GOOD = """name = "t"
title = "test sweep"
horizon_s = 1.0
[base]
velocity_m_s = [0.0, 0.05, 0.0]
[grid]
displacement_z_m = [-0.2, 0.2]
displacement_y_m = [0.0, 0.3]
"""


def _cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "boomdyn.cli", *args], capture_output=True, text=True, cwd=cwd
    )


def test_grid_expansion_last_axis_fastest_and_base_kept():
    sw = parse_sweep(__import__("tomllib").loads(GOOD), "<t>")
    d = [c.displacement for c in sw.scenario.cases]
    assert d == [(0.0, 0.0, -0.2), (0.0, 0.3, -0.2), (0.0, 0.0, 0.2), (0.0, 0.3, 0.2)]
    assert all(c.velocity == (0.0, 0.05, 0.0) for c in sw.scenario.cases)
    assert [sw.grid_values(k) for k in range(4)] == [
        (-0.2, 0.0),
        (-0.2, 0.3),
        (0.2, 0.0),
        (0.2, 0.3),
    ]


def test_rows_match_direct_runs_and_workers_do_not_change_bytes(tmp_path):
    """One worker and two workers write byte-identical sweep.csv; each row equals the summary of
    the same case run directly (the grid is what it says)."""
    from boomdyn.analysis.trim import trim
    from boomdyn.sim.system import System
    from boomdyn.study.batch import summary_row
    from boomdyn.study.runner import run_case

    f = tmp_path / "s.toml"
    f.write_text(GOOD)
    for out, w in (("w1", "1"), ("w2", "2")):
        p = _cli("sweep", str(f), "--out", str(tmp_path / out), "--workers", w, cwd=tmp_path)
        assert p.returncode == 0, p.stderr
    a, b = ((tmp_path / o / "sweep.csv").read_bytes() for o in ("w1", "w2"))
    assert a == b
    png = [(tmp_path / o / "sweep.png").read_bytes() for o in ("w1", "w2")]
    assert png[0] == png[1] and png[0][:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader(io.StringIO(a.decode())))
    assert [r["case"] for r in rows] == ["case_0", "case_1", "case_2", "case_3"]
    sw = load_sweep(f)
    system = System.build()
    tr = trim(system)
    for k in (0, 3):
        direct = summary_row(
            run_case(system, tr, sw.scenario, sw.scenario.cases[k]).result, float(tr.q[1])
        )
        for c in SUMMARY_COLUMNS:
            want = direct[c]
            assert rows[k][c] == (repr(want) if isinstance(want, float) else str(want)), c
    meta = json.loads((tmp_path / "w1" / "sweep.json").read_text())
    assert meta["finished"] == meta["cases"] == 4 and meta["note"] == "complete"


def test_lateral_load_grows_with_displacement(tmp_path):
    """The paper's Fig. 5a finding over a finer grid: peak |fy| grows with the lateral offset."""
    f = tmp_path / "lat.toml"
    f.write_text(
        'name = "lat"\ntitle = "lateral"\nhorizon_s = 3.0\n[grid]\n'
        "displacement_y_m = [0.1, 0.2, 0.4, 0.6, 0.8]\n"
    )
    p = _cli("sweep", str(f), "--out", str(tmp_path / "o"), "--workers", "2", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader((tmp_path / "o" / "sweep.csv").open()))
    fy = np.array([float(r["peak_abs_fy_N"]) for r in rows])
    assert np.all(np.diff(fy) > 0), fy


BAD = [  # (id, text, words in the one-line message)
    (
        "unknown_axis",
        GOOD.replace("displacement_y_m", "displacment_y_m"),
        "grid.displacment_y_m: unknown key (did you mean 'displacement_y_m'?)",
    ),
    ("out_of_range", GOOD.replace("[-0.2, 0.2]", "[-0.2, 30.0]"), "grid.displacement_z_m[1]"),
    ("wrong_type", GOOD.replace("[-0.2, 0.2]", '[-0.2, "0.2"]'), "grid.displacement_z_m[1]"),
    ("nan", GOOD.replace("[-0.2, 0.2]", "[-0.2, nan]"), "grid.displacement_z_m[1]"),
    ("empty_axis", GOOD.replace("[-0.2, 0.2]", "[]"), "grid.displacement_z_m"),
    ("not_a_list", GOOD.replace("[-0.2, 0.2]", "0.2"), "grid.displacement_z_m"),
    ("repeated", GOOD.replace("[-0.2, 0.2]", "[0.2, 0.2]"), "repeats a value"),
    ("bad_mode", GOOD + 'eb_mode = ["static", "sliding"]\n', "grid.eb_mode[1]"),
    (
        "base_unknown",
        GOOD.replace("[base]\n", "[base]\nalass = true\n"),
        "base.alass: unknown key (did you mean 'alas'?)",
    ),
    ("base_name", GOOD.replace("[base]\n", '[base]\nname = "x"\n'), "base.name"),
    ("no_grid", GOOD.split("[grid]")[0], "grid: missing required value"),
    (
        "too_many",
        GOOD
        + "thrust_change = "
        + str([round(-0.5 + i / 100, 2) for i in range(100)])
        + "\nboom_elevator_deg = "
        + str([float(i) for i in range(-20, 20)])
        + "\nboom_rudder_deg = "
        + str([float(i) for i in range(-20, 20)])
        + "\n",
        "640000 cases; at most 100000",
    ),
    ("grid_unknown_key", GOOD + "workers = 2\n", "grid.workers"),
    ("top_unknown_key", "colour = 1\n" + GOOD, "colour: unknown key"),
    ("grid_typo", GOOD.replace("[grid]", "[gird]"), "gird: unknown key (did you mean 'grid'?)"),
    ("horizon", GOOD.replace("horizon_s = 1.0", "horizon_s = -1.0"), "horizon_s"),
]


@pytest.mark.parametrize("name,text,words", BAD, ids=[b[0] for b in BAD])
def test_bad_sweep_files_rejected(tmp_path, name, text, words):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    p = _cli("sweep", str(f), "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and str(f) in lines[0], p.stderr
    assert not (tmp_path / "o").exists()


def test_sigterm_keeps_finished_rows(tmp_path):
    """SIGTERM mid-sweep: sweep.csv holds the finished cases as whole rows, sweep.json says
    it was interrupted, no temporary file is left."""
    f = tmp_path / "long.toml"
    f.write_text(
        'name = "long"\ntitle = "long"\nhorizon_s = 20.0\n[base]\nalas = true\n'
        "[grid]\ndisplacement_z_m = " + str([round(0.01 * i, 2) for i in range(1, 61)]) + "\n"
    )
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "boomdyn.cli", "sweep", str(f), "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    t0 = time.monotonic()
    for line in proc.stderr:  # progress lines every 3 cases
        if "6/60" in line or time.monotonic() - t0 > 120:
            break
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["note"].startswith("interrupted") and 6 <= meta["finished"] < 60
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == meta["finished"]
    assert all(r["message"] and r["status"] == "completed" for r in rows)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
