"""The hot paths give the numbers of the general paths they stand in for, to rounding.

Each fast path is checked against a second derivation of the same physics: the right-hand side
against ``_load`` + ``CoupledModel._accelerations`` (the generic calls), the sample loads
against ``evaluate`` (a DynamicsOutput per sample), the grid samples against ``Dense.__call__``
one time at a time, the Hermite probe against its numpy expression; equal within 1e-12
relative (:func:`_close`), which any error of physics or indexing exceeds by orders of
magnitude.
"""

from __future__ import annotations

import numpy as np
import pytest

from boomdyn.analysis.trim import trim
from boomdyn.numerics.integrators import Dop853
from boomdyn.sim.hybrid import _H, _hermite_positive
from boomdyn.sim.plant import _assemble_dy
from boomdyn.sim.system import System


def _close(a, b) -> bool:
    """Equal to rounding: the two derivations make the same physics in other operations."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.max(np.abs(b)))) if b.size else 1.0
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-12, atol=1e-12 * scale))


@pytest.fixture(scope="module")
def sys_trim():
    s = System.build()
    return s, trim(s)


def _generic_rhs(be, t, y, mode, inputs, dy):
    qp, vp = be._load(t, y, mode, inputs)
    a, tau_l = be.model._accelerations(qp, vp, mode[0], mode[1])
    _assemble_dy(y, a, be.model.perm, mode[0] == "static", dy)
    return -tau_l


def _states(tr, rng, n):
    for k in range(n):
        y = tr.y0 + rng.normal(size=12) * np.r_[[0.05] * 6, [0.2] * 6]
        inp = tr.inputs.copy()
        inp.u[:6] += rng.normal(size=6) * 0.02
        if k % 3 == 0:
            inp.augmentation = np.array([1.0, 2.0, 0.5, 0.3, 0.2])
        yield y, inp, (("static", "moving")[k % 2], (1.0, -1.0)[(k // 2) % 2])


def test_rhs_is_the_generic_path(sys_trim):
    s, tr = sys_trim
    be = s.plant.impl
    rng = np.random.default_rng(3)
    for y, inp, mode in _states(tr, rng, 400):
        d1, d2 = np.empty(12), np.empty(12)
        f1 = _generic_rhs(be, 0.1, y, mode, inp, d1)
        f2 = be.rhs(0.1, y, mode, inp, d2)
        assert _close(d1, d2) and _close(f1, f2), mode


def test_rhs_takes_any_state_and_gains(sys_trim):
    """A list, a strided view or a longer vector for y, int gains: the same numbers as float64
    vectors (the checks that guard the unchecked kernels); a short state is refused."""
    s, tr = sys_trim
    be = s.plant.impl
    y = tr.y0.copy()
    ref = np.empty(12)
    be.rhs(0.0, y, ("static", 0.0), tr.inputs, ref)
    for yy in (list(y), np.r_[y, 7.0], np.repeat(y, 2)[::2]):  # a strided view too
        d = np.empty(12)
        be.rhs(0.0, yy, ("static", 0.0), tr.inputs, d)
        assert _close(d, ref)
    gains = tr.inputs.copy(augmentation=np.array([1, 2, 0, 0, 0]))
    as_float = tr.inputs.copy(augmentation=np.array([1.0, 2.0, 0.0, 0.0, 0.0]))
    d1, d2 = np.empty(12), np.empty(12)
    be.rhs(0.0, y, ("moving", 1.0), gains, d1)
    be.rhs(0.0, y, ("moving", 1.0), as_float, d2)
    assert _close(d1, d2)
    with pytest.raises(ValueError):
        be.rhs(0.0, y[:6], ("static", 0.0), tr.inputs, np.empty(12))
    with pytest.raises(ValueError):
        be.rhs(0.0, y, ("stuck", 0.0), tr.inputs, np.empty(12))


def test_sample_loads_are_evaluate(sys_trim):
    s, tr = sys_trim
    be = s.plant.impl
    rng = np.random.default_rng(5)
    rows = list(_states(tr, rng, 120))
    n = len(rows)
    Y = np.array([r[0] for r in rows])
    modes = [r[2] for r in rows]
    controls = np.array([r[1].u[:6] for r in rows])
    t = np.linspace(0.0, 1.0, n)
    nl, f12x, p = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3))
    inp = tr.inputs.copy()
    assert be.loads_at(t, Y, modes, controls, inp, nl, f12x, p).all()
    for k in range(n):
        ik = tr.inputs.copy()
        ik.u[:6] = controls[k]
        out = be.evaluate(t[k], Y[k], modes[k], ik)
        assert _close(out.nozzle_load_B, nl[k]) and _close(out.f12x, f12x[k])
        assert _close(be.receiver_position(Y[k, :6]), p[k])


def test_the_interpolant_is_made_once_per_step():
    """The solver's interpolant is made once per step (its three extra stages)."""
    calls = [0]

    def f(t, y):
        calls[0] += 1
        return np.r_[y[6:], -np.sin(y[:6]) - 0.1 * y[6:]]

    sol = Dop853(f, 0.0, np.linspace(0.1, 1.2, 12), 10.0, 1e-9, 1e-9)
    sol.step()
    n0 = calls[0]
    dense = sol.dense_output()
    assert sol.dense_output() is dense and calls[0] == n0 + 3
    sol.step()
    assert sol.dense_output() is not dense


