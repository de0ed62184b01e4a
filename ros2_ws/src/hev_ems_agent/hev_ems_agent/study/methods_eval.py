"""Scoring of the methods study: every arm's final policies, ECMS and the rule against DP.

Per cycle (the target, then every extra cycle) and policy:

* ``pct`` — SoC-corrected fuel economy as % of fuel-DP's (the study's ``pct_of_dp``);
* ``pct_same`` — like-for-like: raw fuel against DP steered to the policy's own final SoC
  (DP's terminal miss corrected), which needs no SoC-to-fuel assumption;
* ``soc_final``.

DP solves go through the shared on-disk cache (``runs_dir/dp_cache``) and run in
``cfg.workers`` processes; the like-for-like targets are the policies' final SoCs rounded to
``cfg.same_soc_step`` (what is left is corrected like DP's own terminal miss). The fine-tuning arms also get a
learning curve: every kept checkpoint's greedy ``pct`` on the target cycle, episode 0 being the
clone they started from. Imports neither rclpy nor torch at module level.
"""
from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .methods_config import ARMS, MethodsConfig, clone_path, seeds

YARDSTICKS = ("ECMS", "rule")
"""The training-free policies every arm is compared with."""


def _dp_config(cfg: MethodsConfig):
    from hev_sim.control.baselines.dp.solver import DPConfig
    return DPConfig(soc_step=cfg.dp_soc_step, power_step_w=cfg.dp_power_step_w)


def _solve(job: tuple):
    """One cached DP solve (a process-pool task): (cycle, soc0, config, cache, soc_end)."""
    from hev_sim.control.baselines.dp.cache import solve_cached
    cycle, soc0, config, cache, soc_end = job
    return solve_cached(cycle, None, soc0, config, cache_dir=cache, soc_end=soc_end)


def _pool_map(fn, jobs: list, workers: int) -> list:
    if workers <= 1 or len(jobs) <= 1:
        return [fn(j) for j in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(fn, jobs))


def policy_checkpoints(cfg: MethodsConfig, root: Path) -> dict[str, list[Path]]:
    """{arm: its final policy per seed} (a clone arm's policy is the clone itself)."""
    from .phases import final_checkpoint
    out = {}
    for name in cfg.arms:
        arm = ARMS[name]
        if arm.kind == "clone":
            out[name] = [clone_path(root, arm.expert, s) for s in seeds(cfg)]
        else:
            out[name] = [final_checkpoint(root / name / "target", f"s{s}") for s in seeds(cfg)]
    return out


def _grid_round(soc: float, step: float) -> float:
    return round(round(soc / step) * step, 9)


def score_cycle(cfg: MethodsConfig, cycle, checkpoints: dict[str, list[Path]], cache: Path,
                dp_res) -> list[dict]:
    """Entries of every policy on ``cycle`` (see the module docstring)."""
    from hev_sim.control.evaluate import evaluate
    from hev_sim.model.accounting import pct_of_dp, soc_corrected_fuel_g
    from hev_sim.model.params import prius
    from .evaluation import evaluate_checkpoints
    from .yardsticks import yardstick_policies
    flat = [(arm, i, ck) for arm, cks in checkpoints.items() for i, ck in enumerate(cks)]
    results = evaluate_checkpoints([ck for _, _, ck in flat], cycle, cfg.soc_init)
    rows = [(arm, i, r) for (arm, i, _), r in zip(flat, results)]
    for name, pol in yardstick_policies(None, cycle.dt_s).items():
        rows.append((name, 0, evaluate(pol, cycle, soc0=cfg.soc_init, name=name)))
    ends = sorted({_grid_round(float(r.soc_final), cfg.same_soc_step) for _, _, r in rows})
    sols = dict(zip(ends, _pool_map(_solve, [(cycle, cfg.soc_init, _dp_config(cfg), cache, e)
                                             for e in ends], cfg.workers)))
    batt = prius().battery
    entries = []
    for arm, i, r in rows:
        sol = sols[_grid_round(float(r.soc_final), cfg.same_soc_step)]
        dp_same = (float(soc_corrected_fuel_g(sol.fuel_g, r.soc_final, sol.soc[-1], batt))
                   if sol.feasible else math.nan)      # no DP to that SoC: no like-for-like
        entries.append({"arm": arm, "seed": i, "cycle": cycle.name, "soc_final": float(r.soc_final),
                        "pct": pct_of_dp(float(r.fuel_l_per_100km_corrected),
                                         float(dp_res.fuel_l_per_100km_corrected)),
                        "pct_same": 100.0 * dp_same / float(r.fuel_g) if r.fuel_g > 0 else math.nan,
                        "fuel_l_per_100km_corrected": float(r.fuel_l_per_100km_corrected)})
    return entries


def finetune_curves(cfg: MethodsConfig, root: Path, cycle, dp_res) -> dict[str, list[list[float]]]:
    """{fine-tuning arm: per seed, greedy pct on the target after each kept checkpoint}; the
    first point is the clone it started from (episode 0)."""
    from hev_sim.model.accounting import pct_of_dp
    from .evaluation import evaluate_checkpoints
    from .phases import kept_checkpoints
    out = {}
    for name in cfg.arms:
        arm = ARMS[name]
        if arm.kind != "finetune":
            continue
        curves = []
        for s in seeds(cfg):
            cks = [clone_path(root, arm.expert, s)] + kept_checkpoints(root / name / "target", f"s{s}")
            res = evaluate_checkpoints(cks, cycle, cfg.soc_init)
            dp_l = float(dp_res.fuel_l_per_100km_corrected)
            curves.append([pct_of_dp(float(r.fuel_l_per_100km_corrected), dp_l) for r in res])
        out[name] = curves
    return out


def _ceiling(job: tuple):
    from hev_sim.control.baselines.ceiling import reward_ceiling
    cycle, reward, config, soc0, free, cache = job
    return reward_ceiling(cycle, reward, dp_config=config, soc0=soc0, free_end=free,
                          cache_dir=cache)


def ceilings(cfg: MethodsConfig, cycles: list, cache: Path) -> list:
    """Reward ceilings of the arms' training rewards (aligned: fixed and free end; project)."""
    from hev_sim.envs.reward import RewardConfig
    jobs = [(c, RewardConfig(basis=b), _dp_config(cfg), cfg.soc_init, free, cache)
            for c in cycles for b, free in (("aligned", False), ("aligned", True),
                                            ("project", False))]
    return _pool_map(_ceiling, jobs, cfg.workers)


def evaluate_study(cfg: MethodsConfig, root: Path, cycles: dict, log=print) -> dict:
    """Entries, fine-tuning curves and reward ceilings of the study (see the module doc)."""
    from .evaluation import dp_reference
    cache = root.parent / "dp_cache"
    order = [cfg.target_cycle, *cfg.extra_cycles]
    checkpoints = policy_checkpoints(cfg, root)
    entries, curves = [], {}
    for spec in order:
        cycle = cycles[spec]
        _, dp_res = dp_reference(cycle, cfg.soc_init, cfg.dp_soc_step, cfg.dp_power_step_w, cache)
        entries += score_cycle(cfg, cycle, checkpoints, cache, dp_res)
        if spec == cfg.target_cycle:
            curves = finetune_curves(cfg, root, cycle, dp_res)
        log(f"[evaluate] {cycle.name}: {len(checkpoints)} arms, ECMS and the rule scored")
    return {"entries": entries, "curves": curves, "cycles": [cycles[s].name for s in order],
            "ceilings": ceilings(cfg, [cycles[s] for s in order], cache)}
