"""Linear models A, B, C, D of the coupled system about a trim, open or closed loop.

``x' = A x + B u``, ``y = C x + D u`` in deviations from the trim. States: the coupled plant's
(EB static: ``[q_free, v_free]``, 10; EB moving: ``[q, v]``, 12, friction as in
:mod:`boomdyn.analysis.modes`), then the states of a continuous receiver controller when one is on
(closed loop). Inputs: the control channels, absolute values in the plant, deviations here; an
input adds to whatever the controller commands on that channel (the loop is closed around it).
Outputs: nozzle loads and F12x [N], the boom's theta, phi [rad] and l [m], the receiver centre of
mass relative to the contact (trim) position in S_T [m] and the receiver's roll, pitch and yaw
relative to S_T [rad].

The plant is evaluated exactly as the modal analysis evaluates it
(:func:`boomdyn.analysis.modes.coupled_state_function`); the Jacobians are central differences
with a step scaled to each variable, ``h = 1e-6 max(1, |z0|)`` (the truncation error of a central
difference is O(h^2) relative, the rounding error O(eps/h): 1e-6 balances them near 1e-10
relative, well under the 2 % the tests ask of the linear model).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from boomdyn.analysis.modes import coupled_state_function, modes_of
from boomdyn.analysis.trim import TrimResult
from boomdyn.dynamics.kinematics import COORDINATES, receiver_pose_T
from boomdyn.sim.aerosource import AeroSource
from boomdyn.sim.controllers import Measurer, euler_zyx
from boomdyn.sim.plant import Inputs, Plant
from boomdyn.sim.protocols import CHANNELS, ContinuousController
from boomdyn.sim.system import System

OUTPUTS = (
    "fx_N",
    "fy_N",
    "fz_N",
    "f12x_N",
    "theta_rad",
    "phi_rad",
    "l_m",
    "dx_TR_T_m",
    "dy_TR_T_m",
    "dz_TR_T_m",
    "roll_R_rad",
    "pitch_R_rad",
    "yaw_R_rad",
)
REL_STEP = 1e-6


def trim_channels(tr: TrimResult) -> np.ndarray:
    """The trimmed channel values (``CHANNELS`` order) [rad, N]."""
    r = tr.inputs.receiver
    return np.array(
        [
            tr.inputs.boom_elevator,
            tr.inputs.boom_rudder,
            r["elevator"],
            r["aileron"],
            r["rudder"],
            r["thrust"],
        ]
    )


def inputs_of(u, alpha_ref: float) -> Inputs:
    """Plant inputs from channel values ``u`` (``CHANNELS`` order)."""
    return Inputs(
        boom_elevator=float(u[0]),
        boom_rudder=float(u[1]),
        receiver=dict(
            elevator=float(u[2]),
            aileron=float(u[3]),
            rudder=float(u[4]),
            thrust=float(u[5]),
            alpha_ref=alpha_ref,
        ),
    )


def with_augmentation(system: System, enabled: bool) -> System:
    """The same system with the receiver's built-in augmentation on or off (same model)."""
    aug = system.config.augmentation
    if aug.enabled == enabled:
        return system
    cfg = replace(system.config, augmentation=replace(aug, enabled=enabled))
    src = AeroSource(cfg, system.model.geometry)
    return System(config=cfg, model=system.model, aero=src, plant=Plant(system.model, aero=src))


