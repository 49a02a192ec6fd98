"""The batch runner under faults and hostile input (issue 24): a parent killed with SIGKILL
(no worker left, no lock held, the same command continues or keeps every finished row), the
output-sample bound on every way a campaign runs, torn and foreign part files, partial parameter
files, broken run manifests, huge choice weights, grammar, progress without a terminal and the
Dask port warning. Each test failed on the code before its fix."""

import fcntl
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
from cliutil import cli as run_main
from cliutil import one_line

CLI = [sys.executable, "-m", "boomdyn.cli"]
GONE_S = 10.0  #: a killed parent's workers must be gone within this [s] (the issue's bound)

# cases of a fraction of a second each: a kill after the first rows lands mid-run
SWEEP = """name = "k"
title = "parent kill"
horizon_s = 20.0
[grid]
displacement_z_m = [-0.3, -0.2, -0.1, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
"""
CAMPAIGN = """name = "b"
title = "batch faults"
horizon_s = {horizon}
samples = {samples}
seed = {seed}
[[inputs]]
key = "case.displacement_m[2]"
dist = "uniform"
low = -0.2
high = 0.3
"""


def campaign(horizon=1.0, samples=4, seed=7, extra=""):
    return CAMPAIGN.format(horizon=horizon, samples=samples, seed=seed) + extra


def descendants(pid: int) -> list:
    """Every process below ``pid`` (children, their children, ...), from /proc."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{p}/task")
        except OSError:
            continue
        for t in tasks:
            try:
                kids = [int(x) for x in Path(f"/proc/{p}/task/{t}/children").read_text().split()]
            except OSError:
                kids = []
            out += kids
            todo += kids
    return out


def alive(pid: int) -> bool:
    """``pid`` runs (a zombie waiting for a reaper does not: it holds nothing)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def lock_fds(pid: int) -> list:
    """The descriptors of ``pid`` open on a boomdyn folder lock."""
    found = []
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return found
    for fd in fds:
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.endswith(".boomdyn.lock"):
            found.append(target)
    return found


def wait_for(cond, timeout, what):
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.05)


def kill_tree(proc, kids):
    """Test clean-up only: whatever the code under test left running."""
    for k in kids:
        if alive(k):
            os.kill(k, signal.SIGKILL)
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=10)


