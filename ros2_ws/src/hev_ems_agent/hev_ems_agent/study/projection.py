"""Projected training time of a study profile at measured throughputs (agent-steps/s per phase).

``phase_workload(cfg)`` counts what each training phase of a profile trains; ``projection`` turns
measured rates (the study's ``timing.json`` or ``scripts/bench_study.py``) into hours;
``describe_projection`` states one in a sentence (the report and the study log use it).
"""
from __future__ import annotations

import math
from typing import Mapping

from hev_sim.cycles.library import get_cycle

from . import grid
from .config import StudyConfig

#: Seconds per hour (the projection reports hours).
SECONDS_PER_HOUR = 3600.0


def phase_workload(cfg: StudyConfig, episodes: Mapping[str, float] | None = None) -> dict:
    """Agents, agent-steps and checkpoint windows of each training phase of ``cfg``.

    An episode on a cycle of n steps is n agent-steps (the trainer ends it after the last step).

    Args:
        cfg: the profile.
        episodes: optional {"source" | "target": mean episodes per agent} replacing
            source_episodes / target_episodes, e.g. where early-stopping runs are expected to
            stop (``scripts/bench_study.py --measured``); source steps then use the mean length
            of the profile's source episodes.

    Returns:
        {"source" | "target" | "target_one_seed": {"agents", "agent_steps", "windows"}}, where
        ``target`` is every seed in one batch (cells × target_seeds agents), ``target_one_seed``
        the batch a 1-seed run trains (one agent per cell), and ``windows`` = checkpoint windows
        per agent = ceil(episodes / checkpoint_every) (the whole batch checkpoints at each).
    """
    episodes = dict(episodes or {})
    src_runs = grid.source_runs(cfg)
    src_cycles = [r.cycles or cfg.source_cycles for r in src_runs]
    src_steps = sum(sum(get_cycle(cyc[e % len(cyc)]).n_steps for e in range(cfg.source_episodes))
                    for cyc in src_cycles)
    src_eps = episodes.get("source", cfg.source_episodes)
    if "source" in episodes:
        src_steps = src_steps * float(src_eps) / cfg.source_episodes
    tgt_eps = episodes.get("target", cfg.target_episodes)
    cells = sum(1 for r in grid.target_runs(cfg) if r.seed_index == 0)
    per_agent = tgt_eps * get_cycle(cfg.target_cycle).n_steps
    src_windows = math.ceil(src_eps / cfg.checkpoint_every)
    tgt_windows = math.ceil(tgt_eps / cfg.checkpoint_every)
    return {"source": {"agents": len(src_runs), "agent_steps": src_steps, "windows": src_windows},
            "target": {"agents": cells * cfg.target_seeds,
                       "agent_steps": cells * cfg.target_seeds * per_agent, "windows": tgt_windows},
            "target_one_seed": {"agents": cells, "agent_steps": cells * per_agent,
                                "windows": tgt_windows}}


def _phase_hours(work: dict, timing: Mapping) -> float:
    """Hours of one phase: agent-steps at the measured rate plus its checkpoint windows."""
    ckpt_s = float(timing.get("checkpoint_s", 0.0))
    seconds = work["agent_steps"] / float(timing["agent_steps_per_s"]) + work["windows"] * ckpt_s
    return seconds / SECONDS_PER_HOUR


def projection(cfg_paper: StudyConfig, timings: Mapping,
               episodes: Mapping[str, float] | None = None) -> dict | None:
    """Projected agent-steps and hours of a profile (the paper's) at measured throughputs.

    Args:
        cfg_paper: the profile to project (the study passes ``profile("paper")``).
        timings: phase → {"agent_steps_per_s" (wall-clock rate), optional "agents" (the K it
            was measured at), optional "checkpoint_s" (seconds one checkpoint window of the
            whole batch takes, for rates measured without checkpoints; default 0)}. Phases:
            "source", "target" (required), "target_one_seed" (optional: the rate at one agent
            per cell, what a 1-seed run trains; defaults to "target"'s). The study's
            ``timing.json`` and ``scripts/bench_study.py`` both give this shape.
        episodes: optional expected episodes per agent and phase (see :func:`phase_workload`).

    Returns:
        None when a required rate is missing or not positive; else {"agent_steps", "hours"
        (the whole protocol, every seed), "hours_one_seed" (source + one target seed, trained as
        a 1-seed run), "hours_per_seed_amortized" (hours / target_seeds), "hours_per_seed"
        (alias of hours_one_seed), "target_seeds", "k_needed" and "k_measured" (phase → K, None
        where unknown), "rates" (phase → agent-steps/s used)}.
    """
    picked = {"source": timings.get("source"), "target": timings.get("target"),
              "target_one_seed": timings.get("target_one_seed") or timings.get("target")}
    rates = {p: float((t or {}).get("agent_steps_per_s", math.nan)) for p, t in picked.items()}
    if not all(math.isfinite(r) and r > 0 for r in rates.values()):
        return None
    work = phase_workload(cfg_paper, episodes)
    hours = {p: _phase_hours(work[p], picked[p]) for p in picked}
    total = hours["source"] + hours["target"]
    one_seed = hours["source"] + hours["target_one_seed"]
    return {"agent_steps": work["source"]["agent_steps"] + work["target"]["agent_steps"],
            "hours": total, "hours_one_seed": one_seed,
            "hours_per_seed_amortized": total / cfg_paper.target_seeds,
            "hours_per_seed": one_seed, "target_seeds": cfg_paper.target_seeds,
            "k_needed": {p: w["agents"] for p, w in work.items()},
            "k_measured": {p: (picked[p] or {}).get("agents") for p in picked},
            "rates": rates}


def _hours_text(hours: float) -> str:
    """Hours as text: one decimal from an hour up, else minutes."""
    return f"{hours:.1f} h" if hours >= 1.0 else f"{hours * 60.0:.1f} min"


def describe_projection(p: Mapping, name: str = "paper") -> str:
    """One sentence stating a :func:`projection`: both per-seed times and each rate's K."""
    def rate(phase: str) -> str:
        k_m, k_n = p["k_measured"].get(phase), p["k_needed"][phase]
        at = f"measured at K={k_m}" if k_m is not None else "measured at unknown K"
        flag = "" if k_m == k_n else f", runs at K={k_n}"
        return f"{phase} {p['rates'][phase]:.0f} agent-steps/s ({at}{flag})"
    seeds = p["target_seeds"]
    return (f"{name} profile projection: {p['agent_steps']:.3g} agent-steps ≈ "
            f"{_hours_text(p['hours'])} in all ({seeds} target seed(s)); one seed (source + 1 "
            f"target seed, a 1-seed run) {_hours_text(p['hours_one_seed'])}; per seed amortised "
            f"over the {seeds} seeds {_hours_text(p['hours_per_seed_amortized'])}. Rates: "
            + "; ".join(rate(ph) for ph in ("source", "target", "target_one_seed")) + ".")


__all__ = ["phase_workload", "projection", "describe_projection", "SECONDS_PER_HOUR"]
