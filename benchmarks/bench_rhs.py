"""Right-hand side cost as ratios to a bare ``pin.aba`` call on the same model, in one run.

1. the full right-hand side exactly as the integrator calls it (``Plant.rhs``: kinematics,
   aerodynamics of the three bodies, dynamics, holding force), EB moving and static;
2. the public ``CoupledModel.forward_dynamics`` with three applied wrenches (and its loads);
3. ``Plant.evaluate`` (right-hand side plus nozzle loads and F12).

Run: ``make bench`` (or ``.venv/bin/python benchmarks/bench_rhs.py``).
"""

import timeit

import numpy as np
import pinocchio as pin

from boomdyn.system import System
from boomdyn.trim import trim


def best_us(fn, number=5000, repeat=7):
    fn()  # warm (numba kernels compiled or loaded from cache)
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def main():
    s = System.build()
    tr = trim(s)
    m, plant = s.model, s.plant
    rng = np.random.default_rng(0)
    y = np.r_[tr.q, rng.normal(0, 0.02, 6)]
    q, v = y[:6], y[6:]
    qp, vp = m.to_pin(q), m.to_pin(v)
    tau = np.zeros(6)
    fext = pin.StdVec_Force()
    for _ in range(m.model.njoints):
        fext.append(pin.Force(rng.normal(0, 1e3, 6)))
    applied = {
        b: (rng.normal(0, 1e3, 3), rng.normal(0, 1e3, 3))
        for b in ("fixed_boom", "extension_boom", "receiver")
    }
    dy = np.empty(12)
    t_aba = best_us(lambda: pin.aba(m.model, m.data, qp, vp, tau, fext))
    rows = [
        (
            "Plant.rhs, EB moving (integrator's call)",
            best_us(lambda: plant.rhs(0.0, y, ("moving", 1.0), tr.inputs, dy)),
        ),
        (
            "Plant.rhs, EB static (integrator's call)",
            best_us(lambda: plant.rhs(0.0, y, ("static", 0.0), tr.inputs, dy)),
        ),
        (
            "Plant.evaluate, EB moving (+ loads)",
            best_us(lambda: plant.evaluate(0.0, y, ("moving", 1.0), tr.inputs)),
        ),
        (
            "forward_dynamics moving, 3 applied wrenches",
            best_us(lambda: m.forward_dynamics(q, v, "moving", applied, direction=1.0)),
        ),
        (
            "forward_dynamics static, 3 applied wrenches",
            best_us(lambda: m.forward_dynamics(q, v, "static", applied)),
        ),
    ]
    print(f"{'bare pin.aba (with fext)':46s}: {t_aba:8.2f} us    1.0x")
    for name, t in rows:
        print(f"{name:46s}: {t:8.2f} us {t / t_aba:6.1f}x")


if __name__ == "__main__":
    main()
