"""Adaptive equivalent consumption minimisation strategy (A-ECMS).

At every step the policy evaluates the simulator for every engine power on a grid (0, 1, …,
56 kW; 0 W = engine off) at the current SoC and picks the command minimising the equivalent fuel

    m_eq(u) = fuel_g(u) + s · Q·V_nom·(SoC − SoC_next(u)) / LHV_J_per_g
              + unmet_penalty · power_unmet_w(u) · dt_s  (+ start_penalty_g if the engine starts),

i.e. the stored-energy change (the quantity the SoC correction of :mod:`hev_sim.model.accounting`
values) — not the terminal power, whose I²R loss would make charging look cheaper than it is and
drive a constant-s ECMS to the SoC ceiling. Spending charge costs fuel; charging earns a credit.
The equivalence factor follows the SoC with PI feedback around the target (the SoC at the start
of the cycle unless ``soc_target`` is set)::

    s = clip(s0 + kp · e + ki · Σ e · dt_s, s_min, s_max),   e = SoC_target(v) − SoC,
    SoC_target(v) = soc_target − η_kin · ½ m v² / (Q · V_nom)

The speed-dependent target leaves room for the kinetic energy the next stop will recover
(``kinetic_soc_eff`` = η_kin), and an engine start costs ``start_penalty_g`` to damp chatter.

Tuning procedure (docs/baselines.md), one setting for every cycle: s0 = the DP costate
−∂J/∂SoC · LHV/(Q·V_nom) along the optimal path (median 2.86 NEDC, 2.83 UDDS, 2.77 HWFET: it is
nearly constant, so a constant s is near-optimal); then kp raised until every standard cycle ends
within |ΔSoC| ≤ 0.02 (kp = 40, with the kinetic-energy target at η_kin = 0.5).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hev_sim.control.baselines.dp.grid import power_grid
from hev_sim.control.policy import PolicyInput
from hev_sim.model.powertrain import Powertrain
from hev_sim.units import FUEL_LHV_J_PER_G, JOULES_PER_AMPERE_HOUR_VOLT


@dataclass(frozen=True)
class EcmsConfig:
    """Adaptive-ECMS parameters (one setting for every cycle)."""

    s0: float = field(default=2.8, metadata={"range": (0.0, 20.0)})
    """Nominal equivalence factor (fuel energy per stored battery energy), – (DP costate ≈ 2.8)."""
    kp: float = field(default=40.0, metadata={"range": (0.0, 1e4)})
    """Proportional SoC feedback on s, per unit SoC error."""
    ki: float = field(default=0.0, metadata={"range": (0.0, 1e3)})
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
    start_penalty_g: float = field(default=0.0, metadata={"range": (0.0, 100.0)})
    """Fuel-equivalent cost of an engine start, g (damps on/off chatter; ≈ a second of idling)."""
    kinetic_soc_eff: float = field(default=0.5, metadata={"range": (0.0, 1.0)})
    """Share of the kinetic energy expected back in the pack at the next stop (SoC target offset)."""


class EcmsPolicy:
    """Adaptive ECMS as a :class:`hev_sim.control.policy.Policy` (vectorised over vehicles).

    Args:
        vehicle: the ``Powertrain`` it optimises over (the same one evaluated, normally).
        config: parameters; None = :class:`EcmsConfig` defaults.
        dt_s: control step, s.
    """

    def __init__(self, vehicle=None, config: EcmsConfig | None = None, dt_s: float = 1.0):

        if vehicle is None:
            vehicle = Powertrain()
        self.vehicle, self.config, self.dt_s = vehicle, config or EcmsConfig(), float(dt_s)
        if self.config.s_min > self.config.s_max:
            raise ValueError("EcmsConfig: s_min must not exceed s_max")
        self.lhv_j_per_g = float(FUEL_LHV_J_PER_G)
        batt = vehicle.params.battery
        self.energy_per_soc_j = batt.capacity_ah * batt.voltage_nom_v * JOULES_PER_AMPERE_HOUR_VOLT
        self.grid_w = power_grid(vehicle.params.engine.power_max_w, self.config.power_step_w)
        self.reset()

    def reset(self) -> None:
        """Clear the integrator, the engine state and the target SoC (re-latched next step)."""
        self._integral: np.ndarray | None = None
        self._target: np.ndarray | None = None
        self._on: np.ndarray | None = None
        self.last_s: np.ndarray | None = None

    def equivalence_factor(self, soc: np.ndarray, speed_mps=0.0) -> np.ndarray:
        """Update the PI state with this step's SoC (and speed) and return s (shape of soc)."""
        cfg = self.config
        if self._target is None:
            tgt = soc if cfg.soc_target is None else np.full_like(soc, cfg.soc_target)
            self._target, self._integral = np.array(tgt, dtype=float), np.zeros_like(soc, float)
        target = self._target - kinetic_soc_offset(self.vehicle, speed_mps, cfg.kinetic_soc_eff)
        err = target - soc
        self._integral = self._integral + err * self.dt_s
        s = cfg.s0 + cfg.kp * err + cfg.ki * self._integral
        return np.clip(s, cfg.s_min, cfg.s_max)

    def act(self, inp: PolicyInput) -> np.ndarray:
        """Engine power command minimising equivalent fuel, W, shape ``inp.soc.shape``."""
        cfg, soc = self.config, np.asarray(inp.soc, dtype=float)
        speed = np.asarray(inp.speed_mps, float)
        s = self.equivalence_factor(soc, speed)
        self.last_s = s
        if self._on is None:
            self._on = np.zeros(soc.shape, dtype=bool)
        r = self.vehicle.step(speed[..., None], np.asarray(inp.accel_mps2, float)[..., None],
                              self.grid_w, soc[..., None], dt_s=self.dt_s)
        on = np.asarray(r.eng_on, dtype=bool)
        stored_j = (soc[..., None] - np.asarray(r.soc_next)) * self.energy_per_soc_j
        cost = (np.asarray(r.fuel_g) + s[..., None] * stored_j / self.lhv_j_per_g
                + cfg.unmet_penalty_g_per_j * np.asarray(r.power_unmet_w) * self.dt_s
                + cfg.start_penalty_g * (on & ~self._on[..., None]))
        j = np.argmin(cost, axis=-1)
        self._on = np.take_along_axis(on, j[..., None], axis=-1)[..., 0]
        return self.grid_w[j]


def kinetic_soc_offset(vehicle, speed_mps, efficiency: float) -> np.ndarray:
    """SoC the next stop's regenerative braking is expected to return: η·½·m·v² / (Q·V_nom).

    Subtracted from the SoC target at speed, so that a causal strategy leaves room for the energy
    it will recover (and a cycle that ends with a stop ends near its start SoC).
    """
    batt = vehicle.params.battery
    energy_j = batt.capacity_ah * batt.voltage_nom_v * JOULES_PER_AMPERE_HOUR_VOLT
    v = np.asarray(speed_mps, dtype=float)
    return efficiency * 0.5 * vehicle.params.body.mass_kg * v * v / energy_j
