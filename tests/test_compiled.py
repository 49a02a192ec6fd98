"""The compiled stage and sample loops (boomdyn.sim.compiled, Pinocchio through the pinshim
extension) against boomdyn's Python loops, bit for bit: every case of the paper's figures, the
environment cases (turbulence, wake, the ALAS's held commands), sweep-like perturbed starts,
single steps from random states in both EB modes; where the loops must decline (an overriding
rhs or fill_fext, a wind, another mode, other input types) the Python loops run. The shim's
build identity and the switches that turn it off."""

import numpy as np
import pytest

from boomdyn.analysis.trim import trim
from boomdyn.base import jit, native
from boomdyn.numerics.integrators import Dop853, Rk45
from boomdyn.sim import compiled
from boomdyn.sim.aerosource import AeroSource
from boomdyn.sim.plant import PinocchioBackend
from boomdyn.sim.system import System
from boomdyn.study.runner import run_case
from boomdyn.study.scenario import load_scenario

needs_shim = pytest.mark.skipif(
    not compiled.available(),
    reason="no pinshim build for this environment (python -m boomdyn.base.native)",
)
FIELDS = ("t", "q", "v", "nozzle_load_B", "f12x", "p_TR_T")


@pytest.fixture
def python_loops(monkeypatch):
    """Run with the compiled loops off (the Python loops), then restore."""

    def switch(on: bool):
        monkeypatch.setattr(compiled, "_AVAILABLE", [on])

    return switch


@pytest.fixture(scope="module")
def system():
    s = System.build()
    return s, trim(s)


def _run(system, scenario, case, **kw):
    s, tr = system
    r = run_case(s, tr, scenario, case, **kw).result
    return [np.asarray(getattr(r, k)).tobytes() for k in FIELDS] + [r.nfev, r.to_csv()]


def _sample_loads(be, inputs, Y, modes):
    """(valid, nozzle loads, F12x, positions of the valid samples) of ``be.loads_at``."""
    n = Y.shape[0]
    controls = np.tile(inputs.u[:6], (n, 1))
    nl, f12x, p = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3))
    ok = be.loads_at(np.arange(n) * 0.02, Y, modes, controls, inputs.copy(), nl, f12x, p)
    return ok.tolist(), nl[ok].tobytes(), f12x[ok].tobytes(), p[ok].tobytes()


def _both_ways(system, python_loops, scenario, cases):
    """Each case with the Python loops, then the compiled ones: the same bits, or the case."""
    for c in cases:
        python_loops(False)
        want = _run(system, scenario, c)
        python_loops(True)
        assert _run(system, scenario, c) == want, c.name


@needs_shim
@pytest.mark.parametrize("name", ["fig4", "fig5a", "fig5b", "fig6a", "fig6b", "fig7"])
def test_paper_cases_bit_for_bit(system, python_loops, name):
    """Every case of the paper's figures: samples, loads, F12x, positions, the CSV text and the
    right-hand-side count are the Python loops' (fig7 with the ALAS: its samples)."""
    sc = load_scenario(name)
    _both_ways(system, python_loops, sc, sc.cases)


@needs_shim
def test_wind_and_held_commands_bit_for_bit(system, python_loops):
    """Turbulence, the tanker's wake and the ALAS's slewing boom commands (RK45 and DOP853 runs,
    the fused wind in the loops, held commands at each stage's time), over 6 s of every case of
    the environment scenario."""
    from dataclasses import replace

    sc = replace(load_scenario("environment"), horizon=6.0)
    _both_ways(system, python_loops, sc, sc.cases)


@needs_shim
def test_perturbed_starts_bit_for_bit(system, python_loops):
    """Sweep-like starts (displacements, velocities) through stick-slip switches."""
    from dataclasses import replace

    sc = replace(load_scenario("fig5b"), horizon=8.0)
    rng = np.random.default_rng(18)
    cases = [
        replace(
            sc.cases[0],
            name=f"perturbed_{i}",
            displacement=(0.0, float(rng.uniform(0.0, 0.4)), float(rng.uniform(-0.5, 0.5))),
            velocity=(float(rng.uniform(-0.2, 0.2)), 0.0, 0.0),
        )
        for i in range(4)
    ]
    _both_ways(system, python_loops, sc, cases)


class _Run:
    """The pieces of a run the stage loops read: its mode and last-evaluation cache."""

    def __init__(self, mode):
        self.mode = mode
        self.cache = {"y": np.empty(12), "dy": np.empty(12)}


