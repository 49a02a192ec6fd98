"""Wind source: the MIL-F-8785C 1-cosine discrete gust (:mod:`aero.gust`), frozen in the air."""

from __future__ import annotations

import numpy as np

from aero.gust import DiscreteGust, gust_kernel
from boomdyn.sim.protocols import AddingWindSource


class GustWind(AddingWindSource):
    """A :class:`~boomdyn.sim.protocols.WindSource`: one discrete gust at flight speed ``V``
    [m/s]. :meth:`reaching` places the gust's front at a point at a given time."""

    name = "gust"

    def __init__(self, gust: DiscreteGust, V: float):
        self.gust, self.V = gust, float(V)
        self._d = np.asarray(gust.direction_T, float)
        self._full = 1 if gust.shape == "full" else 0

    @classmethod
    def reaching(cls, x_T: float, t0: float, V: float, **gust) -> GustWind:
        """The gust whose front reaches along-track position ``x_T`` [m] of S_T at ``t0`` [s]
        (its start in the air coordinate is X0 = x_T + V t0); ``gust``: amplitude, length,
        direction_T, shape of :class:`aero.gust.DiscreteGust`."""
        return cls(DiscreteGust(start=x_T + V * t0, **gust), V)

    def add_wind_T(self, t: float, p_T: np.ndarray, out: np.ndarray) -> None:
        """``out += wind_T(t, p_T)`` in place (C-contiguous float arrays; the hot path)."""
        g = self.gust
        gust_kernel(g.amplitude, g.length, g.start, self._full, self.V * t, p_T, self._d, out)