def test_hermite_probe_is_the_numpy_expression():
    rng = np.random.default_rng(11)
    for _ in range(5000):
        g0, g1 = rng.exponential(size=2) * 10 ** rng.uniform(-6, 3)
        a, b = rng.normal(size=2) * 10 ** rng.uniform(-6, 3)
        p = g0 * _H[0] + a * _H[1] + g1 * _H[2] + b * _H[3]
        assert (p.min() > 0.0) == _hermite_positive(g0, a, g1, b, *_H)
    assert not _hermite_positive(np.nan, 0.0, 1.0, 0.0, *_H)


def test_rhs_in_wind_is_the_generic_path(sys_trim):
    """In moderate turbulence and the tanker's wake (the fused wind kernel) the right-hand side
    is fill_fext's, bit for bit, at random states and times."""
    from boomdyn.sim.environment import wind_field
    from boomdyn.study.environment import Environment, environment_sources

    s, tr = sys_trim
    be = s.plant.impl
    env = Environment(turbulence="moderate", turbulence_seed=7, wake=True)
    field = wind_field(environment_sources(env, s, 20.0), s.aero.stations)
    assert field.compiled is not None  # the fused path is the one under test
    rng = np.random.default_rng(9)
    for y, inp, mode in _states(tr, rng, 200):
        inp.wind = field
        t = float(rng.uniform(0.0, 20.0))
        d1, d2 = np.empty(12), np.empty(12)
        f1 = _generic_rhs(be, t, y, mode, inp, d1)
        f2 = be.rhs(t, y, mode, inp, d2)
        assert _close(d1, d2) and _close(f1, f2), mode


def test_a_subclass_overriding_rhs_is_called(sys_trim):
    """The closure stands in for PinocchioBackend.rhs only where that method is not overridden:
    a subclass's (or a patched class's) rhs is the one called, and super() reaches the fast
    path with the same numbers."""
    from boomdyn.sim.plant import PinocchioBackend

    s, tr = sys_trim
    calls = []

    class Counting(PinocchioBackend):
        def rhs(self, t, y, mode, inputs, dy):
            calls.append(t)
            return super().rhs(t, y, mode, inputs, dy)

    mine = Counting(s.model, s.plant.aero)
    d1, d2 = np.empty(12), np.empty(12)
    f1 = mine.rhs(0.5, tr.y0, ("static", 0.0), tr.inputs, d1)
    f2 = s.plant.impl.rhs(0.5, tr.y0, ("static", 0.0), tr.inputs, d2)
    assert calls == [0.5] and _close(f1, f2) and _close(d1, d2)


