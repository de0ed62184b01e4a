"""The Prius parameter aggregate and the paper's Table I default configuration.

``prius()`` returns :class:`PriusParams` with every component at its cited default; ``load_prius``
reads overrides from YAML (e.g. ``config/prius.yaml``) through :mod:`hev_sim.configtools`, so a
file only lists what it changes and a typo is a :class:`~hev_sim.configtools.ConfigError` naming
the field.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hev_sim import configtools
from hev_sim.model.battery import BatteryParams
from hev_sim.model.engine import EngineParams
from hev_sim.model.motor_generator import MG1Params, MotorGeneratorParams
from hev_sim.model.planetary_gear import PlanetaryGearParams
from hev_sim.model.vehicle_body import VehicleBodyParams

DEFAULT_YAML = Path(__file__).resolve().parents[2] / "config" / "prius.yaml"
"""The package's Prius parameter file (source tree layout)."""


@dataclass(frozen=True)
class PriusParams:
    """Every parameter of the power-split Prius model (paper Table I defaults)."""

    body: VehicleBodyParams = field(default_factory=VehicleBodyParams)
    """Mass, road load and wheel."""
    gear: PlanetaryGearParams = field(default_factory=PlanetaryGearParams)
    """Planetary set and final drive."""
    engine: EngineParams = field(default_factory=EngineParams)
    """Engine ratings, maps and best-efficiency line."""
    mg1: MG1Params = field(default_factory=MG1Params)
    """MG1 (sun gear, generator/starter)."""
    mg2: MotorGeneratorParams = field(default_factory=MotorGeneratorParams)
    """MG2 (ring gear, traction motor)."""
    battery: BatteryParams = field(default_factory=BatteryParams)
    """Ni-MH pack."""
    engine_off_when_braking: bool = True
    """Switch the engine off whenever the wheels demand braking torque (as the paper's model does)."""
    projection_iterations: int = field(default=3, metadata={"range": (0, 20)})
    """Corrections of the engine power towards the battery limits before MG2/brake absorb the rest."""


def prius(**overrides) -> PriusParams:
    """Paper Table I Prius; ``overrides`` are dotted fields, e.g. ``prius(**{"battery.soc_min": 0.2})``."""
    base = PriusParams()
    return configtools.replace(base, **overrides) if overrides else base


def load_prius(path: str | Path = DEFAULT_YAML) -> PriusParams:
    """PriusParams from a YAML file of overrides (top-level section ``prius`` or the bare mapping).

    Raises:
        ConfigError: missing file, bad YAML, unknown field, out-of-range value.
    """
    data = configtools.read_yaml(path, what="Prius parameter file")
    if isinstance(data, dict) and "prius" in data:
        data = data["prius"] or {}
    return configtools.from_dict(PriusParams, data)
