"""The EMS reward, in three bases: fuel-aligned (default), the paper's text, the paper's code.

``RewardConfig.basis`` chooses the formula (per step; SoC₊ at the **end** of the step, SoC₋ at
its start):

``"aligned"`` (default for new runs) — fuel plus the change of **stored** battery energy valued in
fuel, a dense charge-sustaining term, and a wall outside a wide SoC window::

    r = −α·{ fuel_g + E_pack·(SoC₋ − SoC₊)/(η·LHV)
             + μ·[(SoC₊ − SoC_ref)² − (SoC₋ − SoC_ref)²]
             + w·d(SoC₊)² }

with E_pack = Q·V_nom the pack's nominal energy (:attr:`RewardConfig.pack_energy_j`, the Prius
pack by default), η and LHV as in :mod:`hev_sim.model.accounting` — the same SoC-to-fuel
equivalence as the evaluation's SoC correction, i.e. the stored-energy price ECMS minimises — μ
= :attr:`RewardConfig.sustain_weight_g`, and d(SoC) the distance outside
[:attr:`~RewardConfig.window_low`, :attr:`~RewardConfig.window_high`] (w =
:attr:`RewardConfig.window_weight_g`). The first two bracketed terms are differences of a
potential, so over an episode they telescope: the return is exactly

    Σr = −α·{ SoC-corrected fuel + μ·(SoC_N − SoC_ref)² − μ·(SoC_0 − SoC_ref)² + w·Σ d² }

— the evaluation's own figure, plus a terminal charge-sustaining penalty delivered densely (no
sparse end-of-episode signal for a critic that cannot see time) and zero inside the window. A
perfect maximiser is therefore the SoC-corrected fuel optimum (``hev-ems reward-ceiling``
measures it with DP; docs/algorithm.md "The aligned reward"). The project basis below instead
prices battery *terminal* power, so a charge/discharge round trip earns a credit equal to its
losses, and charges every step spent away from SoC_ref: its optimum burns 13 % more fuel than DP
on NEDC.

``"project"`` — the paper's text, with the electric term as fuel-equivalent grams::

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

import functools
from dataclasses import dataclass, field, fields, replace
from typing import Literal

import numpy as np

from hev_sim.configtools import ConfigError
from hev_sim.model.accounting import FUEL_TO_BATTERY_EFFICIENCY
from hev_sim.model.params import prius
from hev_sim.units import FUEL_LHV_J_PER_G


RewardBasis = Literal["aligned", "project", "paper_code"]
"""Reward formula: fuel-aligned (stored energy, default), the paper text's, or the paper code's."""
REWARD_BASES = ("aligned", "project", "paper_code")
"""Every reward basis, the default first."""
PAPER_BASES = ("project", "paper_code")
"""The two bases of the paper (its text and its code), as the paper's study reports them."""


SUSTAIN_WEIGHT_G = 2.0e4
"""Default μ, g per SoC²: a final SoC 0.02 from SoC_ref costs 8 g beyond its stored-energy value
(about the fuel of 130 s of NEDC idle-to-cruise driving; 1.2× the 6.7 g the SoC correction
already charges for it), 0.05 costs 50 g. Chosen so DP on the reward with a *free* final SoC
ends within ±0.02 of SoC_ref on every cycle of the study (``hev-ems reward-ceiling --free-end``,
docs/algorithm.md "The aligned reward"), while the fuel-optimal path inside the window pays
nothing for it."""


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
    basis: RewardBasis = "aligned"
    """Formula: aligned (fuel + stored-energy change + charge-sustaining potential; default),
    project (fuel + terminal-power electric term, SoC term every step) or paper_code (engine
    fuel rate g/s only, SoC term only outside [soc_band_low, soc_band_high]); module docstring."""
    soc_band_low: float = field(default=0.6, metadata={"range": (0.0, 1.0)})
    """paper_code basis: below this SoC the SoC term applies (paper code: 0.6)."""
    soc_band_high: float = field(default=0.85, metadata={"range": (0.0, 1.0)})
    """paper_code basis: above this SoC the SoC term applies (paper code: 0.85)."""
    soc_ref_drop_per_mps2: float = field(default=0.0, metadata={"range": (0.0, 1.0)})
    """Variant: SoC_ref(v) = soc_ref − this·v², 1/(m/s)² (0 = the paper's constant SoC_ref; see
    :func:`kinetic_soc_drop_per_mps2` and the module docstring). Not with the aligned basis."""
    sustain_weight_g: float = field(default=SUSTAIN_WEIGHT_G, metadata={"range": (0.0, 1.0e9)})
    """Aligned basis: μ of the potential μ·(SoC − SoC_ref)², g per SoC² (the return carries
    −μ·(SoC_N − SoC_ref)²; see SUSTAIN_WEIGHT_G for how the default was set)."""
    window_low: float = field(default=0.40, metadata={"range": (0.0, 1.0)})
    """Aligned basis: below this SoC each step pays w·(window_low − SoC)² (fuel-DP stays above
    it on every cycle of the study: its lowest SoC is 0.42, on NEDC)."""
    window_high: float = field(default=0.80, metadata={"range": (0.0, 1.0)})
    """Aligned basis: above this SoC each step pays w·(SoC − window_high)² (the pack's own 0.8)."""
    window_weight_g: float = field(default=1.0e5, metadata={"range": (0.0, 1.0e12)})
    """Aligned basis: w, g per SoC² outside [window_low, window_high] (0.01 outside: 10 g/step)."""
    pack_energy_j: float = field(default=0.0, metadata={"range": (0.0, 1.0e12)})
    """Aligned basis: nominal pack energy Q·V_nom, J, pricing ΔSoC; 0 = the Prius pack
    (hev_sim.model.params.prius().battery.energy_nom_j)."""

    def __post_init__(self) -> None:
        check_ranges(self)
        if self.basis not in REWARD_BASES:
            raise ConfigError(f"config field 'basis': {self.basis!r} is not one of "
                              f"{list(REWARD_BASES)}")
        for low, high in (("soc_band_low", "soc_band_high"), ("window_low", "window_high")):
            if getattr(self, low) > getattr(self, high):
                raise ConfigError(f"config fields '{low}' ({getattr(self, low)}) and '{high}' "
                                  f"({getattr(self, high)}): low must not exceed high")
        if self.basis == "aligned" and self.soc_ref_drop_per_mps2 > 0:
            raise ConfigError("config field 'soc_ref_drop_per_mps2': the kinetic SoC reference is "
                              "a variant of the paper's bases; with basis 'aligned' set it to 0 "
                              "(the aligned basis lets SoC move freely inside its window)")

    def with_basis(self, basis: str) -> "RewardConfig":
        """The same weights in another basis (e.g. to log both bases from one run)."""
        return replace(self, basis=basis)

    def reported(self, basis: str) -> "RewardConfig":
        """The reward reported as ``basis`` (Table III): these weights, constant SoC_ref."""
        return replace(self, basis=basis, soc_ref_drop_per_mps2=0.0)

    def pack_energy(self) -> float:
        """E_pack, J: :attr:`pack_energy_j`, or the Prius pack's nominal energy when it is 0."""
        return self.pack_energy_j if self.pack_energy_j > 0 else _prius_pack_energy_j()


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


