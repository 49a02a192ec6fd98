"""The environment on the coupled system: seeds and determinism, still air unchanged, no step
dependence, the trim in the wake against the downwash's closed form, wake mirror symmetry."""

import dataclasses
import math

import numpy as np
import pytest

from boomdyn.analysis.trim import trim
from boomdyn.base.errors import ConfigError
from boomdyn.base.params import ReceiverPosition
from boomdyn.sim.system import System
from boomdyn.study.environment import Environment, wake_source
from boomdyn.study.runner import run_case
from boomdyn.study.scenario import load_scenario, parse_case

HORIZON = 2.0  # s: long enough for the gusts to load the boom (the field's scale is ~2.4 s)


@pytest.fixture(scope="module")
def trims(system):
    return trim(system, raise_on_failure=True), trim(
        system, raise_on_failure=True, wind=wake_source(system)
    )


@pytest.fixture(scope="module")
def scenario():
    return dataclasses.replace(load_scenario("fig7"), horizon=HORIZON)


def _case(extra):
    base = dict(name="c", displacement_m=[0.0, 0.0, 0.1], velocity_m_s=[0.0, 0.1, 0.0])
    return parse_case({**base, **extra}, "<test>", "cases[0]")


def _csv(system, trims, scenario, extra, **kw):
    case = _case(extra)
    tr = trims[1] if case.environment.wake else trims[0]
    return run_case(system, tr, scenario, case, **kw).result


def test_same_seed_same_bytes_other_seed_other_air(system, trims, scenario):
    a = _csv(system, trims, scenario, dict(turbulence="moderate", turbulence_seed=3))
    b = _csv(system, trims, scenario, dict(turbulence="moderate", turbulence_seed=3))
    c = _csv(system, trims, scenario, dict(turbulence="moderate", turbulence_seed=4))
    assert a.to_csv() == b.to_csv() != c.to_csv()
    fz_c = np.interp(a.t, c.t, c.nozzle_load_B[:, 2])  # samples include event instants
    assert np.max(np.abs(a.nozzle_load_B[:, 2] - fz_c)) > 100.0  # N: other air


def test_none_and_false_are_still_air(system, trims, scenario):
    plain = _csv(system, trims, scenario, {})
    explicit = _csv(
        system, trims, scenario, dict(turbulence="none", wake=False, gust_amplitude_m_s=0.0)
    )
    direct = run_case(system, trims[0], scenario, dataclasses.replace(_case({}))).result
    assert plain.to_csv() == explicit.to_csv() == direct.to_csv()
    assert _case(dict(turbulence="none", wake=False)).environment == Environment()


def test_no_step_dependence(system, trims, scenario):
    """Moderate turbulence in the wake with rtol = atol = 1e-9 and 1e-11: the frozen field does
    not depend on the steps, so the runs agree to the integration tolerance (measured: loads
    within 5e-5 N of peaks ~3 kN, coordinates within 2e-10)."""
    extra = dict(turbulence="moderate", turbulence_seed=1, wake=True)
    a = _csv(system, trims, scenario, extra, rtol=1e-9, atol=1e-9)
    b = _csv(system, trims, scenario, extra, rtol=1e-11, atol=1e-11)
    assert a.status == b.status == "completed"
    peak = np.max(np.abs(a.nozzle_load_B))
    assert np.max(np.abs(a.nozzle_load_B - b.nozzle_load_B)) < 1e-6 * peak
    assert np.max(np.abs(a.q - b.q)) < 1e-8


def test_wake_trim_against_the_downwash(system, trims):
    """In the wake the receiver flies in air tilted down by eps = atan(w / V) at its CG: it pitches
    up by ~eps relative to still air and its lift, tilted back by eps, needs W sin(eps) more
    thrust (closed form; the boom and the change of drag make the rest: 3 %, 10 %)."""
    still, wake = trims
    g = system.model.geometry
    p_R = np.array(g.p_TP_T) + [-15.0, 0.0, 8.0]
    w = wake_source(system).wind_T(0.0, p_R[None])[0]
    eps = math.atan2(w[2], system.aero.speed)
    assert math.degrees(eps) == pytest.approx(1.05, abs=0.01)  # docs/environment.md
    W = g.masses[2] * 9.80665
    dT = wake.inputs.receiver_thrust - still.inputs.receiver_thrust
    assert dT == pytest.approx(W * math.sin(eps), rel=0.03)
    d_pitch = (wake.q[1] - wake.q[4]) - (still.q[1] - still.q[4])
    assert d_pitch == pytest.approx(eps, rel=0.10)
    assert abs(wake.inputs.boom_elevator - still.inputs.boom_elevator) > math.radians(1.0)


def test_wake_mirror_symmetry_on_the_coupled_system(system):
    """Receiver 0.5 m right and 0.5 m left of the centre line, each trimmed in the wake and given
    the same 0.1 m downward displacement: fy, phi, psi_t, phi_t change sign, fz and theta are
    equal (to the integration tolerance)."""
    out = []
    for y in (0.5, -0.5):
        s = system.with_condition(None, ReceiverPosition(x=-15.0, y=y, z=8.0))
        tr = trim(s, raise_on_failure=True, wind=wake_source(s))
        case = parse_case(
            dict(name="m", displacement_m=[0.0, 0.0, 0.1], wake=True), "<test>", "cases[0]"
        )
        scen = dataclasses.replace(load_scenario("fig5b"), horizon=HORIZON)
        out.append(run_case(s, tr, scen, case).result)
    r, l = out
    assert r.t.shape == l.t.shape and np.abs(r.nozzle_load_B[:, 1]).max() > 1.0
    tol = 1e-6 * np.abs(r.nozzle_load_B).max()
    assert r.nozzle_load_B[:, 1] == pytest.approx(-l.nozzle_load_B[:, 1], abs=tol)
    assert r.nozzle_load_B[:, 2] == pytest.approx(l.nozzle_load_B[:, 2], abs=tol)
    for i in (0, 3, 5):  # phi, psi_t, phi_t
        assert r.q[:, i] == pytest.approx(-l.q[:, i], abs=1e-9)
    assert r.q[:, 1] == pytest.approx(l.q[:, 1], abs=1e-9)


