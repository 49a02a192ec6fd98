"""The plant seen by the integrator: coupled dynamics + applied wrenches + inputs.

A plant maps ``(t, y, mode, inputs)`` to state derivatives and the algebraic outputs (nozzle load,
F12). ``y = [q, v]`` in the public coordinate order, ``mode = (eb_state, direction)``.
The applied-wrench source is pluggable: ``None`` (gravity only), a callable
``applied(t, kin, inputs) -> {body: (force_T, moment_T)}``, or the aerodynamics
(:class:`boomdyn.aerosource.AeroSource`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .coupled import CoupledModel, DynamicsOutput


@dataclass
class Inputs:
    """Control inputs held by the simulator (SI, radians).

    boom_elevator, boom_rudder : boom surface deflections [rad]
    receiver : dict of receiver trim controls: elevator, aileron, rudder [rad], thrust [N]
    """

    boom_elevator: float = 0.0
    boom_rudder: float = 0.0
    receiver: dict = field(default_factory=lambda: dict(elevator=0.0, aileron=0.0, rudder=0.0,
                                                        thrust=0.0))


class Plant:
    """Coupled model plus an applied-wrench source."""

    def __init__(self, model: CoupledModel, applied=None):
        self.model = model
        self.applied = applied
        self.calls = 0

    def evaluate(self, t: float, y: np.ndarray, mode, inputs: Inputs) -> DynamicsOutput:
        """Dynamics at ``(t, y)``: accelerations and loads (public order)."""
        self.calls += 1
        q, v = y[:6], y[6:]
        eb_state, direction = mode
        m = self.model
        if self.applied is None:
            return m.forward_dynamics(q, v, eb_state, None, direction=direction)
        if hasattr(self.applied, "wrenches_local"):
            return self.applied.forward(m, t, q, v, eb_state, direction, inputs)
        kin = m.body_kinematics(q, v)
        return m.forward_dynamics(q, v, eb_state, self.applied(t, kin, inputs),
                                  direction=direction)

    def derivative(self, t, y, mode, inputs):
        """dy/dt and the dynamics output."""
        out = self.evaluate(t, y, mode, inputs)
        dy = np.empty(12)
        dy[:6] = y[6:]
        dy[6:] = out.qdd
        if mode[0] == "static":
            dy[2] = 0.0
        return dy, out
