"""Receiver actuators and engine: first-order surfaces with position and rate limits, and a
first-order engine lag (F-16 class, Stevens & Lewis, *Aircraft Control and Simulation*: surfaces
20.2/(s + 20.2), elevator +-25 deg, +-60 deg/s; aileron +-21.5 deg, +-80 deg/s; rudder +-30 deg,
+-120 deg/s; engine power lag 1/rtau = 1 s for small throttle changes).

State ``a = (elevator, aileron, rudder [rad], thrust [N])``, absolute values. A command beyond a
position limit is clipped; a surface's rate ``bw (cmd - a)`` is clipped at its rate limit; the
thrust follows ``(cmd - T) / tau`` with the command clipped to ``0 ... thrust_max``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from boomdyn.base.params import Config
from boomdyn.sim.feedback import actuator_rate

#: the channels the receiver actuators drive (contract CHANNELS order)
RECEIVER_CHANNELS = ("receiver_elevator", "receiver_aileron", "receiver_rudder", "receiver_thrust")
STATE_NAMES = ("elevator", "aileron", "rudder", "thrust")


@dataclass(frozen=True)
class Actuators:
    """Receiver actuators (module doc).

    bandwidth [rad/s]; limits (3,) [rad]; rates (3,) [rad/s]; engine_lag [s]; thrust_max [N].
    """

    bandwidth: float
    limits: tuple
    rates: tuple
    engine_lag: float
    thrust_max: float

    @classmethod
    def from_config(cls, config: Config) -> Actuators:
        ra, act = config.receiver_aero, config.receiver_actuators
        return cls(
            bandwidth=act.bandwidth,
            limits=(ra.de_limit, ra.da_limit, ra.dr_limit),
            rates=(act.de_rate, act.da_rate, act.dr_rate),
            engine_lag=act.engine_lag,
            thrust_max=ra.thrust_max,
        )

    def law(self) -> tuple:
        """(bandwidth, command lo, command hi, rate) per channel, the form of
        :func:`boomdyn.sim.feedback.actuator_rate`: the engine's ``(cmd - T) / tau`` as a
        bandwidth 1/tau with no rate limit."""
        lim = np.asarray(self.limits, dtype=float)
        return (
            np.array([self.bandwidth] * 3 + [1.0 / self.engine_lag]),
            np.r_[-lim, 0.0],
            np.r_[lim, self.thrust_max],
            np.r_[np.asarray(self.rates, dtype=float), np.inf],
        )

    def derivatives(self, a, cmd) -> np.ndarray:
        """da/dt for state ``a`` (4,) under command ``cmd`` (4,) [rad/s, N/s]."""
        bw, lo, hi, rate = self.law()
        return np.array(
            [
                actuator_rate(bw[i], lo[i], hi[i], rate[i], float(cmd[i]), float(a[i]))
                for i in range(4)
            ]
        )

    def linear(self) -> tuple[np.ndarray, np.ndarray]:
        """(A_a, B_a) of the unsaturated actuators, a' = A_a a + B_a cmd."""
        p = np.array([self.bandwidth] * 3 + [1.0 / self.engine_lag])
        return -np.diag(p), np.diag(p)


__all__ = ["Actuators", "RECEIVER_CHANNELS", "STATE_NAMES"]
