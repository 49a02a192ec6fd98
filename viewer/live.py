"""Live view of a run while it integrates (``boomdyn run ... --view``)."""

from __future__ import annotations

import time

import numpy as np

from .replay import build
from .server import OwnedViewer


class LiveView:
    """Updates the scene from the simulator's progress callback, at most ``fps`` times a second
    of wall time."""

    def __init__(self, coupled_model, fps=30.0):
        self.ov = OwnedViewer()
        self.scene = build(self.ov.vis)
        self.model = coupled_model
        self.dt = 1.0 / fps
        self._last = 0.0

    def callback(self, t, y):
        now = time.monotonic()
        if now - self._last < self.dt:
            return
        self._last = now
        self.scene.show(y[:6], np.zeros(3), "moving" if y[8] != 0.0 else "static")

    def close(self):
        self.ov.close()
