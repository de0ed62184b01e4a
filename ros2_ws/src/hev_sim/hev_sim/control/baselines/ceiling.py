"""The reward ceiling: how good, in fuel, a perfect maximiser of a reward would be.

A learner can at best find the policy its reward ranks highest. :func:`reward_ceiling` finds
that policy with DP (``DPConfig(cost="reward")``: the stage cost is minus the reward, the same
:func:`hev_sim.envs.reward.paper_reward` every loop trains on), replays it through ``evaluate``
and scores its SoC-corrected fuel against the fuel optimum (fuel-DP) exactly as the study scores
a trained policy (:func:`hev_sim.model.accounting.pct_of_dp`). A reward whose ceiling is 87 % of
DP cannot give a learner above 87 %, however well it learns; measure this before tuning one.

Two terminal conditions:

* ``free_end=False`` (the default, as fuel-DP): the final SoC is held to SoC₀ ± ``terminal_tol``
  — what the reward's per-step terms make of a charge-sustaining run;
* ``free_end=True``: no terminal constraint (``terminal_tol`` 0.5) — what an RL agent, which is
  told nothing about the end, actually maximises; its final SoC shows whether the reward itself
  sustains charge.

Beside the percentage each row gives the final SoC and the energy put into the pack at its
terminals (MJ) of the reward's optimum and of fuel-DP: a reward that pays for cycling energy
through the battery shows it there first.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable

from hev_sim.control.baselines.dp.cache import solve_cached
from hev_sim.control.baselines.dp.solver import DPConfig
from hev_sim.control.evaluate import evaluate
from hev_sim.control.usage import engine_usage
from hev_sim.model.accounting import pct_of_dp

FREE_END_TOL = 0.5
"""``terminal_tol`` of a free-end solve: any final SoC in the pack's window is allowed."""
J_PER_MJ = 1e6
"""Joules per megajoule."""


@dataclass(frozen=True)
class CeilingRow:
    """One cycle's reward ceiling beside fuel-DP (fuel economies SoC-corrected, L/100 km)."""

    cycle: str
    """Cycle name."""
    basis: str
    """Reward basis of the ceiling (hev_sim.envs.reward)."""
    free_end: bool
    """True: no terminal SoC constraint on the reward's optimum (module docstring)."""
    pct_of_dp: float
    """100 · fuel-DP / reward optimum, SoC-corrected L/100 km (100 = the reward's optimum is the
    fuel optimum)."""
    soc_final: float
    """Final SoC of the reward's optimum."""
    fuel_l_per_100km_corrected: float
    """The reward optimum's SoC-corrected fuel economy, L/100 km."""
    dp_l_per_100km_corrected: float
    """Fuel-DP's SoC-corrected fuel economy, L/100 km."""
    pack_in_mj: float
    """Energy into the pack at its terminals along the reward's optimum, MJ."""
    dp_pack_in_mj: float
    """The same along fuel-DP, MJ."""
    reward_sum: float
    """Σ reward along the reward's optimum."""
    dp_reward_sum: float
    """Σ reward along fuel-DP (the same reward): above ``reward_sum`` never; far below it when
    the reward ranks the fuel optimum low."""


def reward_ceiling(cycle, reward_config, vehicle=None, dp_config: DPConfig | None = None,
                   soc0: float = 0.6, free_end: bool = False,
                   cache_dir=None) -> CeilingRow:
    """The reward ceiling of ``reward_config`` on ``cycle`` (module docstring).

    Args:
        cycle: a :class:`hev_sim.cycles.cycle.Cycle`.
        reward_config: the ``hev_sim.envs.reward.RewardConfig`` to maximise.
        vehicle: the ``Powertrain``; None = the default Prius.
        dp_config: grid of both DP solves (its ``cost`` and ``terminal_tol`` are set here).
        soc0: initial SoC, 0–1 (fuel-DP's terminal target too).
        free_end: no terminal constraint on the reward's optimum.
        cache_dir: DP cache folder (``solve_cached``; default runs/dp_cache).
    """
    base = dp_config or DPConfig()
    fuel_cfg = replace(base, cost="fuel")
    rew_cfg = replace(base, cost="reward",
                      terminal_tol=FREE_END_TOL if free_end else base.terminal_tol)
    fuel_dp = solve_cached(cycle, vehicle, soc0, fuel_cfg, cache_dir=cache_dir)
    rew_dp = solve_cached(cycle, vehicle, soc0, rew_cfg, cache_dir=cache_dir,
                          reward_config=reward_config)
    fe = evaluate(fuel_dp.policy(), cycle, vehicle, soc0, reward_config=reward_config, name="DP")
    re = evaluate(rew_dp.policy(), cycle, vehicle, soc0, reward_config=reward_config,
                  name="reward-DP")
    return CeilingRow(
        cycle=cycle.name, basis=reward_config.basis, free_end=free_end,
        pct_of_dp=pct_of_dp(re.fuel_l_per_100km_corrected, fe.fuel_l_per_100km_corrected),
        soc_final=float(re.soc_final),
        fuel_l_per_100km_corrected=float(re.fuel_l_per_100km_corrected),
        dp_l_per_100km_corrected=float(fe.fuel_l_per_100km_corrected),
        pack_in_mj=engine_usage(re.trajectory, cycle.dt_s).energy_batt_in_j / J_PER_MJ,
        dp_pack_in_mj=engine_usage(fe.trajectory, cycle.dt_s).energy_batt_in_j / J_PER_MJ,
        reward_sum=float(re.reward_sum), dp_reward_sum=float(fe.reward_sum))


CEILING_HEADER = ("| cycle | basis | end | % of fuel-DP | final SoC | into pack MJ | fuel-DP into "
                  "pack MJ | Σ reward | fuel-DP Σ reward |\n|---|---|---|---|---|---|---|---|---|")
"""Markdown header of :func:`ceiling_table`."""


def ceiling_table(rows: Iterable[CeilingRow]) -> str:
    """The rows as a markdown table (one line each)."""
    lines = [CEILING_HEADER]
    for r in rows:
        lines.append(f"| {r.cycle} | {r.basis} | {'free' if r.free_end else 'SoC₀'} | "
                     f"{r.pct_of_dp:.2f} | {r.soc_final:.3f} | {r.pack_in_mj:.2f} | "
                     f"{r.dp_pack_in_mj:.2f} | {r.reward_sum:.1f} | {r.dp_reward_sum:.1f} |")
    return "\n".join(lines)
