"""Controller and wind plug-ins (issue 14): user-written sources and controllers run without an
edit to boomdyn/sim, and their effects match hand calculations."""

import math

import numpy as np
import pytest

import boomdyn
from boomdyn.control.alas import load_alas
from boomdyn.dynamics.kinematics import I_L
from boomdyn.sim.environment import WindField
from boomdyn.sim.protocols import CHANNELS, ContinuousController, SampledController, WindSource
from boomdyn.sim.simulate import SimOptions, simulate


# ---------------------------------------------------------------- wind: a user's source
class SteadyVerticalGust:
    """A steady vertical gust field (the user's ~15 lines): air moving down (+z_T) at w_m_s
    everywhere, plus an optional spanwise gradient dw/dy [1/s]."""

    def __init__(self, w_m_s=0.0, dw_dy=0.0):
        self.w, self.dw_dy = w_m_s, dw_dy

    def wind_T(self, t, p_T):
        out = np.zeros_like(p_T)
        out[:, 2] = self.w + self.dw_dy * p_T[:, 1]
        return out


def _receiver_wrench_R(system, tr, wind):
    """Receiver aerodynamic force [N] and moment about its centre of mass [N m], S_R, at the
    trim state, augmentation off (bare airframe), from the plant as the integrator calls it."""
    plant, model = system.plant, system.model
    field = WindField([wind], system.aero.stations) if wind is not None else None
    inp = tr.inputs.copy(augmentation=np.zeros(5), wind=field)
    plant.evaluate(0.0, tr.y0, ("static", 0.0), inp)
    f = np.array(model.v_fext6[2])  # receiver joint frame: S_R axes, moment about the nozzle
    F, M_N = f[:3], f[3:]
    r = np.asarray(model.geometry.p_NR_R)
    return F, M_N - np.cross(r, F)


def test_wind_source_satisfies_protocol():
    assert isinstance(SteadyVerticalGust(), WindSource)


def test_vertical_gust_changes_lift_as_the_induced_angle_predicts(system, tr):
    """A downdraft W lowers the receiver's angle of attack by atan(W/V) (the air velocity
    relative to the receiver turns by it), so the lift falls by qbar S CLa dalpha. The lift is
    the aerodynamic force normal to the relative wind: L = (Fx - T) sin a - Fz cos a."""
    ra, aero = system.config.receiver_aero, system.aero
    V, rho, W = aero.speed, aero.rho, 2.0
    T = tr.inputs.receiver_thrust
    a0 = tr.alpha
    da = -math.atan2(W, V)  # hand calculation: receiver level relative to the free stream
    F0, _ = _receiver_wrench_R(system, tr, None)
    F1, _ = _receiver_wrench_R(system, tr, SteadyVerticalGust(W))

    def lift(F, a):
        return (F[0] - T) * math.sin(a) - F[2] * math.cos(a)

    qbar1 = 0.5 * rho * (V * V + W * W)
    dL_hand = qbar1 * ra.S * ra.CLa * da + (qbar1 - 0.5 * rho * V * V) * ra.S * (
        ra.CL0 + ra.CLa * a0 + ra.CLde * tr.inputs.receiver_elevator
    )
    dL = lift(F1, a0 + da) - lift(F0, a0)
    assert dL < 0  # a downdraft unloads the wing
    # the receiver's pitch relative to the free stream is its trim alpha within ~1e-3 rad (the
    # trim's pitch-rate-free state); the rest is exact: 1 % covers that small misalignment
    print("DL", dL, dL_hand, dL / dL_hand - 1)
    assert dL == pytest.approx(dL_hand, rel=1e-2), (dL, dL_hand)


def test_spanwise_gradient_gives_the_roll_gust_rate(system, tr):
    """w_z = a y_T across the span is a roll gust p_g = a cos(theta_R): the roll damping then
    gives dl = qbar S b Clp (-p_g b / 2V) and dn = qbar S b Cnp (-p_g b / 2V) (Etkin; MIL-F-8785C
    3.7.3). The uniform part is zero on the centre line."""
    ra, aero = system.config.receiver_aero, system.aero
    V, rho, a = aero.speed, aero.rho, 0.01
    kin = system.model.body_kinematics(tr.q, np.zeros(6))
    p_g = a * kin.R_TR[2, 2] * kin.R_TR[1, 1]  # stations at +-b/2 along y_R
    _, M0 = _receiver_wrench_R(system, tr, None)
    _, M1 = _receiver_wrench_R(system, tr, SteadyVerticalGust(0.0, a))
    qSb = 0.5 * rho * V * V * ra.S * ra.b
    ph = -p_g * ra.b / (2 * V)
    assert M1[0] - M0[0] == pytest.approx(qSb * ra.Clp * ph, rel=1e-6)
    assert M1[2] - M0[2] == pytest.approx(qSb * ra.Cnp * ph, rel=1e-6)


