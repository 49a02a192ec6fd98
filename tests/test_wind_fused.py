"""The fused compiled wind path (turbulence + wake, one kernel) gives the numbers of the general
path (WindField.wind_T summing the sources, then the coupled wind kernel), to rounding."""

import numpy as np
import pytest

from boomdyn.analysis.trim import trim
from boomdyn.sim.environment import wind_field
from boomdyn.sim.system import System
from boomdyn.study.environment import Environment, environment_sources


def _close(a, b) -> bool:
    """Equal to rounding: the two derivations make the same physics in other operations."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.max(np.abs(b)))) if b.size else 1.0
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-12, atol=1e-12 * scale))


@pytest.fixture(scope="module")
def setup():
    s = System.build()
    return s, trim(s)


@pytest.mark.parametrize(
    "env",
    [
        Environment(turbulence="moderate", turbulence_seed=1, wake=True),
        Environment(turbulence="severe", turbulence_seed=3, wake=False),
        Environment(wake=True),
    ],
)
def test_fused_equals_general(setup, env):
    s, tr = setup
    field = wind_field(environment_sources(env, s, 20.0), s.aero.stations)
    assert field.compiled is not None  # the fused path is the one taken
    general = wind_field(list(field.sources), s.aero.stations)
    general.compiled = None  # force the general path: sum of sources, then the wind kernel
    rng = np.random.default_rng(7)
    for k in range(5):
        y = np.r_[tr.q + rng.normal(0, 0.05, 6), rng.normal(0, 0.3, 6)]
        t = 0.37 * k
        out = []
        for f in (field, general):
            dy = np.empty(12)
            f12 = s.plant.rhs(t, y, ("moving", 1.0), tr.inputs.copy(wind=f), dy)
            out.append((dy.copy(), f12, s.aero._p_TR.copy()))
        (dy1, f1, p1), (dy2, f2, p2) = out
        assert _close(dy1, dy2) and _close(f1, f2) and _close(p1, p2)
        # and the wind itself: the fused kernel's W equals the sources' sum at the same points
        assert _close(s.aero._W, general.wind_T(t, s.aero._P.copy()))


def test_a_subclass_with_its_own_wind_takes_the_general_path(setup):
    """A user's subclass of the turbulence source that changes its wind must not get the fused
    kernel, which would compute the parent's wind instead."""
    s, _ = setup
    (turb,) = environment_sources(Environment(turbulence="light", turbulence_seed=2), s, 20.0)

    class Doubled(type(turb)):
        def wind_T(self, t, p_T):
            return 2.0 * super().wind_T(t, p_T)

    doubled = Doubled.__new__(Doubled)
    doubled.__dict__.update(turb.__dict__)
    assert wind_field([turb], s.aero.stations).compiled is not None
    assert wind_field([doubled], s.aero.stations).compiled is None
