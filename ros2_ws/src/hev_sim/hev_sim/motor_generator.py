"""Permanent-magnet motor-generators MG1 (sun gear) and MG2 (ring gear, traction).

Torque envelope: |T| ≤ min(T_max, P_max/|ω|) for |ω| ≤ ω_max. Electrical power drawn from the DC
bus (positive = motoring, the architecture's sign convention), with η read from the efficiency map
at (ω, T) (a quarter map mirrored to all four quadrants):

    P_elec = P_mech / η   when P_mech = T·ω > 0 (motoring)
    P_elec = P_mech · η   when P_mech ≤ 0 (generating)

so the loss P_elec − P_mech is never negative.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hev_sim import loss_models
from hev_sim.configtools import ConfigError
from hev_sim.maps import NUMPY_OPS as _NP
from hev_sim.maps import Map1D, Map2D, load_matrix_csv, load_table_csv, speed_column

_RPM = math.pi / 30.0
_TINY_SPEED = 1e-9
"""Speed floor in the P/|ω| envelope (avoids 0/0), rad/s."""


@dataclass(frozen=True)
class MotorGeneratorParams:
    """Ratings, loss-model shape and optional map files of one electric machine."""

    power_max_w: float = field(default=50e3, metadata={"range": (1.0, 1e7)})
    """Maximum mechanical power, W (MG2 default: paper Table I, 50 kW)."""
    torque_max_nm: float = field(default=400.0, metadata={"range": (1.0, 1e5)})
    """Peak torque, Nm (MG2 default: paper Table I, 400 Nm)."""
    speed_max_rad_s: float = field(default=6000 * _RPM, metadata={"range": (1.0, 1e5)})
    """Maximum speed, rad/s (MG2 default: 6000 rpm, paper Table I)."""
    eff_peak: float = field(default=0.94, metadata={"range": (0.05, 0.999)})
    """Calibration target: peak map efficiency, – (MG2 ≈ 0.94; ORNL Prius Gen-2 tests)."""
    eff_floor: float = field(default=0.05, metadata={"range": (1e-3, 1.0)})
    """Lowest efficiency a map may report (keeps P_mech/η finite at standstill), –."""
    loss_copper_frac: float = field(default=1.0, metadata={"range": (0.0, 100.0)})
    """Copper-loss weight at peak torque, relative units (typical PMSM split, assumed)."""
    loss_iron_frac: float = field(default=0.12, metadata={"range": (0.0, 100.0)})
    """Iron-loss weight at maximum speed (∝ ω^1.5, Steinmetz), relative units (assumed)."""
    loss_mech_frac: float = field(default=0.05, metadata={"range": (0.0, 100.0)})
    """Friction/windage weight at maximum speed (∝ ω), relative units (assumed)."""
    loss_const_frac: float = field(default=0.002, metadata={"range": (0.0, 100.0)})
    """Constant (inverter switching) loss weight, relative units (assumed)."""
    loss_field_weakening_frac: float = field(default=0.3, metadata={"range": (0.0, 100.0)})
    """Field-weakening (d-axis copper) loss weight at maximum speed, ∝ ((ω−ω_b)/(ω_max−ω_b))² above
    base speed ω_b = P_max/T_max, relative units (assumed)."""
    map_speed_points: int = field(default=61, metadata={"range": (2, 10000)})
    """Speed grid points of the generated efficiency map, –."""
    map_torque_points: int = field(default=41, metadata={"range": (2, 10000)})
    """Torque grid points of the generated efficiency map, –."""
    eff_map_csv: str = ""
    """Optional CSV efficiency map (matrix format, fraction 0–1); '' = loss model."""
    torque_max_csv: str = ""
    """Optional CSV torque envelope (speed_rad_s|speed_rpm, torque_max_nm); '' = T/P envelope."""

    def __post_init__(self):
        if self.power_max_w > self.torque_max_nm * self.speed_max_rad_s:
            raise ConfigError("MotorGeneratorParams.power_max_w exceeds torque_max_nm × "
                              "speed_max_rad_s; fix the ratings")


@dataclass(frozen=True)
class MG1Params(MotorGeneratorParams):
    """MG1, the sun-side generator/starter: same model, its own ratings."""

    power_max_w: float = field(default=37.8e3, metadata={"range": (1.0, 1e7)})
    """Maximum mechanical power, W (≈ 37.8 kW, issue 2 / Prius THS-II MG1)."""
    torque_max_nm: float = field(default=75.0, metadata={"range": (1.0, 1e5)})
    """Peak torque, Nm (≈ 75 Nm, issue 2)."""
    speed_max_rad_s: float = field(default=10000 * _RPM, metadata={"range": (1.0, 1e5)})
    """Maximum speed, rad/s (10 000 rpm, issue 2)."""
    eff_peak: float = field(default=0.90, metadata={"range": (0.05, 0.999)})
    """Calibration target: peak map efficiency, – (MG1 ≈ 0.90, issue 2)."""


class MotorGenerator:
    """One electric machine: torque envelope, efficiency map, electrical power."""

    def __init__(self, params: MotorGeneratorParams = MotorGeneratorParams()):
        self.params = p = params
        self.torque_max_map = self._envelope(p)
        env = self.torque_max_map
        if p.eff_map_csv:
            w, t, v = load_matrix_csv(p.eff_map_csv)
            if np.any(v <= 0) or np.any(v > 1):
                raise ConfigError(f"{p.eff_map_csv}: efficiencies must lie in (0, 1]; is it in %?")
            self.eff_map = Map2D.from_grid(f"machine efficiency {p.eff_map_csv}", w, t,
                                           np.maximum(v, p.eff_floor))
        else:
            self.eff_map = loss_models.machine_eff_map(p, lambda w: env(_NP, w))

    @staticmethod
    def _envelope(p) -> Map1D:
        if p.torque_max_csv:
            t = load_table_csv(p.torque_max_csv, ("torque_max_nm",))["torque_max_nm"]
            return Map1D.from_points("machine torque_max", speed_column(p.torque_max_csv), t)
        w = np.linspace(0.0, p.speed_max_rad_s, 4 * p.map_speed_points)
        t = np.minimum(p.torque_max_nm, p.power_max_w / np.maximum(w, _TINY_SPEED))
        return Map1D.from_points("machine torque_max", w, t)

    def torque_max(self, o, speed_rad_s):
        """Torque limit (≥ 0) at a speed, Nm; symmetric for motoring and generating."""
        if self.params.torque_max_csv:
            return self.torque_max_map(o, o.abs(speed_rad_s))
        p = self.params                                  # the closed-form T/P envelope
        return o.minimum(p.torque_max_nm, p.power_max_w / o.maximum(o.abs(speed_rad_s), _TINY_SPEED))

    def efficiency(self, o, speed_rad_s, torque_nm):
        """Map efficiency at (ω, T), – (0–1)."""
        return self.eff_map(o, speed_rad_s, torque_nm)

    def electrical_power(self, o, power_mech_w, eff):
        """DC-bus power for a mechanical power and efficiency, W (positive = motoring)."""
        return o.where(power_mech_w > 0.0, power_mech_w / eff, power_mech_w * eff)

    def mechanical_power(self, o, power_elec_w, eff):
        """Inverse of :meth:`electrical_power` at a fixed efficiency, W."""
        return o.where(power_elec_w > 0.0, power_elec_w * eff, power_elec_w / eff)