def assert_lock_free(folder: Path):
    lock = folder / ".boomdyn.lock"
    if not lock.exists():
        return
    fd = os.open(lock, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # raises if anyone still holds it
        fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


# ------------------------------------------------------------------ defect 1: kill -9 of a parent
def test_montecarlo_parent_kill9_leaves_no_worker_and_the_same_command_continues(tmp_path):
    """kill -9 of ``montecarlo --workers 2`` mid-campaign: its workers never held the folder's
    lock, they are gone within 10 s, the lock is free and the same command finishes the
    campaign, running only the samples that were not finished."""
    f = tmp_path / "c.toml"
    f.write_text(campaign(horizon=10.0, samples=40))
    out = tmp_path / "o"
    cmd = [*CLI, "montecarlo", str(f), "--workers", "2", "--batch-size", "1"]
    cmd += ["--out", str(out), "--no-plots"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    kids = []
    try:
        wait_for(lambda: len(list((out / "parts").glob("part-*"))) >= 3, 120, "three parts")
        kids = descendants(proc.pid)
        assert len(kids) >= 2 and proc.poll() is None, (kids, proc.poll())
        held = {k: lock_fds(k) for k in kids}
        assert not any(held.values()), f"workers hold the folder's lock: {held}"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        wait_for(lambda: not any(alive(k) for k in kids), GONE_S, "the workers to die")
    finally:
        kill_tree(proc, kids)
    kept = len(list((out / "parts").glob("part-*.parquet")))
    assert 3 <= kept < 40
    assert_lock_free(out)
    assert_lock_free(out / "parts")
    p = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr and "in use by another" not in p.stderr
    m = re.search(r"(\d+) samples? run in [\d.]+ s, (\d+) finished by an earlier run", p.stderr)
    assert m and int(m.group(1)) + int(m.group(2)) == 40 and int(m.group(2)) >= kept, p.stderr
    import pyarrow.parquet as pq

    table = pq.read_table(out / "cases.parquet")
    assert table.column("sample").to_pylist() == list(range(40))
    parts = sum(pq.read_table(x).num_rows for x in (out / "parts").glob("part-*.parquet"))
    assert parts == 40  # no sample finished before the kill was run again


@pytest.fixture(scope="module")
def sweep_ref(tmp_path_factory):
    """The sweep file and its undisturbed serial sweep.csv."""
    d = tmp_path_factory.mktemp("sweep")
    f = d / "k.toml"
    f.write_text(SWEEP)
    p = subprocess.run(
        [*CLI, "sweep", str(f), "--out", str(d / "ref"), "--no-plots"],
        cwd=d,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    return f, (d / "ref" / "sweep.csv").read_bytes()


@pytest.mark.parametrize("workers", [2, 1])
def test_sweep_parent_kill9_keeps_every_finished_row_and_the_rerun_reuses_them(
    tmp_path, sweep_ref, workers
):
    """kill -9 of ``sweep`` after some rows: no worker is left within 10 s, every row reported
    done is on disk (the rows journal), and the same command reuses them, runs the rest and
    writes the sweep.csv of an undisturbed run, byte for byte."""
    f, ref = sweep_ref
    out = tmp_path / "o"
    cmd = [*CLI, "sweep", str(f), "--out", str(out), "--workers", str(workers), "--no-plots"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    kids, reported = [], 0
    try:
        t0 = time.monotonic()
        for line in proc.stderr:
            m = re.match(r"\s+(\d+)/12 cases", line)
            if m:
                reported = int(m.group(1))
            if reported >= 3 or time.monotonic() - t0 > 120:
                break
        assert 3 <= reported < 12 and proc.poll() is None, reported
        kids = descendants(proc.pid)
        assert len(kids) == (workers if workers > 1 else 0), kids
        assert not any(lock_fds(k) for k in kids)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        wait_for(lambda: not any(alive(k) for k in kids), GONE_S, "the workers to die")
    finally:
        kill_tree(proc, kids)
    lines = (out / "sweep.rows.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["journal"] == "boomdyn sweep rows"
    assert len(lines) - 1 >= reported  # every row reported before the kill is kept
    assert_lock_free(out)
    p = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    m = re.search(r"resuming: (\d+) of 12 cases kept", p.stderr)
    assert m and int(m.group(1)) >= reported, p.stderr
    assert (out / "sweep.csv").read_bytes() == ref
    assert not (out / "sweep.rows.jsonl").exists()  # complete: sweep.csv holds every row


def _summary(k: float) -> dict:
    from boomdyn.study.sweep import SUMMARY_COLUMNS

    row = {c: k + 0.5 for c in SUMMARY_COLUMNS}
    row.update(status="completed", switches=1, rhs_calls=10, message="reached t = 1 s")
    row["peak_abs_fx_N"] = float("inf")  # non-finite values survive the journal
    return row


def test_rows_journal_skips_a_torn_line_lost_rows_and_another_sweeps_file(tmp_path):
    import tomllib

    from boomdyn.study.sweep import RowJournal, parse_sweep, read_journal

    sw = parse_sweep(tomllib.loads(SWEEP), str(tmp_path / "k.toml"))
    path = tmp_path / "sweep.rows.jsonl"
    j = RowJournal(path, sw, "d1", {0: _summary(0)})
    j.append(3, _summary(3))
    j.append(5, {**_summary(5), "status": "lost"})
    j.close()
    with open(path, "ab") as fh:  # a kill in the middle of a write
        fh.write(b'{"case": 4, "name": "case_04", "row": {"status": "comp')
    rows, why = read_journal(path, sw, "d1")
    assert why == "" and sorted(rows) == [0, 3]  # the lost row runs again; the torn one too
    assert rows[3]["peak_abs_fx_N"] == float("inf") and rows[3]["rhs_calls"] == 10
    rows, why = read_journal(path, sw, "another digest")
    assert rows == {} and "another sweep" in why
    path.write_text("[]\n")
    assert read_journal(path, sw, "d1")[0] == {}
    # reopening for a resume rewrites the file: header and the kept rows, no torn tail
    RowJournal(path, sw, "d1", {3: _summary(3)}).close()
    assert sorted(read_journal(path, sw, "d1")[0]) == [3]
    assert path.read_text().endswith("\n") and len(path.read_text().splitlines()) == 2


# ------------------------------------------------------------------ defect 4: sample bound
@pytest.mark.parametrize(
    "horizon,dt,args,keys",
    [
        (3600.0, 0.0002, [], "horizon_s, output_dt_s"),
        (3000.0, 0.002, ["--workers", "2"], "horizon_s, output_dt_s, --workers"),
        (3000.0, 0.002, ["--scheduler", "local"], "horizon_s, output_dt_s, --workers"),
        (3000.0, 0.002, ["--scheduler", "local", "--workers", "3"], "--workers"),
        (3600.0, 0.0002, ["--scheduler", "tcp://127.0.0.1:1"], "horizon_s, output_dt_s"),
    ],
    ids=["per_run_18M", "workers_2x1.5M", "local_cluster_2x1.5M", "local_3x", "cluster_per_run"],
)
def test_campaign_sample_bomb_refused_up_front(tmp_path, capsys, horizon, dt, args, keys):
    """Every way of running a campaign applies the output-sample bound of ``boomdyn run``
    before anything starts: one line naming the file, the keys and the limit, exit 2, nothing
    written (no MemoryError, no cluster started)."""
    f = tmp_path / "bomb.toml"
    f.write_text(campaign(horizon=horizon).replace("samples =", f"output_dt_s = {dt}\nsamples ="))
    out = tmp_path / "o"
    rc, err = run_main(capsys, "montecarlo", f, "--out", out, *args)
    line = one_line(err)
    assert rc == 2 and str(f) in line and keys in line and "2000000" in line, line
    assert not out.exists()


def test_cluster_worker_threads_count_against_the_bound():
    from boomdyn.base.errors import ConfigError
    from boomdyn.study.campaign import parse_campaign
    from boomdyn.study.montecarlo import check_cluster_memory

    class Client:
        def nthreads(self):
            return {"tcp://a:1": 1, "tcp://b:1": 4}

    import tomllib

    c = parse_campaign(tomllib.loads(campaign(horizon=1000.0)), "c.toml")  # 50001 per run
    check_cluster_memory(c, Client(), "tcp://s:1")  # 4 x 50001: fine
    c = parse_campaign(
        tomllib.loads(
            campaign(horizon=3000.0).replace("samples =", "output_dt_s = 0.005\nsamples =")
        ),
        "c.toml",
    )
    with pytest.raises(ConfigError, match=r"c.toml: horizon_s, output_dt_s, --scheduler: .*4"):
        check_cluster_memory(c, Client(), "tcp://s:1")  # 4 x 600001


# ------------------------------------------------------------------ defect 6: bad part files
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A finished campaign (the reference) and a finished run of another campaign."""
    import pyarrow.parquet as pq

    d = tmp_path_factory.mktemp("parts")
    for name, seed in (("a", 7), ("other", 8)):
        (d / f"{name}.toml").write_text(campaign(seed=seed, samples=5))
        p = subprocess.run(
            [*CLI, "montecarlo", f"{name}.toml", "--out", name, "--no-plots", "--batch-size", "1"],
            cwd=d,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert p.returncode == 0, p.stderr
    return d, pq.read_table(d / "a" / "cases.parquet")


def test_torn_empty_and_foreign_part_files_are_named_set_aside_and_rerun(tmp_path, runs):
    """Resume with a truncated, an empty, a damaged (same size), another campaign's, a
    metadata-less and a wrongly named part file in parts/ (and a part removed): each is named
    in one stderr line and renamed NAME.rejected (not deleted), their samples run again, and
    cases.parquet equals the undisturbed run's; no traceback, exit 0."""
    import shutil

    import pyarrow.parquet as pq

    d, ref = runs
    out = tmp_path / "a"
    shutil.copytree(d / "a", out)
    parts = out / "parts"
    names = sorted(p.name for p in parts.glob("part-*.parquet"))
    assert len(names) == 5
    torn = parts / names[1]
    torn.write_bytes(torn.read_bytes()[:200])  # cut mid-file
    (parts / names[2]).write_bytes(b"")  # empty
    (parts / names[3]).unlink()  # missing: simply run again
    foreign = sorted((d / "other" / "parts").glob("part-*.parquet"))[0]
    shutil.copy(foreign, parts / "part-007-000000.parquet")  # another campaign's samples
    plain = pq.read_table(parts / names[0]).replace_schema_metadata(None)
    pq.write_table(plain, parts / "part-008-000000.parquet")  # no campaign digest
    shutil.copy(parts / names[0], parts / "part-x.parquet")  # not a part file name
    damaged = bytearray((parts / names[4]).read_bytes())  # damaged, same size
    damaged[50:150] = bytes(x ^ 0x5A for x in damaged[50:150])
    (parts / names[4]).write_bytes(bytes(damaged))
    bad = [names[1], names[2], names[4], "part-007-000000.parquet", "part-008-000000.parquet"]
    bad.append("part-x.parquet")
    p = subprocess.run(
        [*CLI, "montecarlo", str(d / "a.toml"), "--out", str(out), "--no-plots"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    for name in bad:
        said = [ln for ln in p.stderr.splitlines() if f"{name}:" in ln]
        assert len(said) == 1 and "set aside" in said[0], (name, p.stderr)
        assert (parts / f"{name}.rejected").exists() and not (parts / name).exists()
    assert "another campaign" in p.stderr and "unreadable" in p.stderr
    assert pq.read_table(out / "cases.parquet").equals(ref)
    assert re.search(r"4 samples run in .*1 finished by an earlier run", p.stderr), p.stderr


# ------------------------------------------------------------------ defect 10: partial --config
def test_montecarlo_and_sweep_accept_a_partial_parameter_file(tmp_path, capsys):
    """A parameter file with one key (what trim --config accepts): omitted tables keep their
    defaults in montecarlo as in sweep; a bad value in it is still one line naming it."""
    cfg = tmp_path / "p.toml"
    cfg.write_text("[friction]\nF0_N = 1600.0\n")
    f = tmp_path / "c.toml"
    f.write_text(campaign(samples=2))
    rc, err = run_main(
        capsys, "montecarlo", f, "--config", cfg, "--out", tmp_path / "m", "--no-plots"
    )
    assert rc == 0 and "missing required value" not in err, err
    s = tmp_path / "s.toml"
    s.write_text('name = "s"\ntitle = "s"\nhorizon_s = 0.5\n[grid]\nthrust_change = [0.0]\n')
    rc, err = run_main(capsys, "sweep", s, "--config", cfg, "--out", tmp_path / "s", "--no-plots")
    assert rc == 0, err
    cfg.write_text("[friction]\nF0_N = -5.0\n")
    rc, err = run_main(capsys, "montecarlo", f, "--config", cfg, "--out", tmp_path / "m2")
    line = one_line(err)
    assert rc == 2 and str(cfg) in line and "F0_N" in line, line
    assert not (tmp_path / "m2").exists()


# ------------------------------------------------------------------ defect 11
@pytest.mark.parametrize(
    "text", ["[]", "null", '"x"', "5", "[1, 2", "[" * 100_000 + "]" * 100_000, "fifo"]
)
def test_a_campaign_json_that_is_no_run_manifest_is_one_line(tmp_path, capsys, text):
    f = tmp_path / "c.toml"
    f.write_text(campaign(samples=2))
    out = tmp_path / "o"
    out.mkdir()
    if text == "fifo":  # a read would block for ever
        os.mkfifo(out / "campaign.json")
    else:
        (out / "campaign.json").write_text(text)
    rc, err = run_main(capsys, "montecarlo", f, "--out", out)
    line = one_line(err)
    assert rc == 2 and "campaign.json" in line, line
    assert sorted(p.name for p in out.iterdir()) == ["campaign.json"]  # nothing written


def test_huge_choice_weights_do_not_overflow():
    import tomllib

    from boomdyn.base.errors import ConfigError
    from boomdyn.study.campaign import parse_campaign, sample_values

    def camp(weights):
        extra = (
            '[[inputs]]\nkey = "case.eb_mode"\ndist = "choice"\n'
            f'values = ["static", "moving"]\nweights = {weights}\n'
        )
        return parse_campaign(tomllib.loads(campaign(samples=400, extra=extra)), "c.toml")

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning fails the test
        vals = [v["case.eb_mode"] for v in sample_values(camp("[1e308, 1e308]"), range(400))]
        assert 150 < vals.count("static") < 250, vals.count("static")
        vals = [v["case.eb_mode"] for v in sample_values(camp("[1e308, 0.0]"), range(50))]
        assert set(vals) == {"static"}
        vals = [v["case.eb_mode"] for v in sample_values(camp("[5e-324, 5e-324]"), range(50))]
        assert set(vals) == {"static", "moving"}
    with pytest.raises(ConfigError, match="weights"):
        camp("[0.0, 0.0]")


SINGULAR = re.compile(r"(?<![\d.])1 (cases|samples|arms|runs|workers)\b")  # not "1.1 samples/s"


def test_one_case_and_one_sample_are_singular(tmp_path):
    s = tmp_path / "s.toml"
    s.write_text('name = "s"\ntitle = "s"\nhorizon_s = 0.5\n[grid]\nthrust_change = [0.0]\n')
    p = subprocess.run(
        [*CLI, "sweep", str(s), "--out", "s", "--no-plots"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0 and "1 case" in p.stderr, p.stderr
    assert not SINGULAR.search(p.stderr), p.stderr
    f = tmp_path / "c.toml"
    f.write_text(campaign(samples=1))
    p = subprocess.run(
        [*CLI, "montecarlo", str(f), "--out", "m", "--no-plots"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0 and "1 sample" in p.stderr, p.stderr
    assert not SINGULAR.search(p.stderr), p.stderr
    assert not SINGULAR.search((tmp_path / "m" / "report.md").read_text())


# ------------------------------------------------------------------ newcomer items
def test_plain_progress_at_a_bounded_rate_and_resumed_samples_said(capsys):
    from boomdyn.study.montecarlo import PlainProgress

    now = [0.0]
    bar = PlainProgress(60, period=10.0, clock=lambda: now[0])
    bar.resume(50)
    for _ in range(10):  # a sample every 3 s: 30 s in all
        now[0] += 3.0
        bar.update(1)
    bar.close()
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0].startswith("montecarlo: resuming: 50 of 60 samples")
    progress = lines[1:]
    assert 2 <= len(progress) <= 30 / 10 + 1, lines  # at most one per 10 s, plus the end
    assert progress[-1].startswith("montecarlo: 60 of 60 samples (100 %)")
    assert "10 run now" in progress[-1] and "50 resumed" in progress[-1]


def test_progress_without_a_terminal_and_no_dask_port_warning(tmp_path):
    """stderr a pipe (CI, nohup): plain progress lines; ``--scheduler local`` with port 8787
    taken prints no Dask warning."""
    taken = socket.socket()
    try:
        taken.bind(("", 8787))
        taken.listen()
    except OSError:
        pass  # taken already: the same condition
    try:
        f = tmp_path / "c.toml"
        f.write_text(campaign(samples=3))
        p = subprocess.run(
            [*CLI, "montecarlo", str(f), "--out", "o", "--no-plots", "--scheduler", "local"],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=600,
        )
    finally:
        taken.close()
    assert p.returncode == 0, p.stderr
    assert "montecarlo: 3 of 3 samples (100 %)" in p.stderr, p.stderr
    assert "Warning" not in p.stderr and "8787" not in p.stderr, p.stderr
