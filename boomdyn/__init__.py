"""boomdyn: boom-receptacle aerial refueling in coupled mode (Yang, Yang & Lu 2017).

The coupled tanker-boom-receiver system is described by ``models/boom_receiver.urdf`` and its
dynamics come from Pinocchio; an independent Kane model cross-checks it.

Layers (imports run only downward, ``tests/test_layers.py`` checks it)::

    boomdyn.cli                         command line
    boomdyn.study                       scenarios, runs, the paper's study, sweeps, findings
    boomdyn.control                     controllers (fuzzy ALAS, ...)
    boomdyn.analysis                    trim, modes, check
    boomdyn.sim                         plant, system, simulator, environment
    boomdyn.dynamics                    URDF model, coupled dynamics, kinematics, Kane
    aero                                atmosphere and aerodynamics (no Pinocchio)
    boomdyn.numerics                    Runge-Kutta steppers and tables, root finders
    boomdyn.base                        errors, parameters, atomic files, numba shim

The public names below resolve lazily (module ``__getattr__``, as numpy and scipy do), so that
``import boomdyn`` loads neither Pinocchio nor numba until a name that needs them is used.
"""

from importlib import import_module

__version__ = "0.1.0"

#: public name -> module that defines it
_PUBLIC = {
    "BodyKinematics": "boomdyn.dynamics.coupled",
    "CoupledModel": "boomdyn.dynamics.coupled",
    "DynamicsOutput": "boomdyn.dynamics.coupled",
    "COORDINATES": "boomdyn.dynamics.kinematics",
    "BoomdynError": "boomdyn.base.errors",
    "ConfigError": "boomdyn.base.errors",
    "TrimError": "boomdyn.base.errors",
    "SolverError": "boomdyn.base.errors",
    "Config": "boomdyn.base.params",
    "load_config": "boomdyn.base.params",
    "System": "boomdyn.sim.system",
    "Inputs": "boomdyn.sim.plant",
    "Plant": "boomdyn.sim.plant",
    "SimOptions": "boomdyn.sim.simulate",
    "SimResult": "boomdyn.sim.simulate",
    "simulate": "boomdyn.sim.simulate",
    "UNTRIMMED": "boomdyn.sim.simulate",
    "UntrimmedRunWarning": "boomdyn.sim.simulate",
    "NoEnvelopeWarning": "boomdyn.sim.simulate",
    "trim": "boomdyn.analysis.trim",
    "TrimResult": "boomdyn.analysis.trim",
    "linearize": "boomdyn.control.receiver_control",
    "LinearModel": "boomdyn.analysis.linearize",
    "run_scenario": "boomdyn.study.runner",
    "Measurement": "boomdyn.sim.protocols",
    "SampledController": "boomdyn.sim.protocols",
    "ContinuousController": "boomdyn.sim.protocols",
    "WindSource": "boomdyn.sim.protocols",
    "PluginError": "boomdyn.sim.protocols",
    "TurbulenceWind": "boomdyn.sim.wind_turbulence",
    "GustWind": "boomdyn.sim.wind_gust",
    "WakeWind": "boomdyn.sim.wind_wake",
    "Environment": "boomdyn.study.environment",
    "CHANNELS": "boomdyn.sim.protocols",
    "ChannelLimits": "boomdyn.sim.protocols",
    "ReceiverAugmentation": "boomdyn.sim.augmentation",
    "FuzzyALAS": "boomdyn.control.alas",
    "load_alas": "boomdyn.control.alas",
    "disturbed_state": "boomdyn.sim.disturbance",
    "load_scenario": "boomdyn.study.scenario",
    "load_campaign": "boomdyn.study.campaign",
    "clopper_pearson": "boomdyn.study.mcstats",
}

__all__ = sorted(_PUBLIC) + ["__version__"]


def __getattr__(name):
    if name in _PUBLIC:
        value = getattr(import_module(_PUBLIC[name]), name)
        globals()[name] = value  # resolve once
        return value
    raise AttributeError(f"module 'boomdyn' has no attribute {name!r}")


def __dir__():
    return __all__
