"""Adaptive equivalent consumption minimisation strategy (A-ECMS).

At every step the policy evaluates the simulator for every engine power on a grid (0, 1, …,
56 kW; 0 W = engine off) at the current SoC and picks the command minimising the equivalent fuel

    m_eq(u) = fuel_g(u) + s · power_batt_w(u) · dt_s / LHV_J_per_g
              + unmet_penalty · power_unmet_w(u) · dt_s,

where ``power_batt_w`` is positive when discharging (electric energy spent is charged as fuel, a
charging step earns a credit). The equivalence factor follows the SoC with PI feedback around the
target (the SoC at the start of the cycle unless ``soc_target`` is set)::

    s = clip(s0 + kp · (soc_target − SoC) + ki · Σ (soc_target − SoC) · dt_s, s_min, s_max)

Tuning procedure (documented in docs/baselines.md): s0 is the charge-sustaining factor of a mixed
cycle (fuel-to-battery chain efficiency ≈ 1/(η_eng-path · η_batt-path)); kp is then raised until
every standard cycle ends within |ΔSoC| ≤ 0.02 — one setting for all cycles, no per-cycle tuning.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hev_sim.policy import PolicyInput


@dataclass(frozen=True)
class EcmsConfig:
    """Adaptive-ECMS parameters (one setting for every cycle)."""

    s0: float = field(default=2.5, metadata={"range": (0.0, 20.0)})
    """Nominal equivalence factor (fuel energy per battery energy), dimensionless."""
    kp: float = field(default=40.0, metadata={"range": (0.0, 1e4)})
    """Proportional SoC feedback on s, per unit SoC error."""
    ki: float = field(default=0.02, metadata={"range": (0.0, 1e3)})
    """Integral SoC feedback on s, per unit SoC error and second."""
    s_min: float = field(default=0.5, metadata={"range": (0.0, 20.0)})
    """Lower clamp of the equivalence factor."""
    s_max: float = field(default=6.0, metadata={"range": (0.0, 50.0)})
    """Upper clamp of the equivalence factor."""
    soc_target: Optional[float] = None
    """SoC the feedback holds; None = the SoC at the first step after reset()."""
    power_step_w: float = field(default=1000.0, metadata={"range": (1.0, 56e3)})
    """Engine power grid spacing searched each step, W."""
    unmet_penalty_g_per_j: float = field(default=1e-2, metadata={"range": (0.0, 1e6)})
    """Penalty on traction energy not delivered, g/J (never worth it)."""


class EcmsPolicy:
    """Adaptive ECMS as a :class:`hev_sim.policy.Policy` (vectorised over vehicles).

    Args:
        vehicle: the ``Powertrain`` it optimises over (the same one evaluated, normally).
        config: parameters; None = :class:`EcmsConfig` defaults.
        dt_s: control step, s.
    """

    def __init__(self, vehicle=None, config: EcmsConfig | None = None, dt_s: float = 1.0):
        from hev_sim.accounting import FUEL_LHV_J_PER_G
        from hev_sim.baselines.dp import power_grid

        if vehicle is None:
            from hev_sim.powertrain import Powertrain
            vehicle = Powertrain()
        self.vehicle, self.config, self.dt_s = vehicle, config or EcmsConfig(), float(dt_s)
        if self.config.s_min > self.config.s_max:
            raise ValueError("EcmsConfig: s_min must not exceed s_max")
        self.lhv_j_per_g = float(FUEL_LHV_J_PER_G)
        self.grid_w = power_grid(vehicle.params.engine.power_max_w, self.config.power_step_w)
        self.reset()

    def reset(self) -> None:
        """Clear the integrator and the target SoC (re-latched at the next step)."""
        self._integral: np.ndarray | None = None
        self._target: np.ndarray | None = None
        self.last_s: np.ndarray | None = None

    def equivalence_factor(self, soc: np.ndarray) -> np.ndarray:
        """Update the PI state with this step's SoC and return s (shape of soc)."""
        cfg = self.config
        if self._target is None:
            tgt = soc if cfg.soc_target is None else np.full_like(soc, cfg.soc_target)
            self._target, self._integral = np.array(tgt, dtype=float), np.zeros_like(soc, float)
        err = self._target - soc
        self._integral = self._integral + err * self.dt_s
        s = cfg.s0 + cfg.kp * err + cfg.ki * self._integral
        return np.clip(s, cfg.s_min, cfg.s_max)

    def act(self, inp: PolicyInput) -> np.ndarray:
        """Engine power command minimising equivalent fuel, W, shape ``inp.soc.shape``."""
        soc = np.asarray(inp.soc, dtype=float)
        s = self.equivalence_factor(soc)
        self.last_s = s
        r = self.vehicle.step(np.asarray(inp.speed_mps, float)[..., None],
                              np.asarray(inp.accel_mps2, float)[..., None],
                              self.grid_w, soc[..., None], dt_s=self.dt_s)
        cost = (np.asarray(r.fuel_g) + s[..., None] * np.asarray(r.power_batt_w) * self.dt_s
                / self.lhv_j_per_g
                + self.config.unmet_penalty_g_per_j * np.asarray(r.power_unmet_w) * self.dt_s)
        return self.grid_w[np.argmin(cost, axis=-1)]