def _solver(plant, inputs, run, y0, compiled_on, method=Dop853, t0=0.0):
    be = plant.impl
    dy = run.cache["dy"]  # as the run's own: the cache holds the buffer the rhs writes

    def fun(t, y):
        run.cache["f12x"] = plant.rhs(t, y, run.mode, inputs, dy)
        run.cache["t"] = t
        run.cache["y"][:] = y
        return dy

    if compiled_on:
        fun.compiled = compiled.compiled_stages(plant, lambda: run.mode, inputs, run.cache)
        assert fun.compiled is not None
    return method(fun, t0, y0, t0 + 10.0, 1e-9, 1e-9), be


@needs_shim
@pytest.mark.parametrize("mode", [("static", 0.0), ("moving", 1.0), ("moving", -1.0)])
def test_random_steps_bit_for_bit(system, mode):
    """From random states near trim: one step and its interpolant's extra stages give the
    Python loops' stages, state, interpolant, count and cache."""
    s, tr = system
    rng = np.random.default_rng(7)
    for _ in range(6):
        y0 = tr.y0 + rng.normal(scale=0.02, size=12)
        out = []
        for on in (False, True):
            run = _Run(mode)
            solver, be = _solver(s.plant, tr.inputs, run, y0, on)
            calls = be.calls
            assert solver.step() is None
            F = solver.dense_output().F
            c = run.cache
            out.append(
                [solver.y.tobytes(), solver.K_ext.tobytes(), F.tobytes(), be.calls - calls]
                + [c["t"], c["f12x"], c["y"].tobytes(), c["dy"].tobytes()]
            )
        assert out[0] == out[1]


@needs_shim
def test_probe_right_hand_side_bit_for_bit(system):
    """The switching function's probes (``CompiledStages.f12x``): F12x, the count and the held
    commands at the probe's time are the plant's right-hand side's, for random states in every
    plain mode, with boom commands slewing; the run's last-evaluation cache is left alone."""
    from boomdyn.sim.controllers import ChannelHold
    from boomdyn.sim.protocols import ChannelLimit

    s, tr = system
    rng = np.random.default_rng(11)
    for mode in (("static", 0.0), ("moving", 1.0), ("moving", -1.0)):
        run = _Run(mode)
        hold = ChannelHold("boom_rudder", 0.01, ChannelLimit(-0.3, 0.3, 0.2))
        hold.command_position(0.5, 0.25)  # slewing up at 0.2 rad/s from t = 0.5 s
        holds = [hold]
        inputs = tr.inputs.copy()
        stages = compiled.compiled_stages(
            s.plant, lambda run=run: run.mode, inputs, run.cache, holds
        )
        solver, be = _solver(s.plant, inputs, run, tr.y0, False)
        cache = {k: (v.copy() if hasattr(v, "copy") else v) for k, v in run.cache.items()}
        for _ in range(8):
            t, y = float(rng.uniform(0.0, 3.0)), tr.y0 + rng.normal(scale=0.02, size=12)
            calls = be.calls
            got = stages.f12x(solver, t, y)
            u_got, n_got = inputs.u.copy(), be.calls - calls
            inputs.u[hold.index] = hold.value(t)  # the held command at t, as inputs_at
            want = s.plant.rhs(t, y, mode, inputs, np.empty(12))
            assert (repr(got), type(got)) == (repr(want), type(want))
            assert u_got.tobytes() == inputs.u.tobytes()
            assert n_got == be.calls - calls - n_got == 1
        assert run.cache.keys() == cache.keys()
        assert all(np.array_equal(run.cache[k], cache[k]) for k in cache)
    run.mode = ("sliding", 1.0)
    assert stages.f12x(solver, 0.0, tr.y0.copy()) is None  # a mode it does not know


@needs_shim
@pytest.mark.parametrize("mode", [("static", 0.0), ("moving", 1.0), ("moving", -1.0)])
def test_probes_on_the_interpolant_bit_for_bit(system, mode):
    """The probes inside a step in one call (``CompiledStages.f12x_on``): the interpolant's
    states and F12x at each time are ``dense(t)`` and :meth:`f12x` there one by one (values,
    types, count), and the run's last-evaluation cache is left alone."""
    s, tr = system
    rng = np.random.default_rng(23)
    for _ in range(4):
        run = _Run(mode)
        solver, be = _solver(s.plant, tr.inputs, run, tr.y0 + rng.normal(0, 0.02, 12), True)
        assert solver.step() is None
        dense = solver.dense_output()
        ts = [solver.t_old + x * (solver.t - solver.t_old) for x in rng.uniform(0, 1, 7)]
        stages, cache = solver.fun.compiled, repr(run.cache)
        calls = be.calls
        Y, got = stages.f12x_on(solver, dense, ts)
        n_got = be.calls - calls
        want = [stages.f12x(solver, t, dense(t)) for t in ts]
        assert [(repr(g), type(g)) for g in got] == [(repr(w), type(w)) for w in want]
        assert Y.tobytes() == np.array([dense(t) for t in ts]).tobytes()
        assert n_got == be.calls - calls - n_got == len(ts)
        assert repr(run.cache) == cache
    run.mode = ("sliding", 1.0)
    assert stages.f12x_on(solver, dense, ts) is None  # a mode it does not know


