"""The study report's "reward ceiling" section: how good, in fuel, a perfect maximiser of the
reward the target runs trained on would be (hev_sim.control.baselines.ceiling), per cycle.

A learner cannot beat its reward's optimum; this section says where that optimum lies, so a
fuel gap can be told apart from a learning gap (the project basis's optimum is ~87 % of fuel-DP
on NEDC, the aligned basis's ≥ 99.5 %: docs/algorithm.md "The aligned reward").
"""
from __future__ import annotations

from .phases import target_reward


def ceiling_lines(cfg, cycles: dict, cache_dir) -> list[str]:
    """REPORT.md lines: the target reward's ceiling on the target and every extra cycle,
    with the final SoC held (fixed) and free, at the study's DP grid (cached)."""
    from hev_sim.control.baselines.ceiling import ceiling_table, reward_ceiling
    from hev_sim.control.baselines.dp.solver import DPConfig
    dp = DPConfig(soc_step=cfg.dp_soc_step, power_step_w=cfg.dp_power_step_w)
    reward = target_reward(cfg)
    rows = [reward_ceiling(cycles[spec], reward, dp_config=dp, soc0=cfg.soc_init,
                           free_end=free, cache_dir=cache_dir)
            for spec in (cfg.target_cycle, *cfg.extra_cycles) for free in (False, True)]
    return ["## The training reward's ceiling", "",
            f"DP on the target phase's reward (basis `{reward.basis}`) instead of on fuel, "
            "replayed and scored like every policy: no learner on this reward can do better in "
            "fuel than this (`hev-ems reward-ceiling`; end SoC₀ = held to the start SoC, free = "
            "what an RL agent maximises).", "", ceiling_table(rows), ""]
