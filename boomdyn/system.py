"""A configured coupled system: parameters + multibody model + aerodynamics + plant."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from .aerosource import AeroSource
from .coupled import CoupledModel
from .params import Config, FlightCondition, ReceiverPosition, load_config
from .plant import Plant


@dataclass
class System:
    """Everything a run needs, built once.

    Attributes
    ----------
    config : Config
    model : CoupledModel (friction from the config)
    aero : AeroSource or None (aerodynamics off)
    plant : Plant
    """

    config: Config
    model: CoupledModel
    aero: AeroSource | None
    plant: Plant

    @classmethod
    def build(cls, config: Config | str | Path | None = None, urdf: str | Path | None = None,
              aero: bool = True, backend: str = "pinocchio") -> System:
        """Build from a Config (or a TOML path, or None for the reference configuration).

        ``backend``: "pinocchio" or "kane" (the analytic cross-check model).
        """
        cfg = config if isinstance(config, Config) else load_config(config)
        from .model import load_multibody

        model = CoupledModel(load_multibody(urdf), cfg.friction)
        src = AeroSource(cfg, model.geometry) if aero else None
        return cls(config=cfg, model=model, aero=src, plant=Plant(model, aero=src,
                                                                  backend=backend))

    def with_condition(self, flight: FlightCondition | None = None,
                       receiver_position: ReceiverPosition | None = None) -> System:
        """Same model, another flight condition or receiver position."""
        cfg = replace(self.config, flight=flight or self.config.flight,
                      receiver_position=receiver_position or self.config.receiver_position)
        src = AeroSource(cfg, self.model.geometry) if self.aero is not None else None
        return System(config=cfg, model=self.model, aero=src,
                      plant=Plant(self.model, aero=src, backend=self.plant.backend))
