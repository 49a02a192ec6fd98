"""``boomdyn view RESULT.csv``: replay a run as a meshcat animation, or write it as a self-contained
HTML file that opens offline."""

from __future__ import annotations

import csv
import math
import os
import tempfile
import time

import numpy as np

from boomdyn import COORDINATES, CoupledModel
from boomdyn.model import default_urdf_path

from .scene import BoomScene
from .server import OwnedViewer

DEG = math.pi / 180.0


def read_result_csv(path):
    """(t [s], Q [rad, m] (n, 6), loads [N] (n, 3), EB states) from a boomdyn result CSV."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path}: no samples")
    need = ["t_s", "fx_N", "fy_N", "fz_N", "eb_state"] + [
        f"{c}_deg" if c != "l" else "l_m" for c in COORDINATES]
    missing = [k for k in need if k not in rows[0]]
    if missing:
        raise ValueError(f"{path}: not a boomdyn result (missing columns {', '.join(missing)})")
    t = np.array([float(r["t_s"]) for r in rows])
    Q = np.array([[float(r[f"{c}_deg"]) * DEG if c != "l" else float(r["l_m"])
                   for c in COORDINATES] for r in rows])
    F = np.array([[float(r["fx_N"]), float(r["fy_N"]), float(r["fz_N"])] for r in rows])
    F = np.nan_to_num(F)
    return t, Q, F, [r["eb_state"] for r in rows]


def build(vis, urdf=None):
    model = CoupledModel.from_urdf(urdf)
    path = urdf or default_urdf_path()
    with open(path) as fh:
        return BoomScene(vis, model, fh.read())


def replay(csv_path, speed=1.0, html=None, hold=None, urdf=None, quiet=False) -> int:
    """Show a run; with ``html`` write the page and return; else hold until Ctrl-C / SIGTERM
    (or for ``hold`` seconds)."""
    t, Q, F, states = read_result_csv(csv_path)
    with OwnedViewer(quiet=quiet) as ov:
        scene = build(ov.vis, urdf)
        scene.show(Q[0], F[0], states[0])
        ov.vis.set_animation(scene.animation(t, Q, F, states, speed=speed), play=True,
                             repetitions=1)
        if html:
            page = ov.vis.static_html()
            d = os.path.dirname(os.path.abspath(html))
            fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=".html")
            with os.fdopen(fd, "w") as fh:
                fh.write(page)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600: a page is for sharing
            os.replace(tmp, html)
            if not quiet:
                print(f"wrote {html} ({len(page) / 1e3:.0f} kB, opens offline)")
            return 0
        if not quiet:
            print(f"replaying {csv_path} ({t[-1]:.1f} s at speed {speed:g}); Ctrl-C to stop",
                  flush=True)
        try:
            t_end = time.monotonic() + hold if hold is not None else math.inf
            while time.monotonic() < t_end:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
    return 0
