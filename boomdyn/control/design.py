"""Design of the receiver's station-keeping autopilot and pilot model, and their checks.

Design model: the coupled linearization about trim
(:func:`boomdyn.analysis.linearize.linearize_loop`) of the bare airframe, EB moving (12 states:
the six coordinates and their rates; the telescope with its viscous friction about the holding
force), with the receiver actuators and engine lag in series (4 states). The gain is the LQR gain
(``control.lqr``) for Bryson's rule weights: each
output and input divided by the largest deviation one accepts (``BRYSON``). The same gain flies
the EB static (its l and l' columns then see the locked telescope).

Checks (the acceptance of issue 15): every closed-loop mode at trim, EB static and moving,
stable with damping >= 0.15; loop margins (``control.stability_margins``) at each actuator input
with the loop broken there and the others closed, gain margin >= 6 dB and phase >= 45 deg.

``python -m boomdyn.control.design_doc [--out docs/control.md]`` computes gains, modes and margins
and writes the document's numbers (none is typed in).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from boomdyn.analysis.linearize import OUTPUTS, LinearModel, closed_loop_A, linearize_loop
from boomdyn.analysis.modes import FREE
from boomdyn.analysis.trim import TrimResult
from boomdyn.control.actuators import RECEIVER_CHANNELS, Actuators
from boomdyn.control.station_keeping import StationKeeping
from boomdyn.dynamics.kinematics import COORDINATES
from boomdyn.sim.system import System

DEG = math.pi / 180.0

#: Bryson's rule: the largest deviation accepted of each weighted quantity (E, design choice)
BRYSON = {
    "dx_TR_T_m": 0.3,
    "dy_TR_T_m": 0.3,
    "dz_TR_T_m": 0.3,
    "roll_R_rad": 6.0 * DEG,
    "pitch_R_rad": 3.0 * DEG,
    "yaw_R_rad": 6.0 * DEG,
    "l_m": 0.3,
}
#: the same for the rates of the six coordinates [rad/s, m/s] and the actuator commands
BRYSON_RATE = 0.1
BRYSON_INPUT = (5.0 * DEG, 5.0 * DEG, 5.0 * DEG, 4000.0)
MIN_DAMPING = 0.15
MIN_GAIN_MARGIN_DB = 6.0
MIN_PHASE_MARGIN_DEG = 45.0


@dataclass
class DesignModel:
    """A linear design model: plant with actuators in series.

    A (n, n), B (n, 4) from the actuator commands, C (p, n) the outputs ``OUTPUTS``; states
    ``names``; ``plant`` the linearization it came from.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    names: tuple
    plant: LinearModel
    siso: dict = field(default_factory=dict)


def design_model(
    system: System, tr: TrimResult, eb_state: str, receiver_control: str = "none"
) -> DesignModel:
    """The coupled system about trim (bare airframe, or ``"sas"``: the built-in augmentation
    on), actuators in series."""
    lin = linearize_loop(system, tr, receiver_control=receiver_control, eb_state=eb_state)
    act = Actuators.from_config(system.config)
    Aa, Ba = act.linear()
    n = lin.A.shape[0]
    cols = [lin.inputs.index(c) for c in RECEIVER_CHANNELS]
    A = np.block([[lin.A, lin.B[:, cols]], [np.zeros((4, n)), Aa]])
    B = np.vstack([np.zeros((n, 4)), Ba])
    C = np.hstack([lin.C, lin.D[:, cols]])
    names = lin.states + tuple(f"act.{c}" for c in RECEIVER_CHANNELS)
    return DesignModel(A=A, B=B, C=C, names=names, plant=lin)


def lqr_gain(dm: DesignModel) -> np.ndarray:
    """LQR gain (4, n) of a design model for the Bryson weights (``control.lqr``)."""
    import control

    rows = [OUTPUTS.index(k) for k in BRYSON]
    W = np.diag([1.0 / BRYSON[k] ** 2 for k in BRYSON])
    Cz = dm.C[rows]
    Q = Cz.T @ W @ Cz
    n_pos = dm.plant.n_pos
    for i in range(n_pos, 2 * n_pos):
        Q[i, i] += 1.0 / BRYSON_RATE**2
    Q = 0.5 * (Q + Q.T)  # symmetric to the last bit (control.lqr checks)
    R = np.diag([1.0 / b**2 for b in BRYSON_INPUT])
    K, _, _ = control.lqr(dm.A, dm.B, Q, R)
    return np.asarray(K)


def station_keeping_gain(system: System, tr: TrimResult) -> np.ndarray:
    """The station-keeping autopilot's LQR gain (4, 16), designed on the moving-EB model of
    this system about this trim (python-control; ~0.1 s once it is imported)."""
    return lqr_gain(design_model(system, tr, "moving"))


