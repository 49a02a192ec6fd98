"""Receiver station keeping: a full-state autopilot that holds the contact position.

The receiver is flown on the bare airframe (its built-in augmentation off): the command to the
actuators is ``a_c = a_trim - K [q - q_trim, v, a - a_trim]`` (the law of
:mod:`boomdyn.sim.feedback`, which this controller offers as its ``feedback_form``) with q, v
the six paper coordinates (the boom's phi, theta, l and the nozzle angles psi_t, theta_t,
phi_t, which fix the receiver's pose relative to the tanker) and their rates, and ``a`` the
actuator states (elevator, aileron, rudder, thrust). Holding q at its trim value holds the
receiver centre of mass at the contact position with wings level. K is an LQR gain designed
on the coupled linearization (:mod:`boomdyn.control.design`); the actuators are
:class:`boomdyn.control.actuators.Actuators` (rate and position limits, engine lag),
integrated as the controller's own states.

With the EB static, l is locked: its term is constant (zero at the trimmed extension), and the
thrust term in ``l - l_trim`` pushes the receiver along the boom until the EB slides back when a
slide has left it elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from boomdyn.control.actuators import RECEIVER_CHANNELS, STATE_NAMES, Actuators
from boomdyn.sim.feedback import checked_form, feedback_derivatives


@dataclass
class StationKeeping:
    """Continuous receiver controller (contract ``ContinuousController``).

    Parameters
    ----------
    K : (4, 16) gain on ``[q - q_trim (6), v (6), a - a_trim (4)]`` [rad/rad, rad s/rad, N/m ...]
    q_trim : (6,) trimmed coordinates [rad, m]
    a_trim : (4,) trimmed elevator, aileron, rudder [rad] and thrust [N]
    actuators : Actuators
    """

    K: np.ndarray
    q_trim: np.ndarray
    a_trim: np.ndarray
    actuators: Actuators
    name: str = "station_keeping"
    state_names: tuple = STATE_NAMES
    commands: dict = field(default_factory=lambda: {c: "position" for c in RECEIVER_CHANNELS})

    def initial_state(self, m) -> np.ndarray:
        """The actuators where the measurement says the surfaces are (trim if not given)."""
        s = getattr(m, "surfaces", None) or {}
        return np.array(
            [float(s.get(c, a)) for c, a in zip(RECEIVER_CHANNELS, self.a_trim, strict=True)]
        )

    def derivatives(self, t, x, m) -> np.ndarray:
        """The actuators' rates: the law of :mod:`boomdyn.sim.feedback` on this controller's
        form (the same kernel the compiled right-hand side runs)."""
        form = checked_form(self.feedback_form(), self.name, len(self.a_trim))
        return feedback_derivatives(form, m.q, m.v, x)

    def output(self, t, x, m) -> dict:
        return {c: float(v) for c, v in zip(RECEIVER_CHANNELS, x, strict=True)}

    def feedback_form(self) -> tuple:
        """This controller as data (:mod:`boomdyn.sim.feedback`): the gain on ``[q - q_trim,
        v, a - a_trim]``, the trim as references, the actuators' law, the channels its states
        drive."""
        return (self.K, self.q_trim, self.a_trim, *self.actuators.law(), RECEIVER_CHANNELS)


__all__ = ["StationKeeping"]