@needs_shim
@pytest.mark.parametrize("mode", [("static", 0.0), ("moving", 1.0)])
def test_switching_root_bit_for_bit(system, mode):
    """The root search on the switching function in one call (``CompiledStages.sw_root``):
    the root and the right-hand side count of ``brent`` on ``g_sw_at(t, dense(t))`` (static:
    a breakaway force between the ends' |F12x|, so that the bracket changes sign; moving: u6
    through zero), and brent's own errors for a bracket of one sign."""
    from boomdyn.numerics.roots import EPS, brent
    from boomdyn.sim.hybrid import I_L

    s, tr = system
    rng = np.random.default_rng(31)
    for _ in range(5):
        run = _Run(mode)
        y0 = tr.y0 + rng.normal(0, 0.02, 12)
        if mode[0] == "moving":
            y0[6 + I_L] = 1e-4  # u6 small and positive: it may cross zero within the step
        solver, be = _solver(s.plant, tr.inputs, run, y0, True)
        assert solver.step() is None
        dense, stages = solver.dense_output(), solver.fun.compiled
        a, b = solver.t_old, solver.t

        def g(t, F0, solver=solver, dense=dense, stages=stages):
            f = stages.f12x(solver, t, dense(t))
            return F0 - abs(f) if mode[0] == "static" else mode[1] * dense(t)[6 + I_L]

        F0 = 0.5 * (abs(stages.f12x(solver, a, dense(a))) + abs(stages.f12x(solver, b, dense(b))))
        if (g(a, F0) > 0) == (g(b, F0) > 0):
            with pytest.raises(ValueError) as want:
                brent(g, a, b, args=(F0,), xtol=1e-14, rtol=4 * EPS)
            calls = be.calls
            with pytest.raises(ValueError) as got:
                stages.sw_root(solver, dense, a, b, F0, 1e-14, 4 * EPS)
            assert str(got.value) == str(want.value) and be.calls - calls == 2
            continue
        calls = be.calls
        want = brent(g, a, b, args=(F0,), xtol=1e-14, rtol=4 * EPS)
        n_want, calls = be.calls - calls, be.calls
        got = stages.sw_root(solver, dense, a, b, F0, 1e-14, 4 * EPS)
        assert (repr(got), be.calls - calls) == (repr(want), n_want)


def _simulated(s, tr, y0, fused, monkeypatch, **kw):
    """(CSV, count, events, status, message, steps taken fused) of a run, with the compiled
    clean steps (``FusedSteps``) on or off (the Python step loop around the compiled stages)."""
    from boomdyn.sim import simulate

    taken = []
    if fused:
        take = compiled.FusedSteps.take

        def counted(self, *a):
            out = take(self, *a)
            taken.append(0 if out is None else out[0])
            return out

        monkeypatch.setattr(compiled.FusedSteps, "take", counted)
    else:
        monkeypatch.setattr(simulate._Run, "_fused_steps", lambda self: None)
    r = simulate.simulate(s.plant, y0, kw.pop("horizon", 6.0), inputs=tr.inputs, **kw)
    monkeypatch.undo()
    events = [(e.t, e.kind, e.detail) for e in r.events]
    return (r.to_csv(), r.nfev, events, r.status, r.message), sum(taken)


@needs_shim
def test_fused_clean_steps_bit_for_bit(system, monkeypatch):
    """Clean steps in one compiled call (``FusedSteps``: the attempts, the run's checks, the
    guards and switching tests, the interpolant stages the grid needs, the grid samples
    afterwards) give the Python step loop's run bit for bit: samples, count, events, status and
    message; in the three EB models, from perturbed starts (stick-slip events), with a tight
    envelope (a disconnect), a step budget that runs out (its failure message) and a coarse and
    a fine output grid; and they are taken (most steps go through them)."""
    from boomdyn.base.params import Envelope
    from boomdyn.sim.simulate import SimOptions

    s, tr = system
    rng = np.random.default_rng(41)
    env = s.config.envelope
    tight = Envelope(tr.q[2] - 0.05, tr.q[2] + 0.05, env.theta_min, env.theta_max, env.phi_max)
    runs = [dict(options=SimOptions(eb_mode=m)) for m in ("switching", "moving", "static")]
    runs += [dict(options=SimOptions(output_dt=dt)) for dt in (0.5, 0.003)]
    runs += [dict(envelope=tight), dict(options=SimOptions(max_steps=15))]
    outcomes = []
    for kw in runs:
        y0 = tr.y0.copy()
        y0[6:] += rng.normal(0.0, 0.02, 6)
        want, _ = _simulated(s, tr, y0, False, monkeypatch, **dict(kw))
        got, fused = _simulated(s, tr, y0, True, monkeypatch, **dict(kw))
        assert got == want, kw
        assert fused >= 5, kw
        outcomes.append(want[3:])
    assert outcomes[-2][0] == "disconnect" and "more than 15 integration steps" in outcomes[-1][1]