def station_keeping(system: System, tr: TrimResult, K=None) -> StationKeeping:
    """The station-keeping autopilot flying about this trim: its setpoint and feed-forward are
    the trim's, its gain ``K`` (4, 16) one designed before (e.g. once for a campaign, on its
    nominal aircraft: :func:`station_keeping_gain`), or, if None, designed here for this trim."""
    K = station_keeping_gain(system, tr) if K is None else np.array(K, dtype=float)
    r = tr.inputs.receiver
    a_trim = np.array([r["elevator"], r["aileron"], r["rudder"], r["thrust"]])
    return StationKeeping(
        K=K, q_trim=tr.q.copy(), a_trim=a_trim, actuators=Actuators.from_config(system.config)
    )


def gain_for(sk: StationKeeping, eb_state: str) -> np.ndarray:
    """The columns of the (4, 16) gain that act on the design model of ``eb_state``."""
    if eb_state == "moving":
        return sk.K
    cols = list(FREE) + [6 + i for i in FREE] + list(range(12, 16))
    return sk.K[:, cols]


@dataclass
class LoopMargin:
    """Margins of one loop broken at an actuator input, the others closed.

    gain_margin_db : distance of the nearest -180 deg crossing from 0 dB (both directions) [dB]
    phase_margin_deg [deg]; crossover_rad_s [rad/s] (inf: |L| < 1 everywhere)
    """

    channel: str
    gain_margin_db: float
    phase_margin_deg: float
    crossover_rad_s: float


#: frequency grid of the margin computations [rad/s] (FRD: robust for 16-state loops, where
#: the polynomial method of ``stability_margins`` loses accuracy)
OMEGA = np.logspace(-3, 3, 6001)


def loop_margins(A, B, K, channels) -> list:
    """Loop-at-a-time margins at the inputs of ``x' = A x + B u``, ``u = -K x``: loop i is
    ``L_i = K_i (sI - A + B_j K_j)^-1 B_i`` (the other inputs j closed), negative feedback."""
    import control

    out = []
    for i, ch in enumerate(channels):
        others = [j for j in range(B.shape[1]) if j != i]
        Ai = A - B[:, others] @ K[others]
        L = control.frd(control.ss(Ai, B[:, [i]], K[[i]], 0.0), OMEGA)
        gm, pm, _, _, wgc, _ = control.stability_margins(L, returnall=True)
        gms = [abs(20 * math.log10(g)) for g in np.atleast_1d(gm) if np.isfinite(g) and g > 0]
        pms = [float(p) for p in np.atleast_1d(pm) if np.isfinite(p)]  # signed: < 0 unstable
        wg = [float(w) for w in np.atleast_1d(wgc) if np.isfinite(w)]
        out.append(
            LoopMargin(
                channel=ch,
                gain_margin_db=min(gms) if gms else math.inf,
                phase_margin_deg=min(pms) if pms else math.inf,
                crossover_rad_s=max(wg) if wg else math.inf,
            )
        )
    return out


def pade_realization(tau: float, order: int) -> tuple:
    """(A, B, C, D) arrays of the Pade approximation of e^(-tau s) (``control.pade``)."""
    import control

    num, den = control.pade(tau, order)
    ss = control.tf2ss(num, den)
    return tuple(np.asarray(M, dtype=float) for M in (ss.A, ss.B, ss.C, ss.D))


def _response(dm: DesignModel, output: str, channel: str, w: float) -> complex:
    """Frequency response of one output to one actuator command at s = jw
    (``control.StateSpace`` evaluated at jw; the SISO systems are kept on the design model)."""
    import control

    key = (output, channel)
    if key not in dm.siso:
        i, j = OUTPUTS.index(output), RECEIVER_CHANNELS.index(channel)
        dm.siso[key] = control.ss(dm.A, dm.B[:, [j]], dm.C[[i]], 0.0)
    return complex(dm.siso[key](1j * w))


def loop_phase(L, w: float) -> tuple[float, float]:
    """(sign, phase [rad]) of a loop ``L(w)`` [complex] at its crossover w: the sign that makes
    it a negative-feedback loop a decade below crossover (phase there near 0 deg for a type-0,
    -90 deg for a type-1 loop), and the phase of ``sign L`` at w unwrapped from there (a loop
    that has turned through -180 deg on the way is seen to have)."""
    ws = np.logspace(math.log10(w / 10.0), math.log10(w), 300)
    vals = np.array([L(x) for x in ws])
    a0 = math.degrees(float(np.angle(vals[0])))
    sign = 1.0 if -135.0 < a0 <= 45.0 else -1.0
    return sign, float(np.unwrap(np.angle(sign * vals))[-1])