def test_still_air_is_the_empty_sum(system, tr):
    """wind=[] and wind=None are still air, bit for bit; a zero wind changes nothing either."""
    y0 = tr.y0.copy()
    y0[7] = 0.01
    kw = dict(inputs=tr.inputs, options=SimOptions(output_dt=0.05))
    r0 = simulate(system.plant, y0, 1.0, **kw)
    r1 = simulate(system.plant, y0, 1.0, wind=[], **kw)
    r2 = simulate(system.plant, y0, 1.0, wind=[SteadyVerticalGust(0.0)], **kw)
    assert np.array_equal(r0.q, r1.q) and np.array_equal(r0.nozzle_load_B, r1.nozzle_load_B)
    np.testing.assert_allclose(r2.q, r0.q, rtol=0, atol=1e-12)


def test_gust_through_simulate_loads_the_nozzle(system, tr):
    """The same source through the public simulate: the loads leave trim (~0 N) at once."""
    r = simulate(
        system,
        tr.y0,
        0.5,
        inputs=tr.inputs,
        wind=SteadyVerticalGust(2.0),
        options=SimOptions(output_dt=0.05),
    )
    assert r.status == "completed", r.message
    assert np.max(np.abs(r.nozzle_load_B)) > 100.0
    still = simulate(system, tr.y0, 0.5, inputs=tr.inputs, options=SimOptions(output_dt=0.05))
    assert np.max(np.abs(still.nozzle_load_B)) < 1.0


# ---------------------------------------------------------------- controllers
class ThrustStepper:
    """A user's sampled controller: every sample it sets the thrust to the next value of a
    schedule and logs what it saw (order and held values)."""

    name = "stepper"
    commands = {"receiver_thrust": "position"}

    def __init__(self, sample_time_s, schedule, log):
        self.sample_time_s, self.schedule, self.log = sample_time_s, schedule, log
        self.k = 0

    def reset(self):
        self.k = 0

    def update(self, m):
        self.log.append((self.name, m.t, dict(m.surfaces)))
        value = self.schedule[min(self.k, len(self.schedule) - 1)]
        self.k += 1
        return {"receiver_thrust": value}


class LoggedALAS:
    """The fuzzy ALAS, wrapped to log its calls (delegates the protocol)."""

    def __init__(self, alas, log):
        self.alas, self.log = alas, log
        self.name, self.sample_time_s, self.commands = "alas", alas.sample_time_s, alas.commands

    def reset(self):
        self.alas.reset()

    def update(self, m):
        out = self.alas.update(m)
        self.log.append(("alas", m.t, dict(out)))
        return out


def _fig7_y0(system, tr):
    from boomdyn.sim.disturbance import disturbed_state

    return disturbed_state(system.model.geometry, tr.q, (0.0, 0.0, 0.3), (0.0, 0.0, 0.0))