@functools.lru_cache(maxsize=1)
def _prius_pack_energy_j() -> float:
    return float(prius().battery.energy_nom_j)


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
                 speed_mps=None, soc_start=None) -> tuple[np.ndarray, np.ndarray]:
    """The per-step reward in ``cfg.basis``, vectorised over any broadcast shape.

    Args:
        fuel_g: fuel burnt during the step, g.
        power_batt_w: battery terminal power, W, positive when discharging.
        soc: state of charge (0–1) at the end of the step.
        dt_s: step length, s.
        cfg: reward weights (default :class:`RewardConfig`).
        speed_mps: the step's speed, m/s; needed only when ``cfg.soc_ref_drop_per_mps2`` > 0.
        soc_start: state of charge (0–1) at the start of the step; needed by the aligned basis.

    Returns:
        ``(reward, elec_equiv_g)``: the reward and the step's battery terminal energy in
        fuel-equivalent grams (a diagnostic in every basis; only the project basis puts it in
        the reward).
    """
    cfg = cfg if cfg is not None else RewardConfig()
    elec = elec_equiv_g(power_batt_w, dt_s, cfg.elec_equiv_efficiency)
    soc = np.asarray(soc, dtype=np.float64)
    fuel = np.asarray(fuel_g, dtype=np.float64)
    if cfg.basis == "aligned":
        return -cfg.alpha * aligned_cost_g(fuel, soc, soc_start, cfg), elec
    dev = np.abs(_soc_ref(cfg, speed_mps) - soc)
    soc_term = dev * dev if cfg.n == 2.0 else dev ** cfg.n
    if cfg.basis == "paper_code":
        outside = (soc < cfg.soc_band_low) | (soc > cfg.soc_band_high)
        reward = -(cfg.alpha * fuel / dt_s + cfg.beta * np.where(outside, soc_term, 0.0))
        return reward, elec
    reward = -(cfg.alpha * (fuel + elec) + cfg.beta * soc_term)
    return reward, elec


def aligned_cost_g(fuel_g, soc_end, soc_start, cfg: RewardConfig):
    """The aligned basis's cost of a step, g (the reward is −α times it; module docstring)."""
    if soc_start is None:
        raise ConfigError("the aligned reward basis prices the change of stored energy and needs "
                          "the step's start SoC, which this caller does not pass; pass "
                          "soc_start= or choose basis 'project'")
    s0, s1 = np.asarray(soc_start, dtype=np.float64), np.asarray(soc_end, dtype=np.float64)
    stored = (s0 - s1) * (cfg.pack_energy() / (cfg.elec_equiv_efficiency * FUEL_LHV_J_PER_G))
    d1, d0 = s1 - cfg.soc_ref, s0 - cfg.soc_ref
    out = np.maximum(cfg.window_low - s1, 0.0) + np.maximum(s1 - cfg.window_high, 0.0)
    return (np.asarray(fuel_g, dtype=np.float64) + stored
            + cfg.sustain_weight_g * (d1 * d1 - d0 * d0) + cfg.window_weight_g * out * out)


def _soc_ref(cfg: RewardConfig, speed_mps):
    """SoC_ref, or SoC_ref(v) = SoC_ref − c·v² with the kinetic-energy reference."""
    if cfg.soc_ref_drop_per_mps2 == 0.0:
        return cfg.soc_ref
    if speed_mps is None:
        raise ConfigError("RewardConfig.soc_ref_drop_per_mps2 > 0 needs the step's speed, and "
                          "this caller passes none; set soc_ref_drop_per_mps2 = 0 here")
    v = np.asarray(speed_mps, dtype=np.float64)
    return cfg.soc_ref - cfg.soc_ref_drop_per_mps2 * v * v