@needs_shim
def test_fused_steps_of_the_always_static_model_test_no_switching(system, monkeypatch):
    """The always-static model has no switching function: every fused call runs with the
    switching tests off (a float left in the run's g_sw_old turned them on in the next call:
    steps handed back for nothing; found by review)."""
    from boomdyn.sim.simulate import SimOptions, simulate

    s, tr = system
    flags, take = [], compiled.FusedSteps.take

    def spied(self, *a):
        flags.append((a[2], a[-1]))  # (g_sw_old, sw_on)
        return take(self, *a)

    monkeypatch.setattr(compiled.FusedSteps, "take", spied)
    y0 = tr.y0.copy()
    y0[6:] += np.random.default_rng(3).normal(0.0, 0.2, 6)
    simulate(s.plant, y0, 30.0, inputs=tr.inputs, options=SimOptions(eb_mode="static"))
    assert len(flags) >= 2 and all(g is None and not on for g, on in flags)


@needs_shim
def test_fused_attempt_failure_is_the_solvers(system):
    """An attempt failure inside the fused steps (a state whose forces overflow: the step
    collapses) is left uncommitted and reported as ``Dop853.step`` reports it: the same message
    and right-hand side count; the solver stays at the last accepted step."""
    s, tr = system
    out = []
    for fused in (False, True):
        run = _Run(("static", 0.0))
        solver, be = _solver(s.plant, tr.inputs, run, tr.y0, True)
        solver.y = solver.y.copy()
        solver.y[7] = 1e200  # a rate whose forces overflow
        calls, t0 = be.calls, solver.t
        if fused:
            fs = compiled.FusedSteps(
                solver.fun.compiled, [1.5, 0.02, 3.1, 0, 0, 0, 0, 0], False, 100, 1e-9, 0.01, 99
            )
            got = fs.take(solver, run.mode, 1.0, (1.0, 1.0, 1.0), 0, 0, 1400.0, True)
            n, (status, code, h_abs) = got[0], got[1]
            msg = solver.failure_message(code, solver.t, h_abs)
            assert (n, status) == (0, 2)
        else:
            msg = solver.step()
        out.append((msg, be.calls - calls, solver.t == t0))
    assert out[0] == out[1] and ("non-finite" in out[0][0] or "collapsed" in out[0][0])


@needs_shim
def test_runs_probe_through_the_compiled_rhs(system, monkeypatch):
    """A stick-slip case's switching-function probes and root search go through the compiled
    right-hand side (none falls back to the plant's), and the AOT build in use exports it."""
    from boomdyn.base import jit

    if jit.aot_in_use():  # the probes' right-hand sides and a declined step's stages
        assert jit.aot_exported(compiled._rhs) and jit.aot_exported(compiled._rk_stages)
        assert jit.aot_exported(compiled._probes) and jit.aot_exported(compiled._sw_root)
    taken = {"f12x": [], "f12x_on": [], "sw_root": []}
    for name, fn in [(k, getattr(compiled.CompiledStages, k)) for k in taken]:

        def counted(self, *args, fn=fn, name=name):
            out = fn(self, *args)
            taken[name].append(out is not None)
            return out

        monkeypatch.setattr(compiled.CompiledStages, name, counted)
    sc = load_scenario("fig5b")
    _run(system, sc, sc.cases[-1])
    assert len(taken["f12x"]) >= 10 and all(taken["f12x"])  # the searches: sw_root
    assert len(taken["f12x_on"]) >= 1 and all(taken["f12x_on"])
    assert len(taken["sw_root"]) >= 5 and all(taken["sw_root"])


def _attempted(s, tr, mode, method, y0, h_abs, on, t0=0.0):
    """One step from (t0, y0) with first step h_abs: the solver's state, count, cache and
    message."""
    run = _Run(mode)
    solver, be = _solver(s.plant, tr.inputs, run, y0, on, method, t0)
    solver.h_abs = h_abs
    taken = []
    if on:  # the compiled attempts, and nothing else, made the step
        step = solver._compiled.step
        solver._compiled.step = lambda *a: taken.append(step(*a)) or taken[-1]
    calls = be.calls
    msg = solver.step()
    assert [x is not None for x in taken] == ([True] if on else [])
    c = run.cache
    state = [solver.status, msg, solver.t, solver.h_abs, solver.h_previous, be.calls - calls]
    if solver.status != "failed":
        state += [solver.t_old, solver.y.tobytes(), solver.f.tobytes(), solver.K.tobytes()]
    return state + [repr(c.get("t")), repr(c.get("f12x")), c["y"].tobytes(), c["dy"].tobytes()]