@dataclass
class LinearModel:
    """A linear model about a trim (deviations from the operating point).

    A (n, n) [1/s], B (n, 6), C (p, n), D (p, 6) in SI units and radians; ``states``,
    ``inputs``, ``outputs`` name the entries; ``x0``, ``u0``, ``y0`` are the operating point
    (absolute values); ``residual`` the largest |x'| there (an equilibrium: ~0).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple
    inputs: tuple
    outputs: tuple
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    eb_state: str
    receiver_control: str
    n_pos: int
    residual: float
    label: str = ""
    modes: list = field(default_factory=list)

    def to_control(self):
        """The model as a ``control.StateSpace`` with the state, input and output names."""
        import control

        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            states=list(self.states),
            inputs=list(self.inputs),
            outputs=list(self.outputs),
            name=self.label.replace(" ", "_").replace(",", ""),
        )

    def to_dict(self) -> dict:
        """JSON-ready content (matrices as nested lists)."""
        return dict(
            label=self.label,
            eb_state=self.eb_state,
            receiver_control=self.receiver_control,
            states=list(self.states),
            inputs=list(self.inputs),
            outputs=list(self.outputs),
            A=self.A.tolist(),
            B=self.B.tolist(),
            C=self.C.tolist(),
            D=self.D.tolist(),
            x0=self.x0.tolist(),
            u0=self.u0.tolist(),
            y0=self.y0.tolist(),
            residual=float(self.residual),
        )

    def arrays(self) -> dict:
        """Arrays for .npz / .mat files (names as arrays of strings)."""
        d = {k: getattr(self, k) for k in ("A", "B", "C", "D", "x0", "u0", "y0")}
        for k in ("states", "inputs", "outputs"):
            d[k] = np.array(getattr(self, k))
        return d


def _steps(z0):
    return REL_STEP * np.maximum(1.0, np.abs(z0))


def _jacobians(F, z0, u0, with_io=True):
    """Central differences of F(z, u) -> (z', y) about (z0, u0): A, B, C, D (only A, the rest
    None, if not ``with_io``)."""
    if not with_io:
        f0 = F(z0, u0, False)[0]
        A = np.zeros((len(z0), len(z0)))
        for j, h in enumerate(_steps(z0)):
            e = np.zeros(len(z0))
            e[j] = h
            A[:, j] = (F(z0 + e, u0, False)[0] - F(z0 - e, u0, False)[0]) / (2 * h)
        return A, None, None, None, f0, None
    f0, y0 = F(z0, u0)
    n, m, p = len(z0), len(u0), len(y0)
    A, C = np.zeros((n, n)), np.zeros((p, n))
    B, D = np.zeros((n, m)), np.zeros((p, m))
    for j, h in enumerate(_steps(z0)):
        e = np.zeros(n)
        e[j] = h
        (fp, yp), (fm, ym) = F(z0 + e, u0), F(z0 - e, u0)
        A[:, j], C[:, j] = (fp - fm) / (2 * h), (yp - ym) / (2 * h)
    for j, h in enumerate(_steps(u0)):
        e = np.zeros(m)
        e[j] = h
        (fp, yp), (fm, ym) = F(z0, u0 + e), F(z0, u0 - e)
        B[:, j], D[:, j] = (fp - fm) / (2 * h), (yp - ym) / (2 * h)
    return A, B, C, D, f0, y0


def closed_loop_function(system, tr, eb_state, controller=None):
    """The nonlinear coupled plant (and controller) as ``F(z, u) -> (z', outputs)`` with
    ``z = [plant state, controller state]`` and ``u`` the channel values added to the
    controller's commands; returns (F, z0, u0, state names, n_pos)."""
    sf = coupled_state_function(system, tr, eb_state)
    g = system.model.geometry
    p_trim = receiver_pose_T(tr.q, g.p_TP_T, g.L_FB, g.p_NR_R)[0]
    u_trim = trim_channels(tr)
    n_p = len(sf.x0)
    idx = {c: i for i, c in enumerate(CHANNELS)}

    measure = Measurer(sf.plant, p_trim)

    def meas(y, u):
        return measure(0.0, y, sf.mode, inputs_of(u, tr.alpha))

    def F(z, u, outputs=True):
        y = sf.y_of(z[:n_p])
        applied = np.array(u, dtype=float)
        zdot_c = np.zeros(0)
        if controller is not None:
            m = meas(y, u)
            xc = z[n_p:]
            for ch, val in controller.output(0.0, xc, m).items():
                i = idx[ch]
                applied[i] = val + (u[i] - u_trim[i])  # the input adds to the command
            zdot_c = np.asarray(controller.derivatives(0.0, xc, m), dtype=float)
        xdot, out = sf.evaluate(z[:n_p], inputs_of(applied, tr.alpha))
        zdot = np.concatenate((xdot, zdot_c))
        return zdot, (_outputs(y, out, g, p_trim) if outputs else None)

    z0 = sf.x0
    names = tuple(sf.names) + tuple(f"{n}_dot" for n in sf.names)
    if controller is not None:
        xc0 = np.asarray(controller.initial_state(meas(sf.y_of(sf.x0), u_trim)), dtype=float)
        z0 = np.r_[z0, xc0]
        names = names + tuple(f"{controller.name}.{s}" for s in controller.state_names)
    return F, z0, u_trim, names, sf.n_pos


def _outputs(y, out, g, p_trim):
    p, R_TR = receiver_pose_T(y[:6], g.p_TP_T, g.L_FB, g.p_NR_R)
    q = y[:6]
    return np.r_[
        out.nozzle_load_B,
        out.f12x,
        q[COORDINATES.index("theta")],
        q[COORDINATES.index("phi")],
        q[COORDINATES.index("l")],
        p - p_trim,
        euler_zyx(R_TR),
    ]


def linearize_loop(
    system: System,
    trim: TrimResult | None = None,
    eb_state: str = "static",
    receiver_control: str = "sas",
    controller: ContinuousController | None = None,
) -> LinearModel:
    """Linearize the coupled system about ``trim`` with the built-in augmentation on
    (``"sas"``) or off (``"none"``) and ``controller``'s loop closed: the building block of the
    public :func:`boomdyn.linearize` (:func:`boomdyn.control.receiver_control.linearize`), which
    resolves every receiver-control mode to these two and a controller.

    Parameters
    ----------
    system : System with the aerodynamics on
    trim : TrimResult of that system (default: ``trim(system, raise_on_failure=True)``)
    eb_state : "static" (l locked) or "moving" (viscous friction about the holding force)
    receiver_control : "sas" (the configured built-in augmentation, today's receiver) or "none"
        (bare airframe); flown receivers ("station_keeping", "pilot") are resolved by
        :func:`boomdyn.control.receiver_control.linearize` (the public ``boomdyn.linearize``),
        which passes their ``controller`` here
    controller : a continuous receiver controller whose loop is closed (its states appended)

    Returns
    -------
    LinearModel (``modes`` filled as by :func:`boomdyn.analysis.modes.modes_of`)
    """
    if receiver_control not in ("sas", "none"):
        raise ValueError(
            f"receiver_control must be 'sas' or 'none' here, got {receiver_control!r} "
            "(flown receivers: boomdyn.linearize)"
        )
    if eb_state not in ("static", "moving"):
        raise ValueError(f"eb_state must be 'static' or 'moving', got {eb_state!r}")
    if trim is None:
        from boomdyn.analysis.trim import trim as trim_of

        trim = trim_of(system, raise_on_failure=True)
    if receiver_control == "none":
        system = with_augmentation(system, False)
    F, z0, u0, names, n_pos = closed_loop_function(system, trim, eb_state, controller)
    A, B, C, D, f0, y0 = _jacobians(F, z0, u0)
    label = f"coupled, EB {eb_state}, receiver {receiver_control}"
    if controller is not None:
        label = f"coupled, EB {eb_state}, receiver {controller.name}"
    modes = modes_of(A, names, n_pos)
    return LinearModel(
        A=A,
        B=B,
        C=C,
        D=D,
        states=names,
        inputs=CHANNELS,
        outputs=OUTPUTS,
        x0=z0,
        u0=u0,
        y0=y0,
        eb_state=eb_state,
        receiver_control=controller.name if controller is not None else receiver_control,
        n_pos=n_pos,
        residual=float(np.max(np.abs(f0))),
        label=label,
        modes=modes,
    )


def closed_loop_A(
    system: System, trim: TrimResult, eb_state: str, receiver_control: str, controller
) -> np.ndarray:
    """Only the A matrix of :func:`linearize` (for design searches: no B, C, D, no modes)."""
    if receiver_control == "none":
        system = with_augmentation(system, False)
    F, z0, u0, _, _ = closed_loop_function(system, trim, eb_state, controller)
    return _jacobians(F, z0, u0, with_io=False)[0]


__all__ = ["CHANNELS", "OUTPUTS", "LinearModel", "linearize_loop", "closed_loop_function"]
