"""Right-hand sides discontinuous in time, and inputs that overflow the model: a run ends, with
a message that says what happened, after a bounded number of right-hand sides.

Every run here is capped by ``SimOptions.max_steps`` as well, so that if a defect returns the
test ends (failing) instead of running for minutes.
"""

import numpy as np
import pytest

import boomdyn
from boomdyn.sim import simulate as sim_module
from boomdyn.sim.simulate import SimOptions, simulate

#: a run of 0.3 s from the fig7 state takes some 20 steps and 650 right-hand sides
STEP_CAP = 2000
NFEV_BOUND = 20_000


class StepCommand:
    """A continuous controller without states whose output jumps: ``boom_elevator`` = amp for
    t > t_jump, 0 before (the adversarial tester's controller)."""

    name = "elevator_step"
    state_names = ()
    commands = {"boom_elevator": "position"}

    def __init__(self, amp, t_jump=0.1):
        self.amp, self.t_jump = amp, t_jump

    def reset(self):
        pass

    def initial_state(self, m):
        return np.zeros(0)

    def derivatives(self, t, x, m):
        return np.zeros(0)

    def output(self, t, x, m):
        return {"boom_elevator": self.amp if t > self.t_jump else 0.0}


class HugeWind:
    name = "huge"

    def wind_T(self, t, p_T):
        return np.full((len(p_T), 3), 1e308)


@pytest.fixture(scope="module")
def fig7():
    """(system, trim, y0, SAS) of the paper's fig7 case."""
    system = boomdyn.System.build()
    tr = boomdyn.trim(system, raise_on_failure=True)
    case = boomdyn.load_scenario("fig7").cases[0]
    y0 = boomdyn.disturbed_state(
        system.model,
        tr.q,
        dp_T=case.displacement,
        dv_T=case.velocity,
        convention=case.velocity_convention,
    )
    sas = boomdyn.ReceiverAugmentation.from_config(system.config.augmentation, tr.alpha)
    return system, tr, y0, sas


def _run(fig7, amp, t_final=0.3, **kw):
    system, tr, y0, sas = fig7
    return simulate(
        system,
        y0,
        t_final,
        inputs=tr.inputs,
        envelope=system.config.envelope,
        controllers=[sas, StepCommand(amp)],
        options=SimOptions(max_steps=STEP_CAP),
        **kw,
    )


def test_a_small_output_step_completes(fig7):
    r = _run(fig7, 0.01)
    assert r.status == "completed", r.message
    assert r.nfev < NFEV_BOUND


@pytest.mark.parametrize("amp", [0.3, -0.3])
def test_a_jump_of_the_load_across_F0_is_switched_past(fig7, amp):
    """The 0.3 rad step makes F12x jump from 1149.5 N to about -14800 N (F0 = 1400 N) at
    t = 0.1 s. The switch was located on the near side of the jump, its sliding direction
    chosen from the force before it, the new mode undone at the same instant, again and again
    (2 accepted steps and ~41 right-hand sides a round, time frozen at 0.1 - 2e-15 s). Now the
    EB slides from just past the jump, in the direction of the force after it."""
    r = _run(fig7, amp)
    assert r.status == "completed", r.message
    assert r.nfev < NFEV_BOUND
    slips = [e for e in r.events if e.kind == "static_to_moving"]
    assert slips and "jumped" in slips[0].detail and "discontinuous in time" in slips[0].detail
    assert 0.1 < slips[0].t < 0.1 + 1e-9
    f12x = float(slips[0].detail.split("|F12x| = ")[1].split(" N")[0])
    assert f12x > fig7[0].model.friction.F0  # switched where the load is past F0


def test_a_switch_undone_again_and_again_at_one_instant_fails(fig7, monkeypatch):
    """Without the step past the jump, the no-progress guard ends the run as failed at once
    (3 undone switches at one instant), naming the discontinuity."""
    monkeypatch.setattr(sim_module, "short_of_breakaway", lambda F0, f12x: False)
    r = _run(fig7, 0.3)
    assert r.status == "failed"
    assert "makes no progress at t = 0.1" in r.message
    assert "discontinuous in time" in r.message and "controller's output jumping" in r.message
    assert "integration steps" not in r.message  # not the step budget: the guard itself
    assert r.nfev < 2000


def test_the_step_budget_bounds_a_run(fig7):
    system, tr, y0, sas = fig7
    r = simulate(
        system,
        y0,
        20.0,
        inputs=tr.inputs,
        envelope=system.config.envelope,
        controllers=[sas],  # a run of ~120 steps, capped at 20
        options=SimOptions(max_steps=20),
    )
    assert r.status == "failed" and "SimOptions.max_steps" in r.message
    assert r.nfev < 20 * 12 * 10
    assert SimOptions().max_steps == 2_000_000  # the default bound (README: 2e6)


def test_an_overflowing_wind_names_the_sources_and_no_undefined_interval(fig7):
    system, tr, y0, sas = fig7
    for controllers in ([sas], []):
        r = simulate(
            system,
            y0,
            1.0,
            inputs=tr.inputs,
            envelope=system.config.envelope,
            controllers=controllers,
            wind=HugeWind(),
            options=SimOptions(max_steps=STEP_CAP),
        )
        assert r.status == "failed"
        assert "nan s" not in r.message and "within" not in r.message, r.message
        assert "non-finite right-hand side at t = 0 s" in r.message
        assert "the state was finite" in r.message and "overflowed the model" in r.message
        assert "wind source 'huge' (HugeWind)" in r.message
        assert ("controller 'sas'" in r.message) == bool(controllers)
        assert r.nfev < 100


def test_the_collapse_message_names_a_discontinuity_in_time():
    from boomdyn.numerics.integrators import COLLAPSED, NON_FINITE, Dop853

    msg = Dop853.failure_message(COLLAPSED, 0.1, 1e-11)
    assert "step size collapsed below 1e-10 s at t = 0.1 s" in msg
    assert "discontinuous in time" in msg
    for h in (float("nan"), 0.0, float("inf")):
        assert "nan" not in Dop853.failure_message(NON_FINITE, 0.0, h)
        assert "within" not in Dop853.failure_message(NON_FINITE, 0.0, h)
    assert "within 1.0e-06 s" in Dop853.failure_message(NON_FINITE, 0.0, 1e-6)
