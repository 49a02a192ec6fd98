"""Cost of one public ``CoupledModel.forward_dynamics`` call and of the simulator's plant
evaluation, as ratios to a bare ``pin.aba`` call on the same model, measured in this run.

Run: ``make bench`` (or ``.venv/bin/python benchmarks/bench_rhs.py``).
"""

import timeit

import numpy as np
import pinocchio as pin

import boomdyn


def best_us(fn, number=2000, repeat=7):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def main():
    m = boomdyn.CoupledModel.from_urdf()
    rng = np.random.default_rng(0)
    q = np.radians([1.0, 33.7, 0.0, 0.5, 32.1, -0.4])
    q[2] = 0.92
    v = rng.normal(0, 0.05, 6)
    qp, vp = m.to_pin(q), m.to_pin(v)
    tau = np.zeros(6)
    fext = pin.StdVec_Force()
    for _ in range(m.model.njoints):
        fext.append(pin.Force.Zero())
    applied = {b: (rng.normal(0, 1e3, 3), rng.normal(0, 1e3, 3))
               for b in ("fixed_boom", "extension_boom", "receiver")}
    t_aba = best_us(lambda: pin.aba(m.model, m.data, qp, vp, tau, fext))
    t_fd = best_us(lambda: m.forward_dynamics(q, v, "moving", applied, direction=1.0))
    t_fds = best_us(lambda: m.forward_dynamics(q, v, "static", applied))
    print(f"bare pin.aba (with fext)                       : {t_aba:8.2f} us   1.0x")
    print(f"forward_dynamics moving, 3 applied wrenches    : {t_fd:8.2f} us "
          f"{t_fd / t_aba:6.1f}x")
    print(f"forward_dynamics static, 3 applied wrenches    : {t_fds:8.2f} us "
          f"{t_fds / t_aba:6.1f}x")


if __name__ == "__main__":
    main()