def crossover(L, w: float, phase_target_deg: float, max_lead_deg: float = 80.0):
    """McRuer's adjustment at crossover w: signed gain k and lead T [s] such that
    ``k (1 + jwT) L(w)`` has magnitude 1 and phase ``phase_target_deg`` (or as close as
    ``max_lead_deg`` of lead allows; no lead where the phase is above the target)."""
    sign, ph = loop_phase(L, w)
    need = min(max(math.radians(phase_target_deg) - ph, 0.0), math.radians(max_lead_deg))
    T = math.tan(need) / w
    return sign / abs(L(w) * (1.0 + 1j * w * T)), T


@dataclass
class _PilotModels:
    """Design models and delay of the pilot design (built once)."""

    static: DesignModel
    moving: DesignModel
    pade: tuple
    tau: float

    def delay(self, w: float) -> complex:
        A, B, C, D = self.pade
        return complex((C @ np.linalg.solve(1j * w * np.eye(len(A)) - A, B) + D)[0, 0])


def pilot_gains(models: _PilotModels, wc: float, w_theta: float, wp: float):
    """Crossover gains and leads (McRuer): the roll attitude loop crosses over at ``wc`` with the
    crossover model's phase (-90 deg - w tau); the boom azimuth loop (around the roll loop) and
    the extension loop (thrust) at ``wp``, the elevation loop (elevator) at ``w_theta``, each with
    the lead that leaves 45 deg of phase."""
    from boomdyn.control.pilot import PilotGains

    dm, d, tau = models.static, models.delay, models.tau

    def L_roll(w):
        return d(w) * _response(dm, "roll_R_rad", "receiver_aileron", w)

    k_roll, lead_roll = crossover(L_roll, wc, -90.0 - math.degrees(wc * tau))

    def H_phi(w):  # bank command -> boom azimuth, roll loop closed
        c = k_roll * d(w)
        g_att = _response(dm, "roll_R_rad", "receiver_aileron", w) * (1.0 + 1j * w * lead_roll)
        return _response(dm, "phi_rad", "receiver_aileron", w) * c / (1.0 + c * g_att)

    loops = {
        "phi": (H_phi, wp),
        "theta": (lambda w: d(w) * _response(dm, "theta_rad", "receiver_elevator", w), w_theta),
        "l": (lambda w: d(w) * _response(models.moving, "l_m", "receiver_thrust", w), wp),
    }
    k, lead = {}, {}
    for name, (H, w) in loops.items():
        k[name], lead[name] = crossover(H, w, -180.0 + 45.0)
    return PilotGains(
        k_roll=k_roll,
        k_theta=k["theta"],
        k_phi=k["phi"],
        k_l=k["l"],
        lead_roll=lead_roll,
        lead_theta=lead["theta"],
        lead_phi=lead["phi"],
        lead_l=lead["l"],
    )


#: the pilot lowers a loop's gain (McRuer's crossover regression) by this factor until the
#: pilot-vehicle system's modes of that axis are damped by at least PILOT_MIN_DAMPING; for the
#: elevation loop he picks, of these leads [s], the one that allows the highest gain
PILOT_REGRESSION = 0.75
PILOT_MIN_DAMPING = 0.05
PILOT_LEADS = (0.0, 0.5, 1.0, 1.5, 2.0)
PILOT_MAX_STEPS = 16  # a gain reduced at most to 0.75**16 ~ 1 %
_LATERAL = ("phi", "psi_t", "phi_t", "roll", "aileron", "rudder")


def axis_damping(A: np.ndarray, controller) -> dict:
    """Smallest damping ratio of the longitudinal ("pitch") and lateral ("roll") modes of a
    closed loop; the axes split by state names (exact at a symmetric trim; otherwise both get
    the whole system's smallest damping)."""
    n_c = len(controller.state_names)
    names = COORDINATES if A.shape[0] - n_c == 12 else tuple(COORDINATES[i] for i in FREE)
    names = names + names + tuple(controller.state_names)
    lat = [i for i, n in enumerate(names) if any(k in n for k in _LATERAL)]
    lon = [i for i in range(len(names)) if i not in lat]
    coupled = max(np.abs(A[np.ix_(lat, lon)]).max(), np.abs(A[np.ix_(lon, lat)]).max())

    def zmin(M):
        ev = np.linalg.eigvals(M)
        return float(np.min(-ev.real / np.maximum(np.abs(ev), 1e-12)))

    if coupled > 1e-6 * np.abs(A).max():
        z = zmin(A)
        return {"pitch": z, "roll": z}
    return {"pitch": zmin(A[np.ix_(lon, lon)]), "roll": zmin(A[np.ix_(lat, lat)])}


