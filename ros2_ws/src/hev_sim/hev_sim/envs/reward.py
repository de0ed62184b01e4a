"""The paper's reward, in two bases: the project's (default) and the paper's code's.

``RewardConfig.basis`` chooses the formula (both per step, SoC at the **end** of the step):

``"project"`` (default) — the paper's text, with the electric term as fuel-equivalent grams::

    r = −{ α·[fuel_g + elec_equiv_g] + β·|SoC_ref − SoC|ⁿ }

``"paper_code"`` — what the paper's published code computes (BIT-XJY/RL-based-Transferable-EMS,
``Prius_model_new.py`` with the two DDPG scripts): engine fuel only, no electric term, and the
SoC term only outside a band::

    r = −α·ṁ_fuel                                   if soc_band_low ≤ SoC ≤ soc_band_high
    r = −{ α·ṁ_fuel + β·|SoC_ref − SoC|ⁿ }          if SoC < soc_band_low or SoC > soc_band_high

with ``ṁ_fuel = fuel_g / dt_s`` the engine's fuel rate in g/s (the code's ``cost = Eng_pwr /
42600``: engine fuel power over a 42.6 kJ/g heating value, g/s; here it comes from the project's
engine map) and the code's constants α = 1, β = 350, n = 2, SoC_ref = 0.6, band [0.6, 0.85].
Note the jump at the upper edge (β·0.25² ≈ 21.9 per step just above 0.85) and that the code
starts at SoC₀ = 0.65 (``hev_ems_agent.study.config.REWARD_BASIS_SOC_INIT``). The per-step mean of
this reward over an episode is the unit of the paper's Table III (TFS JP −21.6 ≈ 350·0.25²).

In the project basis,

* ``fuel_g`` is the fuel burnt during the step (g);
* ``elec_equiv_g = power_batt_w · dt_s / (η · LHV)`` is the battery energy of the step valued
  in fuel (g): positive when discharging (``power_batt_w`` > 0, energy leaving the pack), a
  credit when charging. η is ``RewardConfig.elec_equiv_efficiency`` (default
  :data:`hev_sim.model.accounting.FUEL_TO_BATTERY_EFFICIENCY` = 0.33, justified there), LHV is
  :data:`hev_sim.units.FUEL_LHV_J_PER_G`; ``elec_equiv_efficiency=1.0`` values battery
  energy at the heating value itself (a 42 600 J/g divisor). The reward of the paper's DDPG
  scripts has no electric term at all (there 42600 divides the engine's fuel
  power, the ``paper_code`` basis above);
* ``SoC`` is the state of charge at the **end** of the step; ``|·|ⁿ`` keeps odd or fractional
  n well-defined (for the paper's n = 2 it is the plain square).

Defaults α = 1, β = 350, n = 2, SoC_ref = 0.6 are the paper's (Xu et al., Sec. III). The reward
is per step: fuel and electric terms scale with ``dt_s``, the SoC term does not (paper's form).

**Kinetic-energy SoC reference (a variant, not the paper's).** With
``soc_ref_drop_per_mps2 = c > 0`` both bases use ``SoC_ref(v) = SoC_ref − c·v²`` with v the
step's speed: the reference leaves room in the pack for the energy that braking from v will
bring back, so a policy that holds its reference ends a cycle (v = 0) at SoC_ref instead of
above it. :func:`kinetic_soc_drop_per_mps2` sets c from the vehicle: a share η_r of the kinetic
energy ½·m·v² returned to a pack of nominal energy Q·V_nom. The default c = 0 is the paper's
constant reference. Reported bases (:meth:`RewardConfig.reported`) always use the constant one.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Literal

import numpy as np

from hev_sim.configtools import ConfigError
from hev_sim.model.accounting import FUEL_TO_BATTERY_EFFICIENCY
from hev_sim.units import FUEL_LHV_J_PER_G


RewardBasis = Literal["project", "paper_code"]
"""Reward formula: the project's (paper text, fuel + electric term) or the paper code's."""
REWARD_BASES = ("project", "paper_code")
"""Every reward basis, the default first."""


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the paper's reward r = −{α[fuel + elec] + β|SoC_ref − SoC|^n} (or its code's)."""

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
    """η converting battery energy to fuel grams, E/(η·LHV) (see hev_sim.model.accounting)."""
    basis: RewardBasis = "project"
    """Formula: project (fuel + electric term, SoC term always) or paper_code (engine fuel rate
    g/s only, SoC term only outside [soc_band_low, soc_band_high]; see the module docstring)."""
    soc_band_low: float = field(default=0.6, metadata={"range": (0.0, 1.0)})
    """paper_code basis: below this SoC the SoC term applies (paper code: 0.6)."""
    soc_band_high: float = field(default=0.85, metadata={"range": (0.0, 1.0)})
    """paper_code basis: above this SoC the SoC term applies (paper code: 0.85)."""
    soc_ref_drop_per_mps2: float = field(default=0.0, metadata={"range": (0.0, 1.0)})
    """Variant: SoC_ref(v) = soc_ref − this·v², 1/(m/s)² (0 = the paper's constant SoC_ref; see
    :func:`kinetic_soc_drop_per_mps2` and the module docstring)."""

    def __post_init__(self) -> None:
        check_ranges(self)
        if self.basis not in REWARD_BASES:
            raise ConfigError(f"config field 'basis': {self.basis!r} is not one of "
                              f"{list(REWARD_BASES)}")
        if self.soc_band_low > self.soc_band_high:
            raise ConfigError(f"config fields 'soc_band_low' ({self.soc_band_low}) and "
                              f"'soc_band_high' ({self.soc_band_high}): low must not exceed high")

    def with_basis(self, basis: str) -> "RewardConfig":
        """The same weights in another basis (e.g. to log both bases from one run)."""
        return replace(self, basis=basis)

    def reported(self, basis: str) -> "RewardConfig":
        """The reward reported as ``basis`` (Table III): these weights, constant SoC_ref."""
        return replace(self, basis=basis, soc_ref_drop_per_mps2=0.0)


