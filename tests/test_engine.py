"""The simulator's loops (boomdyn.sim.engine): which way a run takes and why, the feedback form of
a continuous controller against the controller's own law, and the compile notice."""

from __future__ import annotations

import time

import numpy as np
import pytest

from boomdyn.analysis.trim import trim
from boomdyn.base import native
from boomdyn.base.jit import HAVE_NUMBA
from boomdyn.control.receiver_control import resolve
from boomdyn.sim import engine
from boomdyn.sim.controllers import ControlSystem, Measurer, channel_limits
from boomdyn.sim.protocols import CHANNELS, PluginError
from boomdyn.sim.simulate import SimOptions, simulate
from boomdyn.sim.system import System

FAST = native.available() and HAVE_NUMBA




def _run(system, tr, **kw):
    return simulate(system, tr.y0, 0.3, inputs=tr.inputs, envelope=system.config.envelope, **kw)


class _Breeze:
    """A user's wind source: a steady 1 m/s from the side (Python: no compiled form)."""

    def wind_T(self, t, p_T):
        w = np.zeros_like(p_T)
        w[:, 1] = 1.0
        return w


def test_the_run_says_which_loops_ran_and_why(system, tr):
    r = _run(system, tr)
    if FAST:
        assert r.loops == "compiled"
    else:
        assert r.loops.startswith("python: ") and len(r.loops) > len("python: ")
    asked = _run(system, tr, options=SimOptions(loops="python"))
    assert asked.loops == "python: asked for (SimOptions.loops)"
    breeze = _run(system, tr, wind=[_Breeze()])
    assert breeze.loops.startswith("python: ")
    if FAST:
        assert breeze.loops == "python: a wind source that does not compile"
    with pytest.raises(ValueError, match="loops must be auto or python"):
        SimOptions(loops="fast")


def test_the_two_ways_agree_on_a_user_wind_and_on_still_air(system, tr):
    """The same loops run compiled and as Python: the same events, states within the
    solver's tolerance (a user's wind runs as Python either way: the same bytes)."""
    a = _run(system, tr)
    b = _run(system, tr, options=SimOptions(loops="python"))
    assert [(e.kind, e.t) for e in a.events] == pytest.approx([(e.kind, e.t) for e in b.events])
    assert np.allclose(a.q, b.q, rtol=1e-7, atol=1e-9) and a.q.shape == b.q.shape
    w1, w2 = _run(system, tr, wind=[_Breeze()]), _run(system, tr, wind=[_Breeze()])
    assert np.array_equal(w1.q, w2.q) and not np.allclose(w1.q, a.q, atol=1e-6)


def test_kane_backend_runs_the_loops_as_python():
    s = System.build(backend="kane")
    t = trim(s)
    r = simulate(s, t.y0, 0.05, inputs=t.inputs, envelope=s.config.envelope)
    assert r.loops == "python: the kane backend" and r.status == "completed"


def _station_keeping(system, tr):
    sk = resolve(system, tr, "station_keeping").controller
    aug = tr.inputs.copy(augmentation=np.zeros(5))
    c = ControlSystem(
        [sk], aug, channel_limits(system.config), system.plant,
        Measurer(system.plant, np.zeros(3)), None,
    )  # fmt: skip
    return sk, c


def test_feedback_form_is_the_controllers_own_law(system, tr):
    """The compiled right-hand side's feedback block (outputs into the channels, state
    derivatives) against StationKeeping.output and .derivatives at random states, including
    saturated commands and rates."""
    sk, c = _station_keeping(system, tr)
    FB = c.feedback
    assert FB is not None and FB[0].shape == (4, 16)
    rng = np.random.default_rng(3)
    lim = channel_limits(system.config)
    for k in range(40):
        scale = 1.0 if k < 20 else 30.0  # beyond: clipped commands and rates
        y = np.r_[tr.q + scale * rng.normal(0, 0.02, 6), scale * rng.normal(0, 0.1, 6)]
        x = sk.a_trim + scale * np.r_[rng.normal(0, 0.02, 3), rng.normal(0, 300.0)]
        y16, u, dy = np.r_[y, x], np.zeros(7), np.zeros(16)
        engine._feedback_out(FB, y16, u)
        engine._feedback_dy(FB, y16, dy)
        m = type("M", (), {"q": y[:6], "v": y[6:12]})()
        want = sk.derivatives(0.0, x, m)
        assert np.allclose(dy[12:], want, rtol=1e-12, atol=1e-9 * np.max(np.abs(want))), k
        for ch, v in sk.output(0.0, x, m).items():
            assert u[CHANNELS.index(ch)] == lim[ch].clip(v)


def test_a_bad_feedback_form_is_refused_naming_the_controller(system, tr):
    sk, _ = _station_keeping(system, tr)

    class Broken(type(sk)):
        def feedback_form(self):
            K, *rest = super().feedback_form()
            return (K[:, :12], *rest)

    bad = Broken(sk.K, sk.q_trim, sk.a_trim, sk.actuators, name="broken")
    with pytest.raises(PluginError, match="broken.*feedback_form must give arrays of shapes"):
        ControlSystem(
            [bad], tr.inputs, channel_limits(system.config), system.plant,
            Measurer(system.plant, np.zeros(3)), None,
        )  # fmt: skip


class _Missed:
    """A dispatcher whose cache misses grow while the run goes (``grows``: it compiles)."""

    def __init__(self, grows):
        self.grows, self.n = grows, 0

    @property
    def _cache_misses(self):
        self.n += self.grows
        return {"sig": self.n}


class _Loops:
    compiled = True

    def __init__(self, misses):
        self.k = {"steps": _Missed(misses)}


@pytest.mark.parametrize("misses,said", [(1, True), (0, False)])  # compiling, or loading
def test_compile_notice_only_while_numba_compiles(monkeypatch, capsys, misses, said):
    monkeypatch.setattr(engine, "_NOTICED", [])
    with engine.first_compiled_run(_Loops(misses), after=0.05):
        time.sleep(0.3)
    err = capsys.readouterr().err
    assert ("compiling the simulator's loops" in err) is said
    assert err.count("\n") == (1 if said else 0)
    with engine.first_compiled_run(_Loops(misses), after=0.0):  # once per process
        time.sleep(0.1)
    assert capsys.readouterr().err == ""