def test_two_controllers_order_and_holds(system, tr):
    """ALAS (50 Hz, rates) then a user's thrust stepper (10 Hz, positions): at common instants
    the ALAS runs first; between samples the thrust is held and the boom elevator moves at the
    rate the ALAS commanded (zero-order hold of the rate), within the rate limit."""
    log = []
    alas = LoggedALAS(load_alas(), log)
    T0 = tr.inputs.receiver_thrust
    sched = [T0 * 1.01, T0 * 0.99, T0 * 1.02]
    user = ThrustStepper(0.1, sched, log)
    assert isinstance(user, SampledController) and isinstance(alas.alas, SampledController)
    sas = boomdyn.ReceiverAugmentation.from_config(system.config.augmentation, tr.alpha)
    r = simulate(
        system,
        _fig7_y0(system, tr),
        0.35,
        inputs=tr.inputs,
        controllers=[sas, alas, user],
        options=SimOptions(output_dt=0.005),
    )
    assert r.status == "completed", r.message
    # order: at t = 0, 0.1, 0.2, 0.3 the ALAS entry precedes the stepper's
    times = {}
    for i, (name, t, _) in enumerate(log):
        times.setdefault(round(t, 9), []).append((i, name))
    for tk in (0.0, 0.1, 0.2, 0.3):
        names = [n for _, n in sorted(times[tk])]
        assert names == ["alas", "stepper"], (tk, names)
    assert len([e for e in log if e[0] == "alas"]) == 18  # 0, 0.02, ..., 0.34
    # holds: thrust piecewise constant, stepping only at the stepper's samples; a row at a
    # sample instant is the state just before the controllers act (left limit)
    thrust = r.controls[:, CHANNELS.index("receiver_thrust")]
    for k, tk in enumerate(r.t):
        j = math.ceil(tk / 0.1 - 1e-9) - 1
        want = T0 if j < 0 else sched[min(j, len(sched) - 1)]
        assert thrust[k] == want, (tk, thrust[k])
    # the stepper saw the ALAS's held elevator (continuous: the rate changed, not the value)
    el = r.controls[:, CHANNELS.index("boom_elevator")]
    for name, t, seen in log:
        if name == "stepper":
            k = int(np.argmin(np.abs(r.t - t)))
            assert seen["boom_elevator"] == pytest.approx(el[k], abs=1e-12)
    # boom elevator: slope between ALAS samples equals the commanded rate (limited)
    lim = system.config.boom_aero.elevator.rate_limit
    rates = {round(t, 9): out["boom_elevator"] for n, t, out in log if n == "alas"}
    for tk, rate in rates.items():
        inside = (r.t > tk + 1e-9) & (r.t < tk + 0.02 - 1e-9)
        if inside.sum() >= 2:
            ts, es = r.t[inside], el[inside]
            slope = np.diff(es) / np.diff(ts)
            want = max(-lim, min(lim, rate))
            np.testing.assert_allclose(slope, want, rtol=1e-9, atol=1e-12)


def test_position_command_slews_at_the_rate_limit(system, tr):
    """A receiver elevator position step is slewed at the 60 deg/s actuator rate and stops at
    the target; the arrival instant is a segment boundary (the history has no overshoot)."""
    de0 = tr.inputs.receiver_elevator
    target = de0 + math.radians(3.0)

    class Step:
        name, sample_time_s = "step", 1.0
        commands = {"receiver_elevator": "position"}

        def reset(self):
            pass

        def update(self, m):
            return {"receiver_elevator": target}

    r = simulate(
        system,
        tr.y0,
        0.2,
        inputs=tr.inputs,
        controllers=[Step()],
        options=SimOptions(output_dt=0.01),
    )
    de = r.controls[:, CHANNELS.index("receiver_elevator")]
    t_arrive = math.radians(3.0) / math.radians(60.0)
    for tk, d in zip(r.t, de, strict=True):
        want = de0 + math.radians(60.0) * min(tk, t_arrive)
        assert d == pytest.approx(want, abs=1e-12)


def test_continuous_controller_states_follow_their_ode(system, tr):
    """A first-order thrust lag x' = (T_c - x) / tau as a continuous controller: its state is
    integrated with the plant's and follows T_c + (x0 - T_c) exp(-t / tau)."""
    T0 = tr.inputs.receiver_thrust
    Tc, tau = 1.05 * T0, 0.3

    class Lag:
        name, state_names = "lag", ("thrust_N",)
        commands = {"receiver_thrust": "position"}

        def initial_state(self, m):
            return np.array([m.surfaces["receiver_thrust"]])

        def derivatives(self, t, x, m):
            assert m.nozzle_load_B is None
            return (Tc - x) / tau

        def output(self, t, x, m):
            return {"receiver_thrust": float(x[0])}

    assert isinstance(Lag(), ContinuousController)
    r = simulate(
        system, tr.y0, 1.0, inputs=tr.inputs, controllers=[Lag()], options=SimOptions(output_dt=0.1)
    )
    assert r.status == "completed", r.message
    x = r.controller_states["lag"][:, 0]
    np.testing.assert_allclose(x, Tc + (T0 - Tc) * np.exp(-r.t / tau), rtol=1e-8)
    np.testing.assert_allclose(r.controls[:, CHANNELS.index("receiver_thrust")], x, rtol=1e-15)


def test_a_channel_has_one_controller(system, tr):
    log = []
    a, b = ThrustStepper(0.1, [1.0], log), ThrustStepper(0.1, [1.0], log)
    b.name = "other"
    with pytest.raises(ValueError, match="commanded by both"):
        simulate(system, tr.y0, 0.1, inputs=tr.inputs, controllers=[a, b])