@needs_shim
@pytest.mark.parametrize("method", [Dop853, Rk45])
@pytest.mark.parametrize("mode", [("static", 0.0), ("moving", 1.0)])
def test_attempts_bit_for_bit(system, method, mode):
    """The compiled attempts of a step (``CompiledStages.step``) against the Python ones: from
    random states with first steps from 1e-4 s to 30 s (rejected attempts, a step cut at the
    bound), and a state with a NaN (attempts shrinking to the collapse at t = 0, to the
    non-finite failure at t = 1000 s): the same state, step sizes, counts, cache and message;
    a numpy-float step is the Python loop's (its type stays in the solver's state)."""
    s, tr = system
    rng = np.random.default_rng(5)
    rejected = 0
    for h_abs in (1e-4, 0.05, 2.0, 30.0):
        y0 = tr.y0 + rng.normal(scale=0.02, size=12)
        want = _attempted(s, tr, mode, method, y0, h_abs, False)
        assert _attempted(s, tr, mode, method, y0, h_abs, True) == want
        rejected += want[5] > (12 if method is Dop853 else 6)  # calls: one attempt's stages
    assert rejected >= 1  # some attempts were rejected
    run = _Run(mode)
    solver, _ = _solver(s.plant, tr.inputs, run, tr.y0, True, method)
    assert solver._compiled.step(solver, 0.0, tr.y0, np.float64(0.05), 1e-10) is None
    bad = tr.y0.copy()
    bad[3] = np.nan
    want = _attempted(s, tr, mode, method, bad, 0.05, False)
    assert want[0] == "failed" and "collapsed" in want[1]  # shrunk by 10 until below 1e-10 s
    assert _attempted(s, tr, mode, method, bad, 0.05, True) == want
    # at t = 1000 s the shrinking stops at 1e-9 t: the non-finite failure
    want = _attempted(s, tr, mode, method, bad, 0.05, False, t0=1000.0)
    assert want[0] == "failed" and "non-finite" in want[1]
    assert _attempted(s, tr, mode, method, bad, 0.05, True, t0=1000.0) == want


@needs_shim
def test_a_declined_step_runs_its_stages_compiled(system, monkeypatch):
    """A step the compiled attempts leave to Python (a numpy-float step size) still takes its
    stages compiled, bit for bit as the Python stage loop."""
    s, tr = system
    out, taken = [], []
    original = compiled.CompiledStages.stages

    def counted(self, *a):
        got = original(self, *a)
        taken.append(got is not None)
        return got

    monkeypatch.setattr(compiled.CompiledStages, "stages", counted)
    y0 = tr.y0 + np.random.default_rng(2).normal(scale=0.02, size=12)
    for on in (False, True):
        run = _Run(("moving", 1.0))
        solver, be = _solver(s.plant, tr.inputs, run, y0, on)
        solver.h_abs = np.float64(2.0)  # rejected attempts too
        calls = be.calls
        assert solver.step() is None
        out.append([solver.y.tobytes(), repr(solver.t), repr(solver.h_abs), be.calls - calls])
    assert out[0] == out[1] and type(solver.h_abs) is np.float64
    assert len(taken) > 1 and all(taken)


@needs_shim
def test_runs_step_through_the_compiled_attempts(system, monkeypatch):
    """Every step of a stick-slip case (DOP853) and of an ALAS case (RK45, slewing commands) is
    attempted compiled: none falls back to the Python loop."""
    taken, original = [], compiled.CompiledStages.step

    def counted(self, *a):
        out = original(self, *a)
        taken.append(out is not None)
        return out

    monkeypatch.setattr(compiled.CompiledStages, "step", counted)
    for name, case in (("fig5b", -1), ("fig7", -1)):
        sc = load_scenario(name)
        _run(system, sc, sc.cases[case])
    assert len(taken) > 200 and all(taken)


class _OwnRhs(PinocchioBackend):
    def rhs(self, t, y, mode, inputs, dy):
        return super().rhs(t, y, mode, inputs, dy)


class _OwnFext(AeroSource):
    def fill_fext(self, model, l, u6, inputs, t=0.0):
        super().fill_fext(model, l, u6, inputs, t)


