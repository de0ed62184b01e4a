"""The paper's reward, with the electric term as fuel-equivalent grams.

    r = −{ α·[fuel_g + elec_equiv_g] + β·|SoC_ref − SoC|ⁿ }

per step, where

* ``fuel_g`` is the fuel burnt during the step (g);
* ``elec_equiv_g = power_batt_w · dt_s / (η · LHV)`` is the battery energy of the step valued
  in fuel (g): positive when discharging (``power_batt_w`` > 0, energy leaving the pack), a
  credit when charging. η is ``RewardConfig.elec_equiv_efficiency`` (default
  :data:`hev_sim.model.accounting.FUEL_TO_BATTERY_EFFICIENCY` = 0.33, justified there), LHV is
  :data:`hev_sim.units.FUEL_LHV_J_PER_G`. The paper's code uses η = 1 (battery power
  divided by an inline 42600); set ``elec_equiv_efficiency=1.0`` to reproduce it;
* ``SoC`` is the state of charge at the **end** of the step; ``|·|ⁿ`` keeps odd or fractional
  n well-defined (for the paper's n = 2 it is the plain square).

Defaults α = 1, β = 350, n = 2, SoC_ref = 0.6 are the paper's (Xu et al., Sec. III). The reward
is per step: fuel and electric terms scale with ``dt_s``, the SoC term does not (paper's form).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from hev_sim.configtools import ConfigError
from hev_sim.model.accounting import FUEL_TO_BATTERY_EFFICIENCY
from hev_sim.units import FUEL_LHV_J_PER_G


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the paper's reward r = −{α[fuel + elec] + β|SoC_ref − SoC|^n}."""

    alpha: float = field(default=1.0, metadata={"range": (0.0, 1.0e6)})
    """Weight α of the fuel + fuel-equivalent electric term, 1/g (paper: 1)."""
    beta: float = field(default=350.0, metadata={"range": (0.0, 1.0e9)})
    """Weight β of the SoC-deviation term (paper: 350)."""
    n: float = field(default=2.0, metadata={"range": (0.5, 8.0)})
    """Exponent n of the SoC deviation |SoC_ref − SoC| (paper: 2)."""
    soc_ref: float = field(default=0.6, metadata={"range": (0.0, 1.0)})
    """Reference state of charge SoC_ref, 0–1 (paper: 0.6)."""
    elec_equiv_efficiency: float = field(default=FUEL_TO_BATTERY_EFFICIENCY,
                                         metadata={"range": (0.01, 1.0)})
    """η converting battery energy to fuel grams, E/(η·LHV) (see hev_sim.model.accounting; paper code: 1)."""

    def __post_init__(self) -> None:
        check_ranges(self)


def check_ranges(cfg) -> None:
    """Raise :class:`ConfigError` naming the field if a numeric field is outside its ``range``."""
    for f in fields(cfg):
        rng, value = f.metadata.get("range"), getattr(cfg, f.name)
        if rng is None or not isinstance(value, (int, float)) or isinstance(value, bool):
            continue
        if not (rng[0] <= value <= rng[1]):  # also rejects NaN
            raise ConfigError(f"config field '{f.name}' of {type(cfg).__name__}: {value!r} is "
                              f"outside [{rng[0]}, {rng[1]}]; choose a value in that range")


def elec_equiv_g(power_batt_w, dt_s: float, efficiency: float = FUEL_TO_BATTERY_EFFICIENCY):
    """Fuel-equivalent grams of one step's battery energy (+ discharging), vectorised."""
    return np.asarray(power_batt_w, dtype=np.float64) * (dt_s / (efficiency * FUEL_LHV_J_PER_G))


def paper_reward(fuel_g, power_batt_w, soc, dt_s: float = 1.0,
                 cfg: RewardConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The paper's per-step reward, vectorised over any broadcast shape.

    Args:
        fuel_g: fuel burnt during the step, g.
        power_batt_w: battery terminal power, W, positive when discharging.
        soc: state of charge (0–1) at the end of the step.
        dt_s: step length, s.
        cfg: reward weights (default :class:`RewardConfig`).

    Returns:
        ``(reward, elec_equiv_g)``: the reward (≤ 0 unless charging credit outweighs the rest)
        and the electric term in fuel-equivalent grams.
    """
    cfg = cfg if cfg is not None else RewardConfig()
    elec = elec_equiv_g(power_batt_w, dt_s, cfg.elec_equiv_efficiency)
    dev = np.abs(cfg.soc_ref - np.asarray(soc, dtype=np.float64))
    soc_term = dev * dev if cfg.n == 2.0 else dev ** cfg.n
    reward = -(cfg.alpha * (np.asarray(fuel_g, dtype=np.float64) + elec) + cfg.beta * soc_term)
    return reward, elec