@pytest.mark.parametrize(
    "extra, key",
    [
        (dict(turbulence="extreme"), "turbulence"),
        (dict(turbulence=-1.0), "turbulence"),
        (dict(turbulence=99.0), "turbulence"),
        (dict(turbulence_seed=-1), "turbulence_seed"),
        (dict(turbulence_seed=1.5), "turbulence_seed"),
        (dict(turbulence_model="kolmogorov"), "turbulence_model"),
        (dict(gust_amplitude_m_s=100.0), "gust_amplitude_m_s"),
        (dict(gust_length_m=0.0), "gust_length_m"),
        (dict(gust_direction_T=[0, 0, 0]), "gust_direction_T"),
        (dict(gust_direction_T=[0, 1]), "gust_direction_T"),
        (dict(gust_shape="square"), "gust_shape"),
        (dict(gust_start_s=-1.0), "gust_start_s"),
        (dict(wake="yes"), "wake"),
    ],
)
def test_case_keys_are_checked(extra, key):
    with pytest.raises(ConfigError) as exc:
        _case(extra)
    assert f"cases[0].{key}" in str(exc.value) and "\n" not in str(exc.value)


def test_explicit_sigma_and_gust(system, trims, scenario):
    """turbulence = sigma [m/s] is read; a 1-cosine gust loads the boom while it passes, and
    before its front reaches the boom the run is the still-air one to the integration tolerance
    (the steps differ: the wind kernel and the integrator's look-ahead over the front)."""
    e = _case(dict(turbulence=1.5, turbulence_seed=2)).environment
    assert e.turbulence_sigma == 1.5
    g = _csv(system, trims, scenario, dict(gust_amplitude_m_s=3.0, gust_start_s=1.0))
    still = _csv(system, trims, scenario, {})
    before = g.t < 1.0 - 16.0 / system.aero.speed  # the pivot is 15 m ahead of the CG
    n = int(before.sum())
    assert n > 10
    assert g.nozzle_load_B[:n] == pytest.approx(still.nozzle_load_B[:n], abs=1e-3)
    fz = np.interp(g.t, still.t, still.nozzle_load_B[:, 2])
    assert np.max(np.abs(g.nozzle_load_B[:, 2] - fz)) > 100.0


def test_environment_scenario_is_built_in_and_not_in_the_study():
    from boomdyn.study.paper import study_names

    sc = load_scenario("environment")
    envs = {c.name: c.environment for c in sc.cases}
    assert envs["still"].still and envs["moderate"].turbulence == "moderate"
    assert envs["wake"].wake and not envs["wake"].turbulence_sigma
    assert {c.alas for c in sc.cases} == {True, False}
    assert "environment" not in study_names() and "fig7" in study_names()


@pytest.mark.slow
def test_environment_scenario_runs(tmp_path):
    """The whole scenario (9 cases, 20 s): written, with its table of peak and RMS loads."""
    from boomdyn.cli import main

    assert main(["run", "environment", "--out", str(tmp_path)]) == 0
    table = (tmp_path / "summary.md").read_text()
    assert "| wake_alas | wake | on |" in table and (tmp_path / "trim_wake.json").exists()


def test_sweeps_vary_the_environment():
    from boomdyn.study.sweep import parse_sweep

    d = dict(
        name="s",
        title="t",
        horizon_s=1.0,
        base=dict(turbulence="light"),
        grid=dict(turbulence_seed=[1, 2], wake=[False, True], turbulence=["light", 2.5]),
    )
    sw = parse_sweep(d, "<test>")
    envs = [c.environment for c in sw.scenario.cases]
    assert len(envs) == 8 and {e.turbulence_seed for e in envs} == {1, 2}
    assert {e.wake for e in envs} == {False, True} and {e.turbulence_sigma for e in envs} == {
        None,
        2.5,
    }
    with pytest.raises(ConfigError, match=r"grid\.turbulence_seed\[0\]"):
        parse_sweep({**d, "grid": dict(turbulence_seed=[-4])}, "<test>")


def test_kane_backend_sees_the_same_air(scenario):
    """The wind path of the Kane backend (body kinematics) and of Pinocchio's hot path give the
    same run in moderate turbulence and the wake (independent dynamics, same sources)."""
    case = _case(dict(turbulence="moderate", turbulence_seed=1, wake=True))
    short = dataclasses.replace(scenario, horizon=0.2)
    out = []
    for backend in ("pinocchio", "kane"):
        s = System.build(backend=backend)
        out.append(run_case(s, trim(s, wind=wake_source(s)), short, case).result)
    a, b = out
    assert a.t.shape == b.t.shape
    assert np.max(np.abs(a.nozzle_load_B - b.nozzle_load_B)) < 1e-6  # N (measured 6e-11)
