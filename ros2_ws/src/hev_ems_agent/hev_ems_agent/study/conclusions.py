"""Conclusions phrased from the numbers: which initialisation transfers best, and how surely.

Nothing here is pre-written about the outcome: each sentence is assembled from the Table III
statistics and the fuel evaluation. Higher JP and AP are better (rewards are negative costs),
lower TT is better; a difference is called *clear* only when the two 95 % intervals do not
overlap, which needs ≥ 2 seeds per cell.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

from .config import EXPLORATIONS, INITIALISATIONS
from .grid import EXPLORATION_LABELS
from .stats import SeedStat, seed_stat

#: Metric → True when larger is better.
HIGHER_IS_BETTER = {"JP": True, "AP": True, "TT": False, "pct_of_dp": True}
TIE = "tie"
"""Winner label when several initialisations share the best mean."""
PARAM_INITS = ("Gaussian_PS", "APS")
"""The initialisations whose source used parameter-space noise (the paper's claim)."""


def _best(stats: Mapping[str, SeedStat], metric: str) -> str | None:
    finite = {k: s for k, s in stats.items() if s.n > 0 and math.isfinite(s.mean)}
    if not finite:
        return None
    sign = 1.0 if HIGHER_IS_BETTER[metric] else -1.0
    return max(finite, key=lambda k: sign * finite[k].mean)


def _clearly_better(a: SeedStat, b: SeedStat, metric: str) -> bool:
    if not (math.isfinite(a.half_width) and math.isfinite(b.half_width)):
        return False
    if HIGHER_IS_BETTER[metric]:
        return a.low > b.high
    return a.high < b.low


def per_exploration_winners(cells: Mapping[tuple[str, str], Mapping[str, Sequence[float]]],
                            metric: str) -> dict[str, tuple[str, bool]]:
    """Exploration → (best initialisation by ``metric``, clearly better than the runner-up?)."""
    out = {}
    for expl in EXPLORATIONS:
        stats = {i: seed_stat(cells[(expl, i)][metric]) for i in INITIALISATIONS
                 if (expl, i) in cells}
        best = _best(stats, metric)
        if best is None:
            continue
        tied = [k for k, v in stats.items() if v.n > 0 and v.mean == stats[best].mean]
        if len(tied) > 1:               # equal means: no winner (e.g. TT equal to the run length)
            out[expl] = (TIE, False)
            continue
        others = {k: v for k, v in stats.items() if k != best}
        runner = _best(others, metric) if others else None
        clear = runner is not None and _clearly_better(stats[best], stats[runner], metric)
        out[expl] = (best, clear)
    return out


def _count_sentence(winners: Mapping[str, tuple[str, bool]], metric: str) -> str:
    counts: dict[str, int] = {}
    for best, _ in winners.values():
        counts[best] = counts.get(best, 0) + 1
    ranking = sorted(counts.items(), key=lambda kv: -kv[1])
    parts = ", ".join(f"{k} in {v} of {len(winners)}" for k, v in ranking)
    clear = [f"{EXPLORATION_LABELS[e]} ({b})" for e, (b, c) in winners.items() if c]
    text = f"- **{metric}**: best initialisation per target exploration — {parts}."
    if clear:
        text += " Clear (non-overlapping 95 % CI vs the runner-up) for: " + "; ".join(clear) + "."
    else:
        text += " No winner is clear of its runner-up at 95 % (intervals overlap or one seed)."
    return text


def _transfer_gain(cells, metric: str) -> list[str]:
    lines = []
    for init in INITIALISATIONS[1:]:
        gains = []
        for expl in EXPLORATIONS:
            if (expl, init) in cells and (expl, "TFS") in cells:
                a = seed_stat(cells[(expl, init)][metric]).mean
                b = seed_stat(cells[(expl, "TFS")][metric]).mean
                if math.isfinite(a) and math.isfinite(b):
                    gains.append(a - b)
        if gains:
            mean_gain = sum(gains) / len(gains)
            better = sum(1 for g in gains if (g > 0) == HIGHER_IS_BETTER[metric] and g != 0)
            lines.append(f"{init}: {metric} − TFS = {mean_gain:+.4g} on average, better than "
                         f"TFS under {better} of {len(gains)} explorations")
    return lines


def conclusions(cells: Mapping[tuple[str, str], Mapping[str, Sequence[float]]],
                fuel_pct: Mapping[tuple[str, str], Sequence[float]], n_seeds: int) -> list[str]:
    """Markdown bullet lines drawn from the data.

    Args:
        cells: (exploration, init) → {"JP", "AP", "TT": per-seed values}.
        fuel_pct: (exploration, init) → per-seed % of DP fuel economy on the target cycle.
        n_seeds: Seeds per cell (1 → the report says differences are anecdotal).
    """
    lines = []
    winners = {m: per_exploration_winners(cells, m) for m in ("JP", "AP", "TT")}
    for metric, w in winners.items():
        if w:
            lines.append(_count_sentence(w, metric))
    for metric in ("JP", "AP"):
        gains = _transfer_gain(cells, metric)
        if gains:
            lines.append(f"- Transfer vs training from scratch ({metric}): " + "; ".join(gains) + ".")
    auc = _auc_lines(cells)
    if auc:
        lines.append("- Area-under-curve ratio vs TFS (Taylor & Stone; > 0 = transfer helped over "
                     "the whole run), mean over explorations: " + "; ".join(auc) + ".")
    lines.append(_param_claim(winners))
    if fuel_pct:
        stats = {k: seed_stat(v) for k, v in fuel_pct.items()}
        best = _best(stats, "pct_of_dp")
        if best is not None:
            e, i = best
            lines.append(f"- Best target fuel economy: {EXPLORATION_LABELS[e]} × {i} at "
                         f"{stats[best].format(3)} % of the DP optimum on the target cycle.")
    if n_seeds < 2:
        lines.append("- One seed per cell: there are no confidence intervals, so every "
                     "difference above is anecdotal; run the paper profile (≥ 3 seeds).")
    return lines


def _auc_lines(cells) -> list[str]:
    out = []
    for init in INITIALISATIONS[1:]:
        means = [seed_stat(cells[(e, init)]["AUC"]).mean for e in EXPLORATIONS
                 if (e, init) in cells and "AUC" in cells[(e, init)]]
        means = [m for m in means if math.isfinite(m)]
        if means:
            out.append(f"{init} {sum(means) / len(means):+.3g}")
    return out


def _param_claim(winners: Mapping[str, Mapping[str, tuple[str, bool]]]) -> str:
    votes, total, clear = 0, 0, 0
    for metric in ("JP", "AP"):
        for best, is_clear in winners.get(metric, {}).values():
            total += 1
            if best in PARAM_INITS:
                votes += 1
                clear += int(is_clear)
    if total == 0:
        return "- Not enough data to test the paper's claim about parameter noise."
    if votes <= total / 2:
        verdict = "does not support"
    elif clear > total / 2:
        verdict = "supports"
    else:
        verdict = "leans towards (without a clear 95 % margin in most comparisons)"
    return (f"- The paper's claim (parameter-noise sources transfer best): a parameter-noise "
            f"initialisation ({' or '.join(PARAM_INITS)}) is best in {votes} of {total} "
            f"(exploration × JP/AP) comparisons ({clear} of them clear at 95 %), so this run "
            f"{verdict} it.")
