"""REPORT.md, tables and figures of the methods study (from :func:`.methods_eval.evaluate_study`).

The verdict lines are computed, never written by hand: the best arm (highest mean like-for-like
% of DP on the target), whether it reaches ECMS there and on how many unseen cycles, whether every
seed of it ends within ±0.02 of SoC₀ on every cycle, the stretch goal (≥ 99 % of DP on every
cycle), and for each fine-tuning arm whether its target learning curve stays within 0.5 points
of the clone it started from and ends above it.
"""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from hev_sim.configtools import atomic_write_text

from .methods_config import ARMS, MethodsConfig
from .stats import seed_stat

SOC_TOL = 0.02
"""Charge sustained: |final SoC − SoC₀| ≤ this on every cycle (the issue's acceptance)."""
STRETCH_PCT = 99.0
"""The stretch goal: ≥ this % of DP (like-for-like) on every cycle."""
CURVE_DROP_PTS = 0.5
"""Fine-tuning keeps its start: the curve never falls more than this below the clone's point."""


def _by(entries: list[dict], arm: str, cycle: str) -> list[dict]:
    return [e for e in entries if e["arm"] == arm and e["cycle"] == cycle]


def _stat(entries: list[dict], arm: str, cycle: str, key: str):
    return seed_stat([e[key] for e in _by(entries, arm, cycle)])


def fuel_table(cfg: MethodsConfig, res: dict) -> str:
    """Markdown: per cycle, every arm and yardstick — like-for-like and SoC-corrected % of DP
    (mean ± 95 % CI over seeds) and the range of final SoCs."""
    lines = ["| cycle | policy | % of DP like-for-like | % of DP SoC-corrected | final SoC |",
             "|---|---|---|---|---|"]
    for cycle in res["cycles"]:
        for arm in (*cfg.arms, "ECMS", "rule"):
            rows = _by(res["entries"], arm, cycle)
            socs = [e["soc_final"] for e in rows]
            label = ARMS[arm].label if arm in ARMS else arm
            lines.append(f"| {cycle} | {label} | {_stat(res['entries'], arm, cycle, 'pct_same').format(4)}"
                         f" | {_stat(res['entries'], arm, cycle, 'pct').format(4)} | "
                         f"{min(socs):.3f}–{max(socs):.3f} |")
    return "\n".join(lines)


def verdict(cfg: MethodsConfig, res: dict) -> dict:
    """The acceptance facts (module docstring) as numbers and booleans."""
    ent, target, unseen = res["entries"], res["cycles"][0], res["cycles"][1:]
    mean = {a: _stat(ent, a, target, "pct_same").mean for a in (*cfg.arms, "ECMS")}
    best = max(cfg.arms, key=lambda a: -math.inf if math.isnan(mean[a]) else mean[a])
    beats = [c for c in unseen
             if _stat(ent, best, c, "pct_same").mean >= _stat(ent, "ECMS", c, "pct_same").mean]
    socs = [e["soc_final"] for e in ent if e["arm"] == best]
    lowest = min(_stat(ent, best, c, "pct_same").mean for c in res["cycles"])
    return {"best": best, "best_target_pct_same": mean[best], "ecms_target_pct_same": mean["ECMS"],
            "beats_ecms_on_target": mean[best] >= mean["ECMS"], "unseen_beaten": beats,
            "n_unseen": len(unseen), "soc_sustained": all(abs(s - cfg.soc_init) <= SOC_TOL
                                                          for s in socs),
            "worst_soc_dev": max(abs(s - cfg.soc_init) for s in socs),
            "lowest_pct_same": lowest, "stretch": lowest >= STRETCH_PCT,
            "finetune": {arm: curve_verdict(c) for arm, c in res["curves"].items()}}


def curve_verdict(curves: list[list[float]]) -> dict:
    """Per seed: the largest drop below the start (points) and the end minus the start."""
    drops = [max(c[0] - min(c), 0.0) for c in curves]
    gains = [c[-1] - c[0] for c in curves]
    return {"max_drop_pts": max(drops), "end_minus_start_pts": gains,
            "kept": max(drops) <= CURVE_DROP_PTS and all(g > 0 for g in gains)}


def _verdict_lines(cfg: MethodsConfig, v: dict) -> list[str]:
    yes = {True: "**yes**", False: "**no**"}
    lines = [f"- Best arm (mean like-for-like % of DP on {cfg.target_cycle}): "
             f"**{ARMS[v['best']].label}**, {v['best_target_pct_same']:.2f} % against ECMS "
             f"{v['ecms_target_pct_same']:.2f} %: at least ECMS on the target — "
             f"{yes[v['beats_ecms_on_target']]}; on {len(v['unseen_beaten'])} of {v['n_unseen']} "
             f"unseen cycles ({', '.join(v['unseen_beaten']) or 'none'}).",
             f"- Every seed of it within ±{SOC_TOL} of SoC₀ on every cycle — "
             f"{yes[v['soc_sustained']]} (largest deviation {v['worst_soc_dev']:.3f}).",
             f"- Stretch, ≥ {STRETCH_PCT:g} % of DP on every cycle — {yes[v['stretch']]} "
             f"(lowest cycle mean {v['lowest_pct_same']:.2f} %)."]
    for arm, fv in v["finetune"].items():
        lines.append(f"- {ARMS[arm].label}: the {cfg.target_cycle} curve stays within "
                     f"{CURVE_DROP_PTS} points "
                     f"of the clone and ends above it — {yes[fv['kept']]} (largest drop "
                     f"{fv['max_drop_pts']:.2f} points; end − start "
                     f"{', '.join(f'{g:+.2f}' for g in fv['end_minus_start_pts'])}).")
    return lines


