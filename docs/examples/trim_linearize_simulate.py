"""Trim -> linearize -> simulate -> plot: the coupled system's slowest static-EB mode, and a run
from a 0.3 m vertical displacement (writes trim_linearize_simulate.png to the folder given as
the first argument, default a temporary folder)."""

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import boomdyn  # noqa: E402

system = boomdyn.System.build()
tr = boomdyn.trim(system, raise_on_failure=True)
lin = boomdyn.linearize(system, tr, "static")  # A matrix and modes about the trim
slow = min((m for m in lin.modes if abs(m.eigenvalue) > 1e-6), key=lambda m: abs(m.eigenvalue))
print(f"{lin.label}: {len(lin.modes)} modes; slowest {slow.eigenvalue:.3f} 1/s ({slow.dominant})")

y0 = boomdyn.disturbed_state(system.model, tr.q, dp_T=(0.0, 0.0, 0.3))
r = boomdyn.simulate(system, y0, 10.0, inputs=tr.inputs, envelope=system.config.envelope)
print(
    f"simulate: {r.status}, {len(r.t)} samples, peak |fz| {abs(r.nozzle_load_B[:, 2]).max():.0f} N"
)

fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
a1.plot(r.t, r.nozzle_load_B[:, 1], label="fy")
a1.plot(r.t, r.nozzle_load_B[:, 2], label="fz")
a1.set_ylabel("nozzle load [N]")
a1.legend()
a2.plot(r.t, r.state("theta"), label="theta")
a2.set_ylabel("theta [rad]")
a2.set_xlabel("t [s]")
out = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp()) / "trim_linearize_simulate.png"
fig.savefig(out, dpi=80)
print(f"wrote {out}")