@needs_shim
def test_declines_where_it_may_not_stand_in(system):
    s, tr = system
    plant, inputs = s.plant, tr.inputs
    run = _Run(("moving", 1.0))
    assert compiled.compiled_stages(plant, lambda: run.mode, inputs, run.cache) is not None
    # a wind, another input dtype, augmentation gains of another type
    assert compiled.compiled_stages(plant, lambda: run.mode, inputs.copy(wind=object()), {}) is None
    odd = inputs.copy()
    odd.u = odd.u.astype(np.float32)
    assert compiled.bound_arguments(plant.impl, odd) is None
    assert compiled.bound_arguments(plant.impl, inputs.copy(augmentation=[1, 2, 3, 4, 5])) is None
    # a backend overriding rhs; a plant whose rhs was replaced
    own = _OwnRhs(plant.impl.model, plant.impl.aero)
    assert compiled.bound_arguments(own, inputs) is None
    saved = plant.rhs
    try:
        plant.rhs = lambda *a: saved(*a)
        assert compiled.compiled_stages(plant, lambda: run.mode, inputs, run.cache) is None
    finally:
        plant.rhs = saved
    # a source overriding fill_fext
    be = plant.impl
    aero = be.aero
    try:
        be.aero = _OwnFext.__new__(_OwnFext)
        be.aero.__dict__.update(aero.__dict__)
        assert compiled.bound_arguments(be, inputs) is None
    finally:
        be.aero = aero


@needs_shim
def test_stages_hand_back_on_another_mode_or_source(system):
    """A mode the loops do not know, or a source swapped after binding: the Python loop's turn
    (which then raises or rebinds as it always did)."""
    s, tr = system
    run = _Run(("moving", 1.0))
    stages = compiled.compiled_stages(s.plant, lambda: run.mode, tr.inputs, run.cache)
    solver, _ = _solver(s.plant, tr.inputs, run, tr.y0, False)
    run.mode = ("sliding", 1.0)
    assert stages.stages(solver, 0.0, tr.y0.copy(), 1e-3) is None
    assert stages.dense(solver) is False
    run.mode = ("moving", 1.0)
    be = s.plant.impl
    aero = be.aero
    try:
        be.aero = AeroSource(s.config, s.model.geometry)
        assert stages.stages(solver, 0.0, tr.y0.copy(), 1e-3) is None
    finally:
        be.aero = aero


@needs_shim
def test_sample_loads_mark_refused_modes_as_the_python_loop(system, python_loops):
    """Samples whose mode the right-hand side refuses (an unknown state, a direction that is no
    number) are left to the caller (False), as by the Python loop; the others agree bit for
    bit, NaN states included."""
    s, tr = system
    be = s.plant.impl
    rng = np.random.default_rng(3)
    n = 12
    Y = tr.y0 + rng.normal(scale=0.02, size=(n, 12))
    Y[4] = np.nan
    modes = [("static", 0.0), ("moving", 1.0), ("moving", -1.0)] * 4
    modes[2], modes[5], modes[7] = ("sliding", 1.0), ("moving", "up"), ("moving",)
    out = []
    for on in (False, True):
        python_loops(on)
        out.append(_sample_loads(be, tr.inputs, Y, modes))
    assert out[0] == out[1]
    assert out[0][0].count(False) == 3  # the refused modes


def test_off_without_a_build(monkeypatch):
    """No shim (none built, or one that does not load): the Python loops, nothing else."""
    monkeypatch.setattr(native, "_LOADED", [None])
    monkeypatch.setattr(compiled, "_AVAILABLE", [])
    assert not compiled.available()
    s = System.build()
    tr = trim(s)
    assert compiled.bound_arguments(s.plant.impl, tr.inputs) is None
    with pytest.raises(RuntimeError, match="not built"):
        native.bind(None, None, None)


def test_identity_follows_the_libraries_and_the_source(monkeypatch, tmp_path):
    """A reinstalled Pinocchio (another size or time of its library) or another shim source is
    another build: a stale shim is never loaded."""
    libs = [tmp_path / "libpinocchio_default.so", tmp_path / "libboost_python.so"]
    for f in libs:
        f.write_bytes(b"x")
    monkeypatch.setattr(native, "_libraries", lambda prefix: libs)
    a = native.identity()
    libs[0].write_bytes(b"xy")
    b = native.identity()
    src = tmp_path / "pinshim.cpp"
    src.write_bytes(native.SOURCE.read_bytes() + b"\n")
    monkeypatch.setattr(native, "SOURCE", src)
    c = native.identity()
    assert len({a, b, c}) == 3
    libs[1].unlink()
    assert native.identity() is None