def pilot(system: System, tr: TrimResult):
    """The crossover-model pilot for this trim (flies over the built-in augmentation); its
    attitude crossovers start at the configured w_c and regress where the pilot-vehicle system
    would be too lightly damped (``crossover`` records where they ended)."""
    from boomdyn.control.pilot import CrossoverPilot
    from boomdyn.dynamics.kinematics import receiver_pose_T
    from boomdyn.sim.controllers import euler_zyx

    g = system.model.geometry
    R_TR = receiver_pose_T(tr.q, g.p_TP_T, g.L_FB, g.p_NR_R)[1]
    r = tr.inputs.receiver
    p = system.config.pilot
    pade = pade_realization(p.delay, p.pade_order)
    models = _PilotModels(
        static=design_model(system, tr, "static", receiver_control="sas"),
        moving=design_model(system, tr, "moving", receiver_control="sas"),
        pade=pade,
        tau=p.delay,
    )
    wc = p.crossover

    def flown(gains, wc):
        return CrossoverPilot(
            gains=gains,
            pade=pade,
            q_trim=tr.q.copy(),
            euler_trim=euler_zyx(R_TR),
            a_trim=np.array([r["elevator"], r["aileron"], r["rudder"], r["thrust"]]),
            actuators=Actuators.from_config(system.config),
            crossover=dict(roll=wc, position=p.position_crossover),
        )

    def damping(pl, axis):
        return min(
            axis_damping(closed_loop_A(system, tr, st, "sas", pl), pl)[axis]
            for st in ("static", "moving")
        )

    while True:  # the roll attitude loop: crossover regression
        gains = pilot_gains(models, wc, p.position_crossover, p.position_crossover)
        pl = flown(gains, wc)
        if (
            damping(pl, "roll") >= PILOT_MIN_DAMPING
            or wc * PILOT_REGRESSION < 2 * p.position_crossover
        ):
            break
        wc *= PILOT_REGRESSION
    best = (0.0, 0.0)  # (gain factor, lead) of the elevation loop
    for lead in PILOT_LEADS:  # per lead, the largest PILOT_REGRESSION**n damped enough
        f = 1.0
        while f > best[0] and f >= PILOT_REGRESSION**PILOT_MAX_STEPS:
            g = replace(gains, k_theta=gains.k_theta * f, lead_theta=lead)
            if damping(flown(g, wc), "pitch") >= PILOT_MIN_DAMPING:
                best = (f, lead)
                break
            f *= PILOT_REGRESSION
    g = replace(gains, k_theta=gains.k_theta * best[0], lead_theta=best[1])
    pl = flown(g, wc)
    pl.crossover["elevation_gain_factor"] = best[0]
    return pl


@dataclass
class StationKeepingCheck:
    """Closed-loop modes and loop margins of the station-keeping design for one EB state."""

    eb_state: str
    closed_loop: LinearModel
    margins: list
    min_damping: float


@dataclass
class DesignReport:
    """Everything ``docs/control.md`` states (computed, never typed in)."""

    trim: TrimResult
    station_keeping: StationKeeping
    checks: list
    pilot: object
    pilot_damping: dict

    def acceptance(self) -> list:
        """Violations of the acceptance limits (empty: met)."""
        bad = []
        for c in self.checks:
            if c.min_damping < MIN_DAMPING:
                bad.append(f"EB {c.eb_state}: damping {c.min_damping:.3f} < {MIN_DAMPING}")
            for m in c.margins:
                if m.gain_margin_db < MIN_GAIN_MARGIN_DB:
                    bad.append(f"EB {c.eb_state} {m.channel}: GM {m.gain_margin_db:.1f} dB")
                if m.phase_margin_deg < MIN_PHASE_MARGIN_DEG:
                    bad.append(f"EB {c.eb_state} {m.channel}: PM {m.phase_margin_deg:.1f} deg")
        return bad


def min_damping(A: np.ndarray) -> float:
    ev = np.linalg.eigvals(A)
    return float(np.min(-ev.real / np.maximum(np.abs(ev), 1e-12)))


def design_report(system: System, tr: TrimResult) -> DesignReport:
    """Design both controllers for this trim and check them (EB static and moving)."""
    sk = station_keeping(system, tr)
    checks = []
    for st in ("static", "moving"):
        dm = design_model(system, tr, st)
        K = gain_for(sk, st)
        cl = linearize_loop(system, tr, receiver_control="none", eb_state=st, controller=sk)
        checks.append(
            StationKeepingCheck(
                eb_state=st,
                closed_loop=cl,
                margins=loop_margins(dm.A, dm.B, K, RECEIVER_CHANNELS),
                min_damping=min_damping(cl.A),
            )
        )
    pl = pilot(system, tr)
    pd = {}
    for st in ("static", "moving"):
        pd[st] = axis_damping(closed_loop_A(system, tr, st, "sas", pl), pl)
    return DesignReport(trim=tr, station_keeping=sk, checks=checks, pilot=pl, pilot_damping=pd)
