"""Monte Carlo campaigns: exact intervals, the sampler, hostile files, one table whatever the
engine (1 or 2 local processes, a real Dask LocalCluster), SIGTERM and resume, a killed worker."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from boomdyn.study.campaign import load_campaign, parse_campaign, sample_seed, sample_values
from boomdyn.study.mcstats import clopper_pearson, paired_binary

# horizon long enough that a sample (two arms) takes a fraction of a second: the interrupt and
# the kill land mid-campaign; short enough that the whole file stays well under a minute
CAMPAIGN = """name = "t"
title = "test campaign"
horizon_s = 6.0
samples = 8
seed = 7
settle_s = 1.0
[paired]
key = "case.alas"
[[inputs]]
key = "case.displacement_m[2]"
dist = "uniform"
low = -0.2
high = 0.3
[[inputs]]
key = "case.velocity_m_s[1]"
dist = "normal"
mean = 0.1
std = 0.02
[[inputs]]
key = "params.friction.F0_N"
dist = "truncnormal"
mean = 1400.0
std = 100.0
low = 1200.0
high = 1700.0
[[inputs]]
key = "scale.receiver_aero.Cmq"
dist = "choice"
values = [0.9, 1.0, 1.1]
[[inputs]]
key = "alas.load_scale_N"
dist = "uniform"
low = 800.0
high = 1200.0
[limits]
fz_N = 500.0
late_fz_N = 100.0
"""


def _cli(*args, cwd, **kw):
    return subprocess.run(
        [sys.executable, "-m", "boomdyn.cli", "montecarlo", *args, "--no-plots"],
        capture_output=True,
        text=True,
        cwd=cwd,
        **kw,
    )


def _table(d):
    import pyarrow.parquet as pq

    return pq.read_table(d / "cases.parquet")


def _part_rows(d):
    import pyarrow.parquet as pq

    return sum(pq.read_table(p).num_rows for p in (d / "parts").glob("part-*.parquet"))


@pytest.fixture(scope="module")
def camp(tmp_path_factory):
    """The campaign file and its uninterrupted one-worker run (the reference table)."""
    d = tmp_path_factory.mktemp("mc")
    f = d / "t.toml"
    f.write_text(CAMPAIGN)
    p = _cli(str(f), "--workers", "1", "--out", str(d / "w1"), cwd=d)
    assert p.returncode == 0, p.stderr
    return d, f, _table(d / "w1")


# ------------------------------------------------------------------ intervals
def _cp_by_root(k, n, a=0.05):
    """Clopper-Pearson from its definition, independently of the beta quantiles: the p at which
    P(X >= k) = a/2 (lower) and P(X <= k) = a/2 (upper), by root finding on binomial sums."""
    from scipy.optimize import brentq

    def tail_ge(p):
        return sum(math.comb(n, i) * p**i * (1 - p) ** (n - i) for i in range(k, n + 1))

    def tail_le(p):
        return sum(math.comb(n, i) * p**i * (1 - p) ** (n - i) for i in range(0, k + 1))

    lo = 0.0 if k == 0 else brentq(lambda p: tail_ge(p) - a / 2, 1e-15, 1 - 1e-15, xtol=1e-14)
    hi = 1.0 if k == n else brentq(lambda p: tail_le(p) - a / 2, 1e-15, 1 - 1e-15, xtol=1e-14)
    return lo, hi


@pytest.mark.parametrize("k,n", [(0, 10), (3, 10), (10, 10), (1, 50), (17, 40), (199, 200)])
def test_clopper_pearson_matches_its_definition(k, n):
    lo, hi = clopper_pearson(k, n)
    rlo, rhi = _cp_by_root(k, n)
    assert lo == pytest.approx(rlo, abs=1e-10) and hi == pytest.approx(rhi, abs=1e-10)
    if k == 0:  # closed form: 1 - (a/2)^(1/n)
        assert hi == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-12)
    if k == n:
        assert lo == pytest.approx(0.025 ** (1 / n), rel=1e-12)


def test_clopper_pearson_covers_at_least_95_percent():
    """Synthetic Bernoulli trials over many seeds: the interval holds the true p in >= 95 % of
    them (3 standard errors of the simulation allowed below 0.95), and the exact coverage (sum of
    the binomial pmf over the k whose interval holds p) is >= 0.95 -- but the interval is not
    vacuous: coverage stays below 0.999 at p = 0.5, n = 200."""
    from scipy.stats import binom

    reps = 4000
    se = math.sqrt(0.95 * 0.05 / reps)
    for n in (20, 100):
        ci = np.array([clopper_pearson(k, n) for k in range(n + 1)])
        for p in (0.01, 0.05, 0.2, 0.5, 0.9):
            covers = (ci[:, 0] <= p) & (p <= ci[:, 1])
            exact = float(np.sum(binom.pmf(np.arange(n + 1), n, p)[covers]))
            assert exact >= 0.95 - 1e-12, (n, p, exact)
            k = np.random.default_rng(int(p * 1000) + n).binomial(n, p, size=reps)
            assert covers[k].mean() >= 0.95 - 3 * se, (n, p)
    ci = np.array([clopper_pearson(k, 200) for k in range(201)])
    covers = (ci[:, 0] <= 0.5) & (0.5 <= ci[:, 1])
    assert float(np.sum(binom.pmf(np.arange(201), 200, 0.5)[covers])) < 0.999


def test_paired_binary_counts_discordant_pairs_and_exact_mcnemar():
    a = np.array([1, 1, 1, 1, 1, 0, 0, 0, 1, 0], dtype=bool)
    b = np.array([0, 0, 0, 0, 1, 0, 0, 1, 1, 0], dtype=bool)
    r = paired_binary(a, b)
    assert r["discordant"] == dict(only_from=4, only_to=1)
    assert r["difference"] == pytest.approx((1 - 4) / 10)
    # exact McNemar: two-sided binomial(5, 1/2) at 1 success = 2 * (1 + 5) / 32
    assert r["mcnemar_exact_p"] == pytest.approx(2 * 6 / 32)
    lo, hi = r["ci95"]
    assert -1 <= lo < r["difference"] < hi <= 1


def test_paired_binary_interval_covers_the_true_difference():
    """Correlated pairs (arm 1 removes most of arm 0's events, adds a few): the interval holds
    the true difference of the rates in >= 95 % of 800 synthetic campaigns."""
    rng = np.random.default_rng(3)
    p_only0, p_only1, p_both = 0.12, 0.03, 0.05
    truth = p_only1 - p_only0
    hits = 0
    for _ in range(800):
        u = rng.random(150)
        a = u < p_only0 + p_both
        b = (u >= p_only0) & (u < p_only0 + p_both + p_only1)
        lo, hi = paired_binary(a, b)["ci95"]
        hits += lo <= truth <= hi
    assert hits / 800 >= 0.95


# ------------------------------------------------------------------ sampler
def _campaign(extra="", **kw):
    import tomllib

    text = CAMPAIGN.replace("seed = 7\n", f"seed = 7\n{extra}\n", 1)
    d = tomllib.loads(text)
    d.update(kw)
    return parse_campaign(d, "<t>", "x")


def test_sample_seeds_are_seedsequence_spawn():
    c = _campaign()
    kids = np.random.SeedSequence(c.seed).spawn(c.samples)
    for i in range(c.samples):
        assert np.array_equal(sample_seed(c, i).generate_state(4), kids[i].generate_state(4))


@pytest.mark.parametrize("design", ["random", "sobol", "lhs"])
def test_values_depend_on_the_sample_only(design):
    c = _campaign(design=design)
    all_ = sample_values(c, range(c.samples))
    assert sample_values(c, [5, 2]) == [all_[5], all_[2]]  # not on order or batch
    if design != "lhs":  # prefix-stable: the first 8 of 32 are the same 8
        assert sample_values(c.with_samples(32), range(8)) == all_
    for row in all_:
        assert -0.2 <= row["case.displacement_m[2]"] <= 0.3
        assert 1200.0 <= row["params.friction.F0_N"] <= 1700.0
        assert row["scale.receiver_aero.Cmq"] in (0.9, 1.0, 1.1)


def test_distributions_follow_their_laws():
    """2000 random-design samples: each input passes a Kolmogorov-Smirnov test against its own
    law (scipy.stats), and a Latin hypercube puts exactly one point in each of n strata."""
    from scipy import stats

    c = _campaign(samples=2000)
    rows = sample_values(c, range(2000))
    col = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    laws = {
        "case.displacement_m[2]": stats.uniform(-0.2, 0.5).cdf,
        "case.velocity_m_s[1]": stats.norm(0.1, 0.02).cdf,
        "params.friction.F0_N": stats.truncnorm(-2.0, 3.0, loc=1400.0, scale=100.0).cdf,
    }
    for k, cdf in laws.items():
        assert stats.kstest(col[k], cdf).pvalue > 1e-3, k
    counts = np.array([np.sum(col["scale.receiver_aero.Cmq"] == v) for v in (0.9, 1.0, 1.1)])
    assert stats.chisquare(counts).pvalue > 1e-3
    lhs = _campaign(design="lhs", samples=50)
    x = np.array([r["case.displacement_m[2]"] for r in sample_values(lhs, range(50))])
    strata = np.floor((x + 0.2) / 0.5 * 50).astype(int)
    assert sorted(strata) == list(range(50))


def test_builtin_campaign_loads_and_is_listed():
    c = load_campaign("alas_validation")
    assert c.pair is not None and c.pair[1] == (False, True)
    assert any(lim.load == "fz" for lim in c.limits)
    # issue 17: the paper's ALAS case in moderate turbulence, a frozen field of its own per sample
    assert c.base["turbulence"] == "moderate"
    assert any(i.target.path == ("turbulence_seed",) and i.dist == "seed" for i in c.inputs)
    flown = load_campaign("alas_validation_flown")  # the same samples, the receiver flown
    assert flown.base == dict(c.base, receiver_control="station_keeping")
    assert flown.inputs == c.inputs and flown.pair == c.pair and flown.seed == c.seed
    from boomdyn.cli import main

    assert main(["campaigns"]) == 0


# ------------------------------------------------------------------ hostile files
HOSTILE = [
    ("samples = 8", "samples = 2000000", "samples"),
    ("samples = 8", "samples = 0", "samples"),
    ("seed = 7", "seed = -1", "seed"),
    ('dist = "uniform"\nlow = -0.2', 'dist = "uniform"\nlow = 0.5', "inputs[0].high"),
    ('dist = "normal"', 'dist = "gaussian"', "inputs[1].dist"),
    ('key = "case.displacement_m[2]"', 'key = "case.displacement_m[7]"', "inputs[0].key"),
    ('key = "case.displacement_m[2]"', 'key = "case.displacment_m[2]"', "inputs[0].key"),
    ('key = "params.friction.F0_N"', 'key = "params.friction.F9_N"', "inputs[2]"),
    ("std = 0.02", "std = 0.0", "inputs[1].std"),
    ("std = 0.02", "std = 1.0", "inputs[1]"),  # mean +- 8.3 std leaves |v| <= 3 m/s
    ("low = 1200.0", "low = -500.0\nmean2 = 1", "inputs[2]."),
    ("values = [0.9, 1.0, 1.1]", 'values = [0.9, "a"]', "inputs[3].values"),
    ("fz_N = 500.0", "fz_N = -5.0", "limits.fz_N"),
    ("fz_N = 500.0", "fq_N = 500.0", "limits.fq_N"),
    ('key = "case.alas"', 'key = "case.alas"\nvalues = [true]', "paired.values"),
    ("horizon_s = 6.0", "horizon_s = 1e9", "horizon_s"),
    ('key = "alas.load_scale_N"', 'key = "alas.max_rate_deg_s"', "inputs[4]"),  # > 30 deg/s
    ("title =", "titel =", "titel"),
    ("[limits]", "[params]\nfriction = { F9_N = 1.0 }\n[limits]", "params.friction.F9_N"),
    ("[limits]", "[params]\nfriction = { F0_N = -1.0 }\n[limits]", "friction.F0_N"),
    ("[limits]", "[alas]\nsample_time = 0.1\n[limits]", "alas.sample_time"),
]


@pytest.mark.parametrize("old,new,key", HOSTILE)
def test_hostile_campaign_is_one_line_exit_2_nothing_written(tmp_path, capsys, old, new, key):
    from boomdyn.cli import main

    assert old in CAMPAIGN
    f = tmp_path / "bad.toml"
    f.write_text(CAMPAIGN.replace(old, new, 1))
    out = tmp_path / "out"
    code = main(["montecarlo", str(f), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and str(f) in err and key in err, err
    assert not out.exists()


def test_scale_on_a_flag_and_a_broken_toml_are_one_line(tmp_path, capsys):
    from boomdyn.cli import main

    for text, key in (
        (CAMPAIGN.replace("scale.receiver_aero.Cmq", "scale.augmentation.enabled"), "inputs[3]"),
        (CAMPAIGN + "\n[limits\n", "<syntax>"),
    ):
        f = tmp_path / "bad.toml"
        f.write_text(text)
        assert main(["montecarlo", str(f), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and key in err, err


# ------------------------------------------------------------------ engines
def test_same_table_for_one_and_two_workers_and_a_local_cluster(camp):
    d, f, ref = camp
    assert ref.num_rows == 16 and ref.column("sample").to_pylist() == [i // 2 for i in range(16)]
    assert set(ref.column("status").to_pylist()) <= {"completed", "disconnect"}
    for out, args in (("w2", ["--workers", "2"]), ("dl", ["--scheduler", "local"])):
        p = _cli(str(f), *args, "--out", str(d / out), cwd=d)
        assert p.returncode == 0, p.stderr
        assert _table(d / out).equals(ref), out
        assert (d / out / "cases.parquet").read_bytes() == (d / "w1" / "cases.parquet").read_bytes()
    mc = json.loads((d / "w1" / "montecarlo.json").read_text())
    assert mc["samples"] == mc["completed"] == 8
    for arm in mc["arms"]:
        lo, hi = mc["disconnect_rate"][arm]["ci95"]
        assert 0.0 <= lo <= hi <= 1.0
    assert {e["load"] for e in mc["exceedance"]} == {"fz"} and mc["paired_effect"]["pairs"] == 8


def test_rows_are_the_runs_of_their_sampled_values(camp):
    """Rebuild two runs by hand from the table's input columns -- the case, the friction, the
    scaled Cmq and the ALAS load scale set directly on the dataclasses, not through the
    campaign's overlay code -- and run them: the table's loads are those runs' loads, and the
    late peak is the largest |fz| from settle_s on."""
    from dataclasses import replace

    from boomdyn.analysis.trim import trim
    from boomdyn.control.alas import load_alas
    from boomdyn.sim.system import System
    from boomdyn.study.runner import run_case
    from boomdyn.study.scenario import Scenario, parse_case

    _, _, ref = camp
    base = System.build()
    for r in [ref.slice(5, 1).to_pylist()[0], ref.slice(6, 1).to_pylist()[0]]:
        cfg = base.config.with_friction(r["params.friction.F0_N"], base.config.friction.Fk)
        ra = cfg.receiver_aero
        cfg = replace(cfg, receiver_aero=replace(ra, Cmq=ra.Cmq * r["scale.receiver_aero.Cmq"]))
        system = System.build(cfg)
        ba = cfg.boom_aero
        alas = replace(
            load_alas(rate_limits=(ba.elevator.rate_limit, ba.rudder.rate_limit)),
            load_scale=r["alas.load_scale_N"],
        )
        case = parse_case(
            dict(
                displacement_m=[0.0, 0.0, r["case.displacement_m[2]"]],
                velocity_m_s=[0.0, r["case.velocity_m_s[1]"], 0.0],
                alas=r["case.alas"],
            ),
            "<t>",
            "c",
            name="c",
        )
        scen = Scenario("t", "t", 6.0, 0.02, ("fz_N",), (), "<t>")
        res = run_case(system, trim(system), scen, case, alas=alas).result
        fz = np.abs(res.nozzle_load_B[:, 2])
        assert r["peak_abs_fz_N"] == float(fz.max())
        assert r["peak_abs_fz_late_N"] == float(fz[res.t >= 1.0].max())
        assert r["status"] == res.status and r["rhs_calls"] == res.nfev


def _wait_for(cond, timeout, what):
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def test_sigterm_then_same_command_gives_the_uninterrupted_table(camp):
    d, f, ref = camp
    out = d / "term"
    cmd = [
        sys.executable,
        "-m",
        "boomdyn.cli",
        "montecarlo",
        str(f),
        "--workers",
        "1",
        "--batch-size",
        "1",
        "--out",
        str(out),
        "--no-plots",
    ]
    proc = subprocess.Popen(cmd, cwd=d, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: len(list((out / "parts").glob("part-*"))) >= 1, 60, "a part")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM, err
    kept = len(list((out / "parts").glob("part-*")))
    assert 1 <= kept < 8 and "the same command continues" in err
    assert not list((out / "parts").glob(".tmp-*")) and not (out / "cases.parquet").exists()
    p = subprocess.run(cmd, cwd=d, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert _table(out).equals(ref)
    assert _part_rows(out) == 16  # the first run's samples were not run again
    # the same --out with a changed campaign file is refused, nothing touched
    f2 = d / "t2.toml"
    f2.write_text(CAMPAIGN.replace("seed = 7", "seed = 8"))
    p = _cli(str(f2), "--out", str(out), cwd=d)
    assert p.returncode == 2 and "another campaign file" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_worker_killed_mid_task_on_a_local_cluster_loses_and_duplicates_nothing(camp):
    """A real distributed.LocalCluster (2 worker processes); SIGKILL a worker while it runs a
    task: the scheduler re-runs that task elsewhere, the table equals the reference, and the
    part files hold every (sample, arm) exactly once."""
    import logging

    from distributed import Client, LocalCluster

    d, f, ref = camp
    out = d / "killed"
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = client.run(os.getpid)
        cmd = [
            sys.executable,
            "-m",
            "boomdyn.cli",
            "montecarlo",
            str(f),
            "--scheduler",
            cluster.scheduler_address,
            "--batch-size",
            "2",
            "--out",
            str(out),
            "--no-plots",
        ]
        proc = subprocess.Popen(
            cmd, cwd=d, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        busy = {}
        _wait_for(
            lambda: busy.update({w: t for w, t in client.processing().items() if t}) or busy,
            60,
            "a task on a worker",
        )
        victim = sorted(busy)[0]
        time.sleep(0.2)  # inside the task (a batch of 2 samples takes about a second)
        assert client.processing().get(victim), "the task finished before the kill"
        os.kill(pids[victim], signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
    assert _table(out).equals(ref)
    assert _part_rows(out) == 16


def test_local_pool_survives_a_killed_worker_process(camp):
    """The embedded engine: SIGKILL one of the two local worker processes mid-campaign; its
    unfinished batches are re-run on a new pool and the table equals the reference."""
    d, f, ref = camp
    out = d / "lk"
    cmd = [
        sys.executable,
        "-m",
        "boomdyn.cli",
        "montecarlo",
        str(f),
        "--workers",
        "2",
        "--batch-size",
        "1",
        "--out",
        str(out),
        "--no-plots",
    ]
    proc = subprocess.Popen(cmd, cwd=d, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    kids_file = f"/proc/{proc.pid}/task/{proc.pid}/children"

    def kids():
        try:
            return [int(x) for x in open(kids_file).read().split()]
        except OSError:
            return []

    # the workers exist from the first task on: killed then, they are mid-task (a sample takes a
    # quarter of a second or more, the poll 0.05 s)
    victims = []
    _wait_for(lambda: victims.extend(kids()[:1]) or victims, 60, "worker processes")
    os.kill(victims[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "worker process died" in err
    assert _table(out).equals(ref)
    assert _part_rows(out) == 16


def test_bad_engine_arguments_are_one_line_exit_2(tmp_path, capsys):
    from boomdyn.cli import main

    f = tmp_path / "t.toml"
    f.write_text(CAMPAIGN)
    for args, key in (
        (["--scheduler", "http//x"], "--scheduler"),
        (["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--workers"),
        (["--samples", "0"], "--samples"),
        (["--batch-size", "100000"], "--batch-size"),
    ):
        code = main(["montecarlo", str(f), "--out", str(tmp_path / "o"), *args])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and key in err, err
        assert not (tmp_path / "o").exists()


FLOWN = """name = "flown"
title = "flown receiver, sampled aircraft"
horizon_s = 0.3
samples = 3
seed = 11
[base]
receiver_control = "station_keeping"
[paired]
key = "case.alas"
[[inputs]]
key = "scale.receiver_aero.Cmq"
dist = "choice"
values = [0.8, 1.2]
[[inputs]]
key = "params.friction.F0_N"
dist = "uniform"
low = 1200.0
high = 1800.0
"""


def test_the_campaign_controller_is_designed_once_on_the_nominal_aircraft(monkeypatch):
    """Every sample (and arm) flies the gain designed once on the nominal aircraft, whatever
    its sampled Cmq and F0; none is designed again for a sample (the brief: what is sampled is
    the world, not the design)."""
    import tomllib

    from boomdyn.control import design
    from boomdyn.control.receiver_control import designed
    from boomdyn.study import montecarlo as mc
    from boomdyn.study import runner

    c = parse_campaign(tomllib.loads(FLOWN), "<flown>")
    ctx = mc.make_context(c)
    monkeypatch.setitem(mc._CACHE, "designs", None)
    gains, made = [], []
    real_lqr, real_controllers = design.lqr_gain, runner.case_controllers
    monkeypatch.setattr(design, "lqr_gain", lambda dm: made.append(1) or real_lqr(dm))

    def spy(*a, **k):
        out = real_controllers(*a, **k)
        gains.extend(x.K for x in out if getattr(x, "name", "") == "station_keeping")
        return out

    monkeypatch.setattr(runner, "case_controllers", spy)
    ctx = mc.with_designs(ctx)
    assert made == [1] and set(ctx.designs) == {"station_keeping"}
    for i, values in enumerate(sample_values(c, range(c.samples))):
        rows = mc.run_sample(ctx, i, values)
        assert {r["status"] for r in rows} <= {"completed", "disconnect"}, rows
    assert made == [1], "a sample's controller was designed again"
    assert len(gains) == 2 * c.samples
    assert all(np.array_equal(K, ctx.designs["station_keeping"]) for K in gains)
    system, tr, _ = mc.prepared(ctx, *mc.assemble(c, {}, ctx.config, ctx.alas)[1:], "nominal")
    assert np.allclose(designed(system, tr, ["station_keeping"])["station_keeping"], gains[0])