@needs_shim
def test_context_holds_its_objects_and_is_freed_with_the_last_reference():
    """The context keeps the model, data and forces alive while it lives, and lets them go with
    it (no reference kept by the extension: a backend built per case leaks nothing)."""
    import gc
    import sys
    import weakref

    s = System.build()
    m = s.plant.impl.model
    before = [sys.getrefcount(o) for o in (m.model, m.data, m._fext)]
    ctx, addr = native.bind(m.model, m.data, m._fext)
    assert addr > 0 and native.load().address(ctx) == addr
    assert [sys.getrefcount(o) for o in (m.model, m.data, m._fext)] == [n + 1 for n in before]
    del ctx
    gc.collect()
    assert [sys.getrefcount(o) for o in (m.model, m.data, m._fext)] == before
    with pytest.raises((TypeError, ValueError)):
        native.load().address(object())
    # a backend with its context goes away whole
    s2 = System.build()
    tr = trim(s2)
    assert compiled.bound_arguments(s2.plant.impl, tr.inputs) is not None
    ref = weakref.ref(s2.plant.impl.model)
    del s2, tr
    gc.collect()
    assert ref() is None


@needs_shim
def test_bind_refuses_other_objects(system):
    s, _ = system
    m = s.plant.impl.model
    with pytest.raises(TypeError, match="pinocchio Model"):
        native.bind(m.data, m.model, m._fext)
    import pinocchio as pin

    short = pin.StdVec_Force()
    short.append(pin.Force.Zero())
    with pytest.raises(ValueError, match="one force per joint"):
        native.bind(m.model, m.data, short)


def test_auto_build_when_turned_off_says_so(monkeypatch, capsys):
    monkeypatch.setattr(native, "_DISABLED", True)
    assert native.main(["--auto"]) == 0
    assert "BOOMDYN_NO_NATIVE" in capsys.readouterr().err
    assert native.main([]) == 1


@needs_shim
def test_stages_hold_their_context(system):
    """The stages keep the shim's context alive: the backend dropping or replacing its own
    (``be._shim``) leaves the stages' valid, not dangling."""
    import gc

    s, tr = system
    run = _Run(("moving", 1.0))
    solver, be = _solver(s.plant, tr.inputs, run, tr.y0.copy(), True)
    assert solver.step() is None
    saved = be._shim
    try:
        be._shim = None
        gc.collect()
        assert solver.step() is None  # was a use after free (segfault) with the address alone
    finally:
        be._shim = saved


@needs_shim
@pytest.mark.parametrize(
    "mode", [("static", None), ("static",), ("static", "up"), ("moving", "1"), ("moving", True)]
)
def test_modes_of_other_types_behave_as_the_python_loop(system, python_loops, mode):
    """A static mode with any direction (or none) and a moving one whose direction is not a
    plain int or float: the sample loads and a step do what the Python loops do (the same
    valid samples and numbers, the same exception), by leaving them the work."""
    s, tr = system
    be = s.plant.impl
    n = 4
    Y = np.tile(tr.y0, (n, 1))
    modes = [mode, ("static", 0.0), ("moving", 1.0), mode]
    out = []
    for on in (False, True):
        python_loops(on)
        loads = _sample_loads(be, tr.inputs, Y, modes)
        run = _Run(mode)
        try:  # the solver's first right-hand side (f0) is already the Python one's
            solver, _ = _solver(s.plant, tr.inputs, run, tr.y0.copy(), False)
            if on:
                solver._compiled = compiled.compiled_stages(
                    s.plant, lambda run=run: run.mode, tr.inputs, run.cache
                )
            step = (solver.step(), solver.y.tobytes())
        except Exception as exc:  # noqa: BLE001 - compared, whatever it is
            step = (type(exc), str(exc))
        out.append((loads, step))
    assert out[0] == out[1]


@needs_shim
def test_source_removed_mid_run_hands_back(system):
    s, tr = system
    run = _Run(("moving", 1.0))
    stages = compiled.compiled_stages(s.plant, lambda: run.mode, tr.inputs, run.cache)
    solver, be = _solver(s.plant, tr.inputs, run, tr.y0.copy(), False)
    aero = be.aero
    try:
        be.aero = None
        assert stages.stages(solver, 0.0, tr.y0.copy(), 1e-3) is None
        assert stages.dense(solver) is False
    finally:
        be.aero = aero


def _shim_probe(tmp_path, body: bytes, record: bool):
    """A fresh interpreter with a shim folder holding ``body`` under the build's name (and an
    install record of the real build if ``record``): what loads, without touching the cache."""
    import json
    import os
    import subprocess
    import sys

    ident = native.identity()
    d = tmp_path / "native"
    d.mkdir()
    name = native.build_path(ident).name
    (d / name).write_bytes(body)
    if record:
        real = native.build_path(ident)
        (d / (name + ".json")).write_text(real.with_name(real.name + ".json").read_text())
    env = dict(os.environ, BOOMDYN_NATIVE_DIR=str(d), BOOMDYN_AOT_DIR=str(tmp_path / "aot"))
    code = (
        "import json; from boomdyn.base import native; from boomdyn.sim import compiled\n"
        "print(json.dumps([native.find() is not None, compiled.available()]))"
    )
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    return p.returncode, (json.loads(p.stdout.strip().splitlines()[-1]) if p.stdout else None)