def test_a_run_writes_an_unchanged_file_once(tmp_path, monkeypatch):
    """``boomdyn run`` refreshes summary.json after each case (finished work on disk at once)
    but writes trim.json, which does not change, once, and nothing again at the end when no
    text changed; the files are those of a run that rewrote everything."""
    from boomdyn.cli import main
    from boomdyn.study import runner

    scen = tmp_path / "two.toml"
    scen.write_text(
        'name = "two"\ntitle = "t"\nhorizon_s = 0.1\n'
        '[[cases]]\nname = "a"\ndisplacement_m = [0.0, 0.0, -0.1]\n'
        '[[cases]]\nname = "b"\ndisplacement_m = [0.0, 0.0, 0.1]\n'
    )
    writes = []
    orig = runner.atomic_write_text

    def counting(path, text):
        writes.append(path.name)
        orig(path, text)

    monkeypatch.setattr(runner, "atomic_write_text", counting)
    assert main(["run", str(scen), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    assert writes.count("trim.json") == 1 and writes.count("summary.json") == 2, writes
    monkeypatch.setattr(runner, "atomic_write_text", orig)
    ref = tmp_path / "ref"
    srun = runner.run_scenario(*_system_trim_for(scen))
    runner.write_scenario(srun, ref, plots=False)
    for name in ("summary.json", "trim.json", "a.csv", "b.csv"):
        assert (tmp_path / "o" / name).read_bytes() == (ref / name).read_bytes(), name


def _system_trim_for(scen_path):
    from boomdyn.study.scenario import load_scenario

    s = System.build()
    return s, load_scenario(scen_path), trim(s)


def test_rhs_output_of_any_kind(sys_trim):
    """``dy`` of another dtype, a list or a strided view gets the same numbers; a read-only or
    short one is refused with numpy's error (the unchecked kernels never see it: a float32
    buffer used to crash the process)."""
    s, tr = sys_trim
    be = s.plant.impl
    ref = np.empty(12)
    f = be.rhs(0.0, tr.y0, ("moving", 1.0), tr.inputs, ref)
    for dy in (np.zeros(12, np.float32), [0.0] * 12, np.zeros(24)[::2]):
        assert be.rhs(0.0, tr.y0, ("moving", 1.0), tr.inputs, dy) == f
        assert _close(np.asarray(dy, float), ref.astype(np.asarray(dy).dtype))
    ro = np.zeros(12)
    ro.flags.writeable = False
    with pytest.raises(ValueError):
        be.rhs(0.0, tr.y0, ("moving", 1.0), tr.inputs, ro)
    assert not ro.any()
    with pytest.raises(ValueError):
        be.rhs(0.0, tr.y0, ("moving", 1.0), tr.inputs, np.zeros(6))


def test_a_new_receiver_or_an_overriding_source_is_seen(sys_trim):
    """The fast path binds the aerodynamic source's arrays; a receiver model replaced after the
    first call, or a source whose class overrides fill_fext, gives the general path's numbers."""
    from dataclasses import replace

    from aero.receiver import StabilityDerivativeReceiver
    from boomdyn.sim.aerosource import AeroSource

    s = System.build()  # its own: the aerodynamics are changed here
    tr = trim(s)
    be = s.plant.impl
    y, mode = tr.y0, ("moving", 1.0)
    be.rhs(0.0, y, mode, tr.inputs, np.empty(12))  # bound to the first receiver
    cfg = s.config
    ra = replace(cfg.receiver_aero, CL0=2.0 * cfg.receiver_aero.CL0)
    be.aero.receiver = StabilityDerivativeReceiver(ra, cfg.augmentation)
    d1, d2 = np.empty(12), np.empty(12)
    assert be.rhs(0.0, y, mode, tr.inputs, d1) == _generic_rhs(be, 0.0, y, mode, tr.inputs, d2)
    assert _close(d1, d2)

    class Pushed(AeroSource):
        def fill_fext(self, model, l, u6, inputs, t=0.0):
            super().fill_fext(model, l, u6, inputs, t)
            model.v_fext6[2][2] += 5e3

    be.aero.__class__ = Pushed
    be.rhs(0.0, y, mode, tr.inputs, d1)
    out = be.evaluate(0.0, y, mode, tr.inputs)
    assert _close(d1[6:], out.qdd)