def _bars(cfg: MethodsConfig, res: dict, path: Path) -> Path:
    import matplotlib.pyplot as plt
    cycles, arms = res["cycles"], list(cfg.arms)
    fig, ax = plt.subplots(figsize=(max(8.0, 1.6 * len(cycles)), 4.5))
    width = 0.8 / len(arms)
    for j, arm in enumerate(arms):
        stats = [_stat(res["entries"], arm, c, "pct_same") for c in cycles]
        x = np.arange(len(cycles)) + (j - (len(arms) - 1) / 2) * width
        ax.bar(x, [s.mean for s in stats], width, label=ARMS[arm].label,
               yerr=[0.0 if math.isnan(s.half_width) else s.half_width for s in stats], capsize=2)
    for name, style in (("ECMS", "k_"), ("rule", "r_")):
        ax.plot(np.arange(len(cycles)), [_stat(res["entries"], name, c, "pct_same").mean
                                         for c in cycles], style, markersize=28, mew=2, label=name)
    shown = [s["pct_same"] for s in res["entries"] if math.isfinite(s["pct_same"])]
    ax.set_ylim(max(min(shown) - 2.0, 0.0), max(max(shown), 100.0) + 0.5)
    ax.set_xticks(np.arange(len(cycles)), cycles)
    ax.set_ylabel("% of DP, like-for-like (mean, 95 % CI)")
    ax.set_title(f"Methods: trained on {', '.join(cfg.source_cycles)}; {cfg.target_cycle} target")
    ax.legend(fontsize=7, ncol=2, loc="lower left")
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def _curves(cfg: MethodsConfig, res: dict, path: Path) -> Path | None:
    if not res["curves"]:
        return None
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    for arm, curves in res["curves"].items():
        n = min(len(c) for c in curves)
        arr = np.array([c[:n] for c in curves])
        x = np.arange(n) * cfg.checkpoint_every
        line, = ax.plot(x, arr.mean(axis=0), label=ARMS[arm].label)
        ax.fill_between(x, arr.min(axis=0), arr.max(axis=0), color=line.get_color(), alpha=0.2)
    ecms = _stat(res["entries"], "ECMS", res["cycles"][0], "pct").mean
    ax.axhline(ecms, color="k", ls="--", lw=1, label="ECMS")
    ax.set_xlabel(f"{cfg.target_cycle} fine-tuning episode (0 = the clone)")
    ax.set_ylabel("% of DP, SoC-corrected (greedy)")
    ax.set_title("Fine-tuning keeps what the clone knows? (mean, band = seed range)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _csv(entries: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(entries[0]))
    w.writeheader()
    w.writerows(entries)
    return buf.getvalue()


def write_report(cfg: MethodsConfig, root: Path, res: dict) -> Path:
    """Write tables/, figures/ and REPORT.md; returns REPORT.md's path."""
    from hev_sim.control.baselines.ceiling import ceiling_table
    v = verdict(cfg, res)
    atomic_write_text(root / "tables" / "entries.csv", _csv(res["entries"]))
    atomic_write_text(root / "tables" / "verdict.json", json.dumps(v, indent=1))
    atomic_write_text(root / "tables" / "curves.json", json.dumps(res["curves"], indent=1))
    bars = _bars(cfg, res, root / "figures" / "pct_of_dp.png")
    curves = _curves(cfg, res, root / "figures" / "finetune_curves.png")
    t = res["timings"]
    text = "\n".join([
        f"# Methods study `{cfg.name}`", "",
        f"{cfg.seeds} seeds per arm; source cycles {', '.join(cfg.source_cycles)}; target "
        f"{cfg.target_cycle} ({cfg.target_episodes} episodes); unseen: "
        f"{', '.join(res['cycles'][1:]) or 'none'}. Wall time of this invocation "
        f"{t['total_wall_s'] / 60:.1f} min. Like-for-like = raw fuel against DP steered to the "
        "policy's own final SoC; SoC-corrected = the study's pct_of_dp.", "",
        "## Verdict", "", *_verdict_lines(cfg, v), "",
        "## Fuel", "", fuel_table(cfg, res), "", f"![% of DP]({bars.relative_to(root)})", "",
        *([f"![fine-tuning]({curves.relative_to(root)})", ""] if curves else []),
        "## The rewards' own optimum (reward ceiling, DP on the reward)", "",
        ceiling_table(res["ceilings"]), "",
        "## Timings", "", *[f"- {k}: {val['wall_s'] / 60:.1f} min" for k, val in t.items()
                            if isinstance(val, dict) and "wall_s" in val], ""])
    atomic_write_text(root / "REPORT.md", text)
    return root / "REPORT.md"
