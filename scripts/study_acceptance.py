#!/usr/bin/env python3
"""The converged-study acceptance figures of one or more finished studies, side by side.

Reads each study's ``eval/evaluations.json`` (written by ``hev-ems study``) and prints, per
study: on the target cycle, the transferred cells' % of DP (median, range), their final SoC
range, how many cells (mean over seeds) are within |ΔSoC| ≤ the tolerance of SoC₀ *and* at or
above the fuel bar (% of DP), and the same for TFS; on every other evaluated cycle, the median
% of DP of the transferred cells and how many beat the rule-based strategy, beside the
rule-based and ECMS figures.

    scripts/study_acceptance.py runs/converged-2026-12-17 runs/kinetic-2026-12-18
"""
from __future__ import annotations

import argparse
import json
import statistics
from collections import defaultdict
from pathlib import Path


def _cells(entries: list[dict]) -> dict:
    """(cycle, exploration, init) → (mean % of DP, mean final SoC) over seeds."""
    acc = defaultdict(list)
    for e in entries:
        acc[(e["cycle"], e["exploration"], e["init"])].append((e["pct_of_dp"], e["soc_final"]))
    return {k: (statistics.fmean(p for p, _ in v), statistics.fmean(s for _, s in v))
            for k, v in acc.items()}


def summarise(study: Path, soc0: float, soc_tol: float, bar_pct: float) -> list[str]:
    """Markdown lines of one study's acceptance figures."""
    ev = json.loads((study / "eval" / "evaluations.json").read_text())
    cells = _cells(ev["target"] + ev["general"])
    lines = [f"## {study.name}", "",
             "| cycle | cells | % of DP median (range) | final SoC range | meet SoC & fuel bar | "
             "beat rule | rule % (SoC) | ECMS % (SoC) |", "|---|---|---|---|---|---|---|---|"]
    for cycle in dict.fromkeys(k[0] for k in cells):
        y = ev["yardsticks"].get(cycle, {})
        rule, ecms = y.get("rule", {}), y.get("ECMS", {})
        for group, pick in (("transferred", lambda i: i != "TFS"), ("TFS", lambda i: i == "TFS")):
            vals = [v for k, v in cells.items() if k[0] == cycle and pick(k[2])]
            if not vals:
                continue
            pct, soc = [p for p, _ in vals], [s for _, s in vals]
            meet = sum(abs(s - soc0) <= soc_tol and p >= bar_pct for p, s in vals)
            beat = sum(p > rule.get("pct_of_dp", float("inf")) for p in pct)
            lines.append(
                f"| {cycle} | {group} ({len(vals)}) | {statistics.median(pct):.1f} "
                f"({min(pct):.1f}–{max(pct):.1f}) | {min(soc):.3f}–{max(soc):.3f} | "
                f"{meet}/{len(vals)} | {beat}/{len(vals)} | "
                f"{rule.get('pct_of_dp', float('nan')):.1f} ({rule.get('soc_final', float('nan')):.3f}) | "
                f"{ecms.get('pct_of_dp', float('nan')):.1f} ({ecms.get('soc_final', float('nan')):.3f}) |")
    return lines + [""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("studies", nargs="+", type=Path, help="<runs_dir>/<name> folders")
    ap.add_argument("--soc0", type=float, default=0.6, help="initial SoC of the study")
    ap.add_argument("--soc-tol", type=float, default=0.02, help="allowed |final SoC − SoC₀|")
    ap.add_argument("--bar-pct", type=float, default=95.0, help="fuel bar, %% of DP")
    args = ap.parse_args(argv)
    for study in args.studies:
        if not (study / "eval" / "evaluations.json").is_file():
            ap.error(f"{study}: no eval/evaluations.json; run the study to its end first")
        print("\n".join(summarise(study, args.soc0, args.soc_tol, args.bar_pct)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
