"""How long each run trained and whether it converged: the study's "Training length" table.

A run is **converged** when the phase's stopping rule (:class:`hev_ems_agent.convergence.StopRule`
with the study's windows, ``facts["trainer_cfgs"]`` from ``runner.run_training``) holds on its learning curve: a run the rule
stopped early is converged by construction; a run that reached its maximum episode count is
judged on its whole curve by the same criterion (also when ``early_stop`` is off, so every
profile reports it). The acceptance goal of the ``converged`` profile — every selected source run
and ≥ 90 % of the target runs converged — is read off this table.
"""
from __future__ import annotations

import dataclasses
from typing import Mapping, Sequence

import numpy as np

from .config import StudyConfig


def converged_runs(curves: Mapping[str, Sequence[float]], rule, max_episodes: int) -> dict:
    """Run name → (episodes trained, stopped early, converged) under ``rule``."""
    judge = dataclasses.replace(rule, enabled=True, min_episodes=1)
    out = {}
    for name, curve in curves.items():
        n = len(curve)
        out[name] = (n, n < max_episodes, n < max_episodes or judge.should_stop(list(curve)))
    return out


LISTED_RUNS = 6
"""Names of not-converged runs listed per phase before the rest is counted."""


def _names(names: list[str]) -> str:
    if not names:
        return "–"
    more = len(names) - LISTED_RUNS
    return ", ".join(names[:LISTED_RUNS]) + (f" … (+{more})" if more > 0 else "")


def training_rows(cfg: StudyConfig, facts: Mapping) -> tuple[list[dict], str]:
    """(CSV rows, markdown) of the per-phase training length and convergence table."""
    from .tables import markdown_table
    src_cfg, tgt_cfg = facts["trainer_cfgs"]
    selected = {ch.name for ch in facts["choices"].values()}
    groups = [("source", src_cfg, facts["src_curves"]),
              ("source (selected)", src_cfg,
               {n: c for n, c in facts["src_curves"].items() if n in selected}),
              ("target", tgt_cfg, facts["tgt_curves"])]
    rows = []
    for phase, tcfg, curves in groups:
        runs = converged_runs(curves, tcfg.stop, tcfg.episodes)
        if not runs:
            continue
        eps = np.array([r[0] for r in runs.values()])
        conv = [n for n, r in runs.items() if r[2]]
        rows.append({"phase": phase, "runs": len(runs), "max_episodes": tcfg.episodes,
                     "stopped_early": sum(r[1] for r in runs.values()),
                     "converged": len(conv), "converged_pct": 100.0 * len(conv) / len(runs),
                     "episodes_min": int(eps.min()), "episodes_median": float(np.median(eps)),
                     "episodes_max": int(eps.max()),
                     "not_converged": _names(sorted(set(runs) - set(conv)))})
    md = markdown_table(
        ["phase", "runs", "max episodes", "stopped early", "converged", "episodes min / median / "
         "max", "not converged"],
        [[r["phase"], r["runs"], r["max_episodes"], r["stopped_early"],
          f"{r['converged']} ({r['converged_pct']:.0f} %)",
          f"{r['episodes_min']} / {r['episodes_median']:g} / {r['episodes_max']}",
          r["not_converged"]] for r in rows])
    return rows, md
