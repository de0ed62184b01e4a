"""The study's Table III against the paper's, cell by cell and winner by winner.

The paper reports one run per cell; the study has ``target_seeds`` runs and a 95 % Student-t
interval. So a published value is *consistent* with ours when it lies inside our interval, and
*clearly* off when it lies outside it (ours better or worse; the direction follows
``conclusions.HIGHER_IS_BETTER``: higher JP / AP, lower TT). With one seed there is no interval
and only the direction is stated. Per exploration the best initialisation is compared: the
paper's (from its values) against ours, and a disagreement is *clear* when our winner's interval
lies clear of our own interval for the paper's winner.

Our side is the paper-code basis when the runs logged it (the paper's units), else whatever
basis is given — the caller labels it. Nothing here is pre-written about the outcome.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

from .conclusions import (HIGHER_IS_BETTER, TIE, _clearly_better, per_exploration_winners,
                          without_stuck_tt)
from .config import EXPLORATIONS, INITIALISATIONS
from .grid import EXPLORATION_LABELS
from .stats import SeedStat, seed_stat

#: The Table III metrics compared.
METRICS = ("JP", "AP", "TT")


def cell_verdict(ours: SeedStat, paper: float | None, metric: str) -> str:
    """How the published value sits against ours: within CI / ours better|worse (clear | 1 seed)."""
    if paper is None or ours.n == 0 or not math.isfinite(ours.mean):
        return "n/a" if paper is None else "ours n/r"
    if ours.mean == paper:
        return "equal"
    better = (ours.mean > paper) == HIGHER_IS_BETTER[metric]
    word = "ours better" if better else "ours worse"
    if not math.isfinite(ours.half_width):
        return f"{word} (1 seed)"
    if ours.low <= paper <= ours.high:
        return "within our 95 % CI"
    return f"{word} (clear)"


def compare_cells(cells: Mapping[tuple[str, str], Mapping[str, Sequence[float]]],
                  paper: Mapping[tuple[str, str], Mapping[str, float | None]]
                  ) -> tuple[list[dict], list[list[str]]]:
    """Per cell: each metric's published value, ours (mean ± CI) and the verdict.

    Returns:
        (csv rows, markdown rows) in Table III order.
    """
    rows, md = [], []
    for e in EXPLORATIONS:
        for i in INITIALISATIONS:
            if (e, i) not in cells:
                continue
            row: dict[str, Any] = {"exploration": e, "initialisation": i}
            line = [EXPLORATION_LABELS[e], i]
            for m in METRICS:
                st, pv = seed_stat(cells[(e, i)][m]), paper.get((e, i), {}).get(m)
                verdict = cell_verdict(st, pv, m)
                row.update({f"{m}_paper": pv, f"{m}_mean": st.mean, f"{m}_ci95": st.half_width,
                            f"{m}_n": st.n, f"{m}_verdict": verdict})
                line += ["n/a" if pv is None else f"{pv:g}", st.format(4 if m != "TT" else 3),
                         verdict]
            rows.append(row)
            md.append(line)
    return rows, md


def compare_winners(cells: Mapping[tuple[str, str], Mapping[str, Sequence[float]]],
                    paper: Mapping[tuple[str, str], Mapping[str, float | None]],
                    excluded: Mapping[tuple[str, str], set] | None = None) -> list[dict]:
    """Per exploration × metric: the paper's best initialisation, ours, and whether they agree.

    ``excluded``: (exploration, init) → seed indices of stuck runs, left out of the TT winners
    (as in :func:`hev_ems_agent.study.conclusions.conclusions`).

    Each dict: exploration, metric, paper_best (None when a published value is missing),
    ours_best, ours_clear (our winner clear of our runner-up at 95 %), agree (None when either
    side has no winner), disagreement_clear (ours clearly beats our value of the paper's pick).
    """
    out = []
    tt_cells = without_stuck_tt(cells, excluded) if excluded else cells
    for m in METRICS:
        cells_m = tt_cells if m == "TT" else cells
        ours = per_exploration_winners(cells_m, m)
        theirs = _paper_winners(paper, m)
        for e in EXPLORATIONS:
            if e not in ours:
                continue
            best, clear = ours[e]
            pbest = theirs.get(e)
            agree = None if pbest in (None, TIE) or best == TIE else best == pbest
            dis_clear = False
            if agree is False and (e, pbest) in cells_m:
                dis_clear = _clearly_better(seed_stat(cells_m[(e, best)][m]),
                                            seed_stat(cells_m[(e, pbest)][m]), m)
            out.append({"exploration": e, "metric": m, "paper_best": pbest, "ours_best": best,
                        "ours_clear": clear, "agree": agree, "disagreement_clear": dis_clear})
    return out


def _paper_winners(paper, metric: str) -> dict[str, str]:
    """Exploration → the paper's best initialisation by ``metric`` (skips one with a gap)."""
    out = {}
    for e in EXPLORATIONS:
        values = {i: paper.get((e, i), {}).get(metric) for i in INITIALISATIONS}
        if any(v is None for v in values.values()):
            continue
        w = per_exploration_winners({(e, i): {metric: [v]} for i, v in values.items()}, metric)
        out[e] = w[e][0]
    return out


def winners_markdown(winners: Sequence[Mapping[str, Any]]) -> list[list[str]]:
    """Markdown rows of :func:`compare_winners`."""
    def agree(w) -> str:
        if w["agree"] is None:
            return "n/a"
        if w["agree"]:
            return "agree" + (" (clear at 95 %)" if w["ours_clear"] else " (not clear at 95 %)")
        return "disagree" + (" (clear at 95 %)" if w["disagreement_clear"] else
                             " (not clear at 95 %)")
    return [[EXPLORATION_LABELS[w["exploration"]], w["metric"], w["paper_best"] or "n/a",
             w["ours_best"], agree(w)] for w in winners]


def comparison_lines(cells, paper, basis_label: str, excluded=None) -> list[str]:
    """Conclusion bullets: winners agreement (stuck runs' TT left out, see
    :func:`compare_winners`), cell-by-cell counts, the jumpstart gap."""
    if not any(v is not None for m in paper.values() for v in m.values()):
        return ["- No published Table III values were given: no comparison with the paper."]
    winners = compare_winners(cells, paper, excluded)
    lines = []
    for m in METRICS:
        ws = [w for w in winners if w["metric"] == m and w["agree"] is not None]
        if not ws:
            continue
        agree = [w for w in ws if w["agree"]]
        dis = [w for w in ws if not w["agree"]]
        text = (f"- **Against the paper, {m}** ({basis_label}): our best initialisation per "
                f"exploration is the paper's in {len(agree)} of {len(ws)}")
        if agree:
            text += " (" + "; ".join(f"{EXPLORATION_LABELS[w['exploration']]}: {w['ours_best']}"
                                     + (", clear at 95 %" if w["ours_clear"] else "")
                                     for w in agree) + ")"
        if dis:
            text += "; it differs for " + "; ".join(
                f"{EXPLORATION_LABELS[w['exploration']]} (paper {w['paper_best']}, ours "
                f"{w['ours_best']}" + (", clear at 95 %)" if w["disagreement_clear"] else
                                       ", not clear at 95 %)") for w in dis)
        lines.append(text + ".")
    rows, _ = compare_cells(cells, paper)
    counts: dict[str, int] = {}
    for r in rows:
        for m in METRICS:
            v = r[f"{m}_verdict"]
            if v != "n/a":
                counts[v] = counts.get(v, 0) + 1
    if counts:
        lines.append(f"- **Cell by cell** ({basis_label}), {sum(counts.values())} published "
                     "values (cells × JP/AP/TT): " + ", ".join(
                         f"{v}: {n}" for v, n in sorted(counts.items(), key=lambda kv: -kv[1]))
                     + ".")
    gap = _jumpstart_gap(cells, paper)
    if gap is not None:
        lines.append(f"- **Jumpstart gap** (transferred JP − TFS JP, mean over explorations and "
                     f"initialisations, mean reward/step): paper {gap[1]:+.4g}, ours "
                     f"{gap[0]:+.4g} ({basis_label}).")
    return lines


def _jumpstart_gap(cells, paper) -> tuple[float, float] | None:
    ours, theirs = [], []
    for e in EXPLORATIONS:
        p_tfs, o_tfs = paper.get((e, "TFS"), {}).get("JP"), (e, "TFS") in cells
        for i in INITIALISATIONS[1:]:
            pv = paper.get((e, i), {}).get("JP")
            if p_tfs is None or pv is None or not o_tfs or (e, i) not in cells:
                continue
            a, b = seed_stat(cells[(e, i)]["JP"]).mean, seed_stat(cells[(e, "TFS")]["JP"]).mean
            if math.isfinite(a) and math.isfinite(b):
                ours.append(a - b)
                theirs.append(pv - p_tfs)
    if not ours:
        return None
    return sum(ours) / len(ours), sum(theirs) / len(theirs)


#: The paper's setting of its Table III (its text and code): target cycle, episodes, SoC₀, basis.
PAPER_SETTING = {"target_cycle": "NEDC", "target_episodes": 300, "soc_init": 0.65,
                 "reward_basis": "paper_code"}


def setting_caveat(cfg) -> list[str]:
    """A bullet naming where this study's setting differs from the paper's (none if it does not)."""
    diffs = [f"{k} {getattr(cfg, k)!r} (paper {v!r})" for k, v in PAPER_SETTING.items()
             if getattr(cfg, k) != v]
    if not diffs:
        return []
    return ["- The paper's values come from another setting than this run's: " + "; ".join(diffs)
            + ". Differences from the paper may come from these as much as from the method."]