def kinetic_soc_drop_per_mps2(mass_kg: float, battery_energy_j: float,
                              recovery_share: float) -> float:
    """c of ``SoC_ref(v) = SoC_ref − c·v²``: the SoC that braking from v returns, per (m/s)².

    Args:
        mass_kg: vehicle mass, kg.
        battery_energy_j: nominal pack energy Q·V_nom, J.
        recovery_share: share of the kinetic energy ½·m·v² that reaches the pack, 0–1.
    """
    if not (mass_kg > 0 and battery_energy_j > 0 and 0.0 <= recovery_share <= 1.0):
        raise ConfigError(f"kinetic SoC reserve: need mass_kg > 0 ({mass_kg!r}), "
                          f"battery_energy_j > 0 ({battery_energy_j!r}) and recovery_share in "
                          f"[0, 1] ({recovery_share!r})")
    return recovery_share * 0.5 * mass_kg / battery_energy_j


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
                 cfg: RewardConfig | None = None,
                 speed_mps=None) -> tuple[np.ndarray, np.ndarray]:
    """The per-step reward in ``cfg.basis``, vectorised over any broadcast shape.

    Args:
        fuel_g: fuel burnt during the step, g.
        power_batt_w: battery terminal power, W, positive when discharging.
        soc: state of charge (0–1) at the end of the step.
        dt_s: step length, s.
        cfg: reward weights (default :class:`RewardConfig`).
        speed_mps: the step's speed, m/s; needed only when ``cfg.soc_ref_drop_per_mps2`` > 0.

    Returns:
        ``(reward, elec_equiv_g)``: the reward (≤ 0 unless charging credit outweighs the rest)
        and the step's battery energy in fuel-equivalent grams (a diagnostic in both bases;
        only the project basis puts it in the reward).
    """
    cfg = cfg if cfg is not None else RewardConfig()
    elec = elec_equiv_g(power_batt_w, dt_s, cfg.elec_equiv_efficiency)
    soc = np.asarray(soc, dtype=np.float64)
    dev = np.abs(_soc_ref(cfg, speed_mps) - soc)
    soc_term = dev * dev if cfg.n == 2.0 else dev ** cfg.n
    fuel = np.asarray(fuel_g, dtype=np.float64)
    if cfg.basis == "paper_code":
        outside = (soc < cfg.soc_band_low) | (soc > cfg.soc_band_high)
        reward = -(cfg.alpha * fuel / dt_s + cfg.beta * np.where(outside, soc_term, 0.0))
        return reward, elec
    reward = -(cfg.alpha * (fuel + elec) + cfg.beta * soc_term)
    return reward, elec


def _soc_ref(cfg: RewardConfig, speed_mps):
    """SoC_ref, or SoC_ref(v) = SoC_ref − c·v² with the kinetic-energy reference."""
    if cfg.soc_ref_drop_per_mps2 == 0.0:
        return cfg.soc_ref
    if speed_mps is None:
        raise ConfigError("RewardConfig.soc_ref_drop_per_mps2 > 0 needs the step's speed, and "
                          "this caller passes none; set soc_ref_drop_per_mps2 = 0 here")
    v = np.asarray(speed_mps, dtype=np.float64)
    return cfg.soc_ref - cfg.soc_ref_drop_per_mps2 * v * v