@pytest.mark.parametrize("dt", [1e-7, 0.0, -1.0, math.nan, math.inf, True])
def test_sample_time_is_bounded(system, tr, dt):
    c = ThrustStepper(dt, [1.0], [])
    with pytest.raises(ValueError, match="sample_time_s"):
        simulate(system, tr.y0, 0.1, inputs=tr.inputs, controllers=[c])


# ---------------------------------------------------------------- run guards and arguments
def test_step_count_guard_ends_the_run_as_failed(system, tr):
    y0 = tr.y0.copy()
    y0[7] = 0.05
    r = simulate(system, y0, 5.0, inputs=tr.inputs, options=SimOptions(max_steps=20))
    assert r.status == "failed" and "more than 20 integration steps" in r.message
    assert len(r.t) >= 2 and np.all(np.isfinite(r.q))


def test_min_step_guard_ends_a_stiff_run(model):
    """A stiff spring on l (1e13 N/m on a ~100 kg telescope: period ~2e-5 s) makes the solver
    take steps far below 1e-10 of the horizon: the run fails with the reason, samples kept."""
    from boomdyn.sim.plant import Plant

    q = np.radians([0.0, 30.0, 0.0, 0.0, 30.0, 0.0])
    q[I_L] = 2.0

    def applied(t, kin, inputs):
        f = -1e13 * (kin.l - 2.0) * kin.R_TB[:, 0]
        return {"extension_boom": (-f, np.zeros(3))}

    r = simulate(
        Plant(model, applied=applied),
        np.r_[q, np.zeros(6)],
        2000.0,
        options=SimOptions(eb_mode="moving", min_step_rel=1e-7, output_dt=1.0),
    )
    assert r.status == "failed", r.message
    assert "minimum step" in r.message or "integration steps" in r.message
    assert len(r.t) >= 1 and np.all(np.isfinite(r.q))


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(t_final=-1.0), "t_final"),
        (dict(t_final=0.0), "t_final"),
        (dict(t_final=math.inf), "t_final"),
        (dict(t_final=-math.inf), "t_final"),
        (dict(t_final=math.nan), "t_final"),
        (dict(t_final="10"), "t_final"),
        (dict(t_final=1e12), "t_final"),
        (dict(y0=np.zeros(11)), "y0"),
        (dict(y0=np.full(12, np.nan)), "y0"),
        (dict(y0=[0.0] * 11 + [math.inf]), "y0"),
        (dict(y0="abc"), "y0"),
        (dict(options="fast"), "options"),
        (dict(t_final=3600.0, options=SimOptions(output_dt=1e-4)), "samples"),
    ],
)
def test_public_simulate_validates_arguments(system, tr, kw, name):
    args = dict(y0=tr.y0, t_final=1.0)
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        boomdyn.simulate(system, args.pop("y0"), args.pop("t_final"), inputs=tr.inputs, **args)


def test_measurement_reads_the_receiver_state(system, tr):
    """What a sampled controller sees: after a 0.3 m downward displacement from trim (and a
    0.2 m/s lateral velocity, normal to the boom: the static projection keeps it), dp_TR_T and
    v_TR_T are those disturbances (the definition of ``disturbed_state``), the attitude is the
    trim's (pitch = trim alpha, receiver level), and the angle of attack from v_air_R matches
    the trim's at zero velocity."""
    from boomdyn.sim.disturbance import disturbed_state

    seen = []

    class Spy:
        name, sample_time_s, commands = "spy", 1.0, {}

        def reset(self):
            pass

        def update(self, m):
            seen.append(m)
            return {}

    for dv, check_alpha in (((0.0, 0.0, 0.0), True), ((0.0, 0.2, 0.0), False)):
        seen.clear()
        y0 = disturbed_state(system.model, tr.q, (0.0, 0.0, 0.3), dv, "static_projection")
        simulate(system, y0, 0.01, inputs=tr.inputs, controllers=[Spy()])
        m = seen[0]
        np.testing.assert_allclose(m.dp_TR_T, [0.0, 0.0, 0.3], atol=1e-9)
        np.testing.assert_allclose(m.v_TR_T, dv, atol=1e-12)
        np.testing.assert_allclose(m.euler_R, [0.0, tr.alpha, 0.0], atol=1e-9)
        np.testing.assert_allclose(m.omega_R, 0.0, atol=1e-12)
        if check_alpha:
            assert m.alpha == pytest.approx(tr.alpha, abs=1e-12)
        assert m.nozzle_load_B is not None and m.eb_state == "static"
        assert m.surfaces["receiver_thrust"] == tr.inputs.receiver_thrust
