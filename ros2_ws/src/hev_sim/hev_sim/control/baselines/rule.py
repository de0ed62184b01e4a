"""Rule-based EMS: a thermostat (engine on/off with hysteresis) plus a power follower.

Rules, evaluated every step with P_dem = the wheel traction demand (W, + traction) and the SoC:

1. **Engine start** when P_dem + P_charge > ``power_on_w``, or SoC < ``soc_low``, or the speed
   exceeds ``speed_ev_max_mps`` (pure-electric driving above it spins MG1 too fast in a Prius).
2. **Engine stop** when P_dem + P_charge < ``power_off_w`` and SoC > ``soc_low`` and the speed is
   below ``speed_ev_max_mps`` (hysteresis: power_off_w < power_on_w, so it does not chatter).
   The engine is always off at standstill or when braking (P_dem ≤ 0) unless SoC < soc_low.
3. **Power follower** while on: P_eng = clip(P_dem / ``drive_eff`` + P_charge, ``power_min_on_w``,
   P_max) with the charge-sustaining term P_charge = ``charge_gain_w`` · (SoC_target − SoC).

SoC_target is the SoC at the first step after reset() (or ``soc_target``), lowered at speed by the
share ``kinetic_soc_eff`` of the kinetic energy the next stop will return to the pack.
Thresholds are the defaults below (chosen once for all cycles; see docs/baselines.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hev_sim.control.baselines.ecms import kinetic_soc_offset
from hev_sim.control.policy import PolicyInput
from hev_sim.model.powertrain import Powertrain


@dataclass(frozen=True)
class RuleConfig:
    """Thermostat / power-follower thresholds."""

    power_on_w: float = field(default=12e3, metadata={"range": (0.0, 56e3)})
    """Demand + charge request above which the engine starts, W."""
    power_off_w: float = field(default=6e3, metadata={"range": (0.0, 56e3)})
    """Demand + charge request below which the engine stops, W (< power_on_w: hysteresis)."""
    speed_ev_max_mps: float = field(default=18.0, metadata={"range": (0.0, 60.0)})
    """Above this speed the engine stays on (pure-EV limit, ≈ 65 km/h), m/s."""
    soc_low: float = field(default=0.45, metadata={"range": (0.0, 1.0)})
    """Below this SoC the engine runs (and charges) regardless of demand."""
    soc_target: Optional[float] = None
    """SoC the charge term holds; None = the SoC at the first step after reset()."""
    charge_gain_w: float = field(default=600e3, metadata={"range": (0.0, 1e7)})
    """Charge request per unit SoC deficit, W (0.01 SoC below target → 6 kW)."""
    power_min_on_w: float = field(default=8e3, metadata={"range": (0.0, 56e3)})
    """Least engine power while running (keeps it out of its least efficient region), W."""
    drive_eff: float = field(default=0.9, metadata={"range": (0.1, 1.0)})
    """Assumed engine-to-wheel efficiency of the electric path, used to size P_eng."""
    kinetic_soc_eff: float = field(default=0.5, metadata={"range": (0.0, 1.0)})
    """Share of the kinetic energy expected back at the next stop (lowers the target at speed)."""


class RuleBasedPolicy:
    """The thermostat / power-follower strategy as a :class:`hev_sim.control.policy.Policy`.

    Args:
        vehicle: the ``Powertrain`` (used for the wheel demand and the engine rating).
        config: thresholds; None = :class:`RuleConfig` defaults.
        dt_s: control step, s.
    """

    def __init__(self, vehicle=None, config: RuleConfig | None = None, dt_s: float = 1.0):
        if vehicle is None:
            vehicle = Powertrain()
        self.vehicle, self.config, self.dt_s = vehicle, config or RuleConfig(), float(dt_s)
        if self.config.power_off_w > self.config.power_on_w:
            raise ValueError("RuleConfig: power_off_w must not exceed power_on_w (hysteresis)")
        self.power_max_w = float(vehicle.params.engine.power_max_w)
        self.reset()

    def reset(self) -> None:
        """Engine off, target SoC re-latched at the next step."""
        self._on: np.ndarray | None = None
        self._target: np.ndarray | None = None

    def wheel_demand_w(self, inp: PolicyInput) -> np.ndarray:
        """Traction power demand at the wheel, W (+ traction), from the simulator."""
        r = self.vehicle.step(np.asarray(inp.speed_mps, float), np.asarray(inp.accel_mps2, float),
                              np.zeros(np.shape(inp.soc)), np.asarray(inp.soc, float), dt_s=self.dt_s)
        return np.asarray(r.power_wheel_w, dtype=float)

    def act(self, inp: PolicyInput) -> np.ndarray:
        """Engine power command, W, shape ``inp.soc.shape`` (0 W = off)."""
        cfg, soc = self.config, np.asarray(inp.soc, dtype=float)
        if self._target is None:
            tgt = soc if cfg.soc_target is None else np.full_like(soc, cfg.soc_target)
            self._target, self._on = np.array(tgt, float), np.zeros(soc.shape, bool)
        p_dem = self.wheel_demand_w(inp)
        target = self._target - kinetic_soc_offset(self.vehicle, inp.speed_mps, cfg.kinetic_soc_eff)
        p_charge = cfg.charge_gain_w * (target - soc)
        request = p_dem + p_charge
        fast = np.asarray(inp.speed_mps, float) > cfg.speed_ev_max_mps
        low = soc < cfg.soc_low
        start = (request > cfg.power_on_w) | low | fast
        stop = (request < cfg.power_off_w) & ~low & ~fast
        on = np.where(self._on, ~stop, start)
        on &= (p_dem > 0.0) | low
        self._on = on
        p_eng = np.clip(np.maximum(p_dem, 0.0) / cfg.drive_eff + p_charge,
                        cfg.power_min_on_w, self.power_max_w)
        return np.where(on, p_eng, 0.0)
