"""A user-written controller: a PD law on the nozzle loads driving the boom surfaces' rates, run
with ``boomdyn.simulate`` on the paper's fig7 case (receiver 0.1 m up and moving 0.1 m/s right,
paper section 3.3) and compared with the fuzzy ALAS and with no boom control. The RMS is taken
over the evenly spaced rows only (``r.on_grid()``: the rows at event instants left out).

What it shows (measured): the proportional law alone alleviates the loads about as well as the
fuzzy ALAS (both command a surface rate from the load); a derivative term on the sampled loads
(50 Hz) makes it worse, since the nozzle load has fast content that the difference amplifies.

Run: ``python docs/examples/user_controller.py``
"""

import math

import numpy as np

import boomdyn


class LoadPD:
    """Sampled PD law on the nozzle loads, commanding the boom surfaces' rates (signs as the
    ALAS: the elevator opposes fz, the rudder follows fy). The simulator holds each rate until
    the next sample (zero-order hold) and applies the surfaces' rate and position limits.

    kp [rad/s per N], kd [rad per N], sample_time_s [s]."""

    name = "load_pd"
    commands = {"boom_elevator": "rate", "boom_rudder": "rate"}

    def __init__(self, kp=5e-4, kd=0.0, sample_time_s=0.02):
        self.kp, self.kd, self.sample_time_s = kp, kd, sample_time_s
        self.reset()

    def reset(self):
        self.last = None  # its own discrete state: the loads at the previous sample

    def update(self, m):
        fy, fz = m.nozzle_load_B[1], m.nozzle_load_B[2]
        dfy = dfz = 0.0
        if self.last is not None:
            dfy = (fy - self.last[0]) / self.sample_time_s
            dfz = (fz - self.last[1]) / self.sample_time_s
        self.last = (fy, fz)
        return {
            "boom_elevator": -self.kp * fz - self.kd * dfz,
            "boom_rudder": self.kp * fy + self.kd * dfy,
        }


def main():
    system = boomdyn.System.build()
    tr = boomdyn.trim(system, raise_on_failure=True)
    case = boomdyn.load_scenario("fig7").cases[0]  # the paper's fig7: 0.1 m up, 0.1 m/s right
    y0 = boomdyn.disturbed_state(
        system.model,
        tr.q,
        dp_T=case.displacement,
        dv_T=case.velocity,
        convention=case.velocity_convention,
    )
    sas = boomdyn.ReceiverAugmentation.from_config(system.config.augmentation, tr.alpha)
    ba = system.config.boom_aero
    alas = boomdyn.load_alas(rate_limits=(ba.elevator.rate_limit, ba.rudder.rate_limit))
    runs = {  # the receiver's augmentation first, then the boom controller
        "no boom control": [sas],
        "fuzzy ALAS": [sas, alas],
        "user P": [sas, LoadPD()],
        "user PD": [sas, LoadPD(kd=2e-5)],
    }
    print(f"{'controllers':16s} {'status':10s} {'rms fz N':>9s} {'peak |fz|, t > 1 s':>19s}")
    rms = {}
    for label, controllers in runs.items():
        r = boomdyn.simulate(
            system,
            y0,
            20.0,
            inputs=tr.inputs,
            envelope=system.config.envelope,
            controllers=controllers,
        )
        fz = r.nozzle_load_B[r.on_grid(), 2]  # the uniform rows: no extra rows at events
        rms[label] = math.sqrt(float(np.mean(fz**2)))
        late = float(np.max(np.abs(r.nozzle_load_B[r.t > 1.0, 2])))
        print(f"{label:16s} {r.status:10s} {rms[label]:9.0f} {late:19.0f}")
    assert rms["user P"] < 0.5 * rms["no boom control"], "the P law should alleviate the load"


if __name__ == "__main__":
    main()
