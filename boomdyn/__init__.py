"""boomdyn: boom-receptacle aerial refueling in coupled mode (Yang, Yang & Lu 2017).

The coupled tanker-boom-receiver system is described by ``models/boom_receiver.urdf`` and its
dynamics come from Pinocchio; an independent Kane model cross-checks it.
"""

from .coupled import BodyKinematics, CoupledModel, DynamicsOutput
from .errors import BoomdynError, ConfigError, TrimError
from .kinematics import COORDINATES
from .params import Config, load_config

__all__ = [
    "COORDINATES",
    "BodyKinematics",
    "BoomdynError",
    "Config",
    "ConfigError",
    "CoupledModel",
    "DynamicsOutput",
    "TrimError",
    "load_config",
]
__version__ = "0.1.0"