@needs_shim
def test_a_torn_or_unrecorded_shim_is_never_loaded(tmp_path):
    """A truncated shim file (the dynamic loader dies of a bus error on one), or one without
    its install record: not found, the Python loops run, the process lives."""
    real = native.build_path(native.identity()).read_bytes()
    for i, (body, record) in enumerate(((real[:4096], True), (real, False), (b"x" * 64, True))):
        sub = tmp_path / str(i)
        sub.mkdir()
        assert _shim_probe(sub, body, record) == (0, [False, False]), i
    ok = tmp_path / "ok"
    ok.mkdir()
    assert _shim_probe(ok, real, True) == (0, [True, True])  # the real one, copied: found


_COUNTING_CHECK = """
import sys
from dataclasses import replace
from boomdyn.analysis.trim import trim
from boomdyn.base import jit
from boomdyn.sim.system import System
from boomdyn.study.runner import run_case
from boomdyn.study.scenario import load_scenario
s = System.build(); tr = trim(s); sc = load_scenario("fig5b")
sc = replace(sc, horizon=0.3)
run_case(s, tr, sc, sc.cases[-1])
bad, n = [], 0
for fn in jit.KERNELS.values():
    borrow = getattr(fn, "__boomdyn_borrowing__", False)
    for cres in jit.jit_dispatcher(fn).overloads.values():
        n += 1
        if cres.target_context.enable_nrt is borrow:
            bad.append(fn.__qualname__)
print(n, *bad)
"""


@needs_shim  # the loops call the shim's functions: without it they do not compile at all
def test_loops_compile_without_reference_counting(tmp_path):
    """The loops around the right-hand side, the right-hand side and the aerodynamics kernels
    it calls are compiled without numba's reference counting (``jit.borrowing``: no atomic
    increment and decrement per array argument of every call they make); every other kernel,
    the entries called from Python included, with it, also where a borrowing kernel is the
    first to compile it (numba would let it inherit the caller's setting). The compiled code's
    setting is checked in a fresh interpreter on an empty numba cache (a kernel loaded from the
    cache reports its caller's), once (not again in the kernel tests' JIT run)."""
    import os
    import subprocess
    import sys

    from boomdyn.base.jit import KERNELS

    marked = {
        compiled._right_hand_side, compiled._stages_loop, compiled._attempts_loop,
        compiled._dense_loop, compiled._sample_loop, compiled._coupled_kernel,
        compiled._coupled_kernel_fused, compiled._assemble_static,
    }  # fmt: skip
    marked = {getattr(k, "__boomdyn_kernel__", k) for k in marked}
    borrowing = {fn for fn in KERNELS.values() if getattr(fn, "__boomdyn_borrowing__", False)}
    assert marked <= borrowing
    for fn in KERNELS.values():
        assert jit.jit_dispatcher(fn).targetoptions["_nrt"] is (fn not in borrowing), fn
    if not jit.aot_in_use() or not native.available():
        pytest.skip("checked once, in the run with the AOT build and the shim")
    env = {**os.environ, "BOOMDYN_NO_AOT": "1", "NUMBA_CACHE_DIR": str(tmp_path / "nb")}
    out = subprocess.run(
        [sys.executable, "-c", _COUNTING_CHECK], env=env, capture_output=True, text=True
    )
    n, *bad = out.stdout.split() or ["0"]
    assert int(n) > len(marked) and not bad, (bad, out.stderr[-2000:])


def test_numba_cache_follows_the_source_tree(tmp_path):
    """numba's on-disk cache lives in a folder of the source tree's identity (a caller cached
    before an edit of a callee in another file is never reused), the caches of other trees
    beyond the newest three are removed, and a NUMBA_CACHE_DIR the user set is kept."""
    import os
    import subprocess
    import sys
    import time

    others = tmp_path / "numba"
    old = [f"{i:016x}" for i in range(5)]  # boomdyn's caches of five other trees
    for i, name in enumerate(old):
        (others / name).mkdir(parents=True)
        (others / name / jit.NUMBA_CACHE_MARK).touch()
        os.utime(others / name, (time.time() - 1000 * (i + 1),) * 2)
    code = (
        "import os; from boomdyn.base import jit; jit.prepare_numba(); "
        "print(os.environ.get('NUMBA_CACHE_DIR'), jit.source_hash())"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["BOOMDYN_AOT_DIR"] = str(tmp_path)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    where, digest = out.stdout.split()
    assert where == str(others / digest)
    assert sorted(p.name for p in others.iterdir()) == sorted([*old[:3], digest])
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split()[0] == str(tmp_path / "mine")
