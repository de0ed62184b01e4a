"""Longitudinal vehicle dynamics: the wheel torque, speed and power a speed trace demands.

Backward-facing (quasi-static): the cycle fixes speed v and acceleration a; the tractive force is

    F = m·a + m·g·f·cos(θ)·[v > 0] + ½·ρ·C_D·A·v² + m·g·sin(θ)

with rolling resistance only while moving (a car at rest rolls nowhere). Wheel torque T_w = F·r,
wheel speed ω_w = v / r, wheel power P_w = T_w·ω_w (positive = traction, negative = braking).
Rotating inertias are lumped into the mass (paper Table I gives none separately).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hev_sim.configtools import ConfigError
from hev_sim.model.states import WheelDemand

_POS = {"range": (1e-9, 1e9)}


@dataclass(frozen=True)
class VehicleBodyParams:
    """Road-load and wheel parameters (paper Table I, Toyota Prius)."""

    mass_kg: float = field(default=1449.0, metadata=_POS)
    """Vehicle test mass, kg (paper Table I)."""
    rolling_coeff: float = field(default=0.013, metadata={"range": (0.0, 0.1)})
    """Rolling-resistance coefficient f, – (paper Table I)."""
    drag_coeff: float = field(default=0.26, metadata={"range": (0.0, 2.0)})
    """Aerodynamic drag coefficient C_D, – (paper Table I)."""
    frontal_area_m2: float = field(default=2.23, metadata=_POS)
    """Frontal area A, m² (paper Table I)."""
    wheel_radius_m: float = field(default=0.287, metadata=_POS)
    """Dynamic wheel radius r, m (paper Table I)."""
    air_density_kg_m3: float = field(default=1.2, metadata={"range": (0.0, 2.0)})
    """Air density ρ, kg/m³ (paper code; ISA sea level at 20 °C ≈ 1.20)."""
    gravity_mps2: float = field(default=9.81, metadata=_POS)
    """Gravitational acceleration g, m/s² (standard gravity, rounded as in the paper code)."""

    def __post_init__(self):
        for name in ("mass_kg", "frontal_area_m2", "wheel_radius_m", "gravity_mps2"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"VehicleBodyParams.{name} must be > 0 (got {getattr(self, name)!r})")
        for name in ("rolling_coeff", "drag_coeff", "air_density_kg_m3"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"VehicleBodyParams.{name} must be ≥ 0 (got {getattr(self, name)!r})")


class VehicleBody:
    """Road load and wheel demand for given :class:`VehicleBodyParams`."""

    def __init__(self, params: VehicleBodyParams = VehicleBodyParams()):
        self.params = params
        p = params
        self._k_aero = 0.5 * p.air_density_kg_m3 * p.drag_coeff * p.frontal_area_m2
        self._f_roll_n = p.mass_kg * p.gravity_mps2 * p.rolling_coeff
        self._mg = p.mass_kg * p.gravity_mps2

    def forces(self, o, speed_mps, accel_mps2, grade_rad=0.0):
        """Tractive force split into inertia and road load.

        Args:
            o: array namespace (maps.NUMPY_OPS or maps.SCALAR_OPS).
            speed_mps: vehicle speed v ≥ 0, m/s.
            accel_mps2: acceleration a, m/s².
            grade_rad: road grade θ, rad (uphill positive).

        Returns:
            (force_inertia_n, force_road_n): m·a and rolling + aero + grade, N.
        """
        moving = speed_mps > 0.0
        if o.is_scalar:
            cos_g, sin_g = math.cos(grade_rad), math.sin(grade_rad)
            f_road = (o.where(moving, self._f_roll_n * cos_g, 0.0)
                      + self._k_aero * speed_mps * speed_mps + self._mg * sin_g)
        else:
            cos_g, sin_g = np.cos(grade_rad), np.sin(grade_rad)
            f_road = o.where(moving, self._f_roll_n * cos_g, 0.0) + self._k_aero * speed_mps * speed_mps
            if np.ndim(sin_g) or sin_g != 0.0:     # (level road: the sum is ≥ +0, adding 0 changes nothing)
                f_road = f_road + self._mg * sin_g
        return self.params.mass_kg * accel_mps2, f_road

    def wheel_demand(self, o, speed_mps, accel_mps2, grade_rad=0.0):
        """Wheel torque, speed and the power split of the demand.

        Returns:
            :class:`~hev_sim.model.states.WheelDemand`; the wheel power is the sum of the inertia
            and road-load powers (positive = traction).
        """
        f_in, f_road = self.forces(o, speed_mps, accel_mps2, grade_rad)
        r = self.params.wheel_radius_m
        p_in, p_road = f_in * speed_mps, f_road * speed_mps
        return WheelDemand(torque_wheel_nm=(f_in + f_road) * r, speed_wheel_rad_s=speed_mps / r,
                           power_inertia_w=p_in, power_road_load_w=p_road, power_wheel_w=p_in + p_road)

