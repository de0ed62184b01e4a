"""The baselines table (CSV + markdown) and one figure per cycle.

Table rows: cycle × policy (DP, ECMS, rule) → L/100 km raw and SoC-corrected, final SoC, ΔSoC,
the share of steps whose traction demand was not met (flagged in the markdown when above 0: the
fuel figure is then for a slower drive than the cycle's), and the fuel economy as a percentage
of DP's,

    economy_pct_of_dp = 100 · FC_DP,corrected / FC_policy,corrected

(fuel economy is distance per fuel, so the optimum scores 100 % and every other policy less).
Because the SoC correction values charge at one fixed efficiency (hev_sim.model.accounting), a policy
that ends off its start SoC can gain or lose a little in that comparison; the like-for-like column

    economy_pct_of_dp_same_soc = 100 · fuel_DP(SoC_end = policy's final SoC) / fuel_policy

compares raw fuel with the DP optimum steered to the policy's own final SoC (DP's terminal miss,
≤ terminal_tol, corrected), which needs no correction assumption.
The figure per cycle stacks speed, the SoC of the three policies on one axis, and one engine-power
strip per policy (a shared scale), so the strategies' on/off patterns can be told apart at a glance.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Mapping

import numpy as np

from hev_sim.configtools import atomic_write_text

COLUMNS = ("cycle", "policy", "l_per_100km", "l_per_100km_corrected", "soc_final", "delta_soc",
           "economy_pct_of_dp", "economy_pct_of_dp_same_soc", "fuel_g", "engine_starts",
           "unmet_traction_j", "infeasible_share")
"""Columns of the baselines table, in order."""
POLICY_STYLE = {"DP": ("black", "-"), "ECMS": ("tab:blue", "--"), "rule": ("tab:orange", ":")}
"""Line colour and style per policy in the figures."""


def table_rows(results: Mapping[str, Mapping[str, object]],
               same_soc_dp_fuel_g: Mapping[str, Mapping[str, float]] | None = None) -> list[dict]:
    """Rows of the table from ``{cycle: {policy: EvalResult}}`` (DP first when present).

    ``same_soc_dp_fuel_g[cycle][policy]`` is DP's fuel (g) at that policy's final SoC, if known.
    """
    rows, same = [], same_soc_dp_fuel_g or {}
    for cycle, by_policy in results.items():
        dp = by_policy.get("DP")
        for policy, r in by_policy.items():
            pct = (100.0 * dp.fuel_l_per_100km_corrected / r.fuel_l_per_100km_corrected
                   if dp is not None and r.fuel_l_per_100km_corrected > 0 else float("nan"))
            ref = 100.0 if policy == "DP" else same.get(cycle, {}).get(policy)
            pct_same = (ref if policy == "DP" else 100.0 * ref / r.fuel_g
                        if ref is not None and r.fuel_g > 0 else float("nan"))
            rows.append({"cycle": cycle, "policy": policy, "l_per_100km": r.fuel_l_per_100km,
                         "l_per_100km_corrected": r.fuel_l_per_100km_corrected,
                         "soc_final": r.soc_final, "delta_soc": r.delta_soc,
                         "economy_pct_of_dp": pct, "economy_pct_of_dp_same_soc": pct_same,
                         "fuel_g": r.fuel_g,
                         "engine_starts": r.engine_starts, "unmet_traction_j": r.unmet_traction_j,
                         "infeasible_share": r.infeasible_share})
    return rows


def to_csv(rows: list[dict]) -> str:
    """CSV text of the table (full precision)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def to_markdown(rows: list[dict], extra: Mapping[str, str] | None = None) -> str:
    """Markdown table (rounded for reading); ``extra`` adds ``key: value`` lines below it."""
    head = ("| cycle | policy | L/100 km | L/100 km (SoC-corr.) | final SoC | ΔSoC | "
            "% of DP economy | % of DP, same final SoC | engine starts |")
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        unmet = r.get("infeasible_share", 0.0)     # a slower drive than the cycle: say so loudly
        flag = f" (**demand unmet on {100 * unmet:.1f} % of steps!**)" if unmet > 0 else ""
        lines.append(f"| {r['cycle']} | {r['policy']} | {r['l_per_100km']:.3f}{flag} | "
                     f"{r['l_per_100km_corrected']:.3f} | {r['soc_final']:.3f} | "
                     f"{r['delta_soc']:+.3f} | {r['economy_pct_of_dp']:.1f} | "
                     f"{r['economy_pct_of_dp_same_soc']:.1f} | {r['engine_starts']} |")
    for k, v in (extra or {}).items():
        lines.append(f"\n{k}: {v}")
    return "\n".join(lines) + "\n"


def write_tables(rows: list[dict], out_dir: str | Path, extra: Mapping[str, str] | None = None
                 ) -> tuple[Path, Path]:
    """Write ``baselines.csv`` and ``baselines.md`` atomically into ``out_dir``; return the paths."""
    out = Path(out_dir)
    csv_path, md_path = out / "baselines.csv", out / "baselines.md"
    atomic_write_text(csv_path, to_csv(rows))
    atomic_write_text(md_path, to_markdown(rows, extra))
    return csv_path, md_path


def plot_cycle(cycle_name: str, by_policy: Mapping[str, object], path: str | Path) -> Path:
    """PNG of one cycle: speed, SoC of every policy, then one engine-power strip per policy."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(by_policy)
    fig, axes = plt.subplots(2 + n, 1, figsize=(11, 4.2 + 1.25 * n), sharex=True,
                             gridspec_kw={"height_ratios": [1.0, 1.8] + [0.8] * n})
    first = next(iter(by_policy.values())).trajectory
    axes[0].fill_between(first.t_s, first.speed_mps * 3.6, color="0.8", lw=0)
    axes[0].plot(first.t_s, first.speed_mps * 3.6, color="0.35", lw=0.8)
    axes[0].set_ylabel("speed\n[km/h]")
    p_top = max(float(np.max(r.trajectory.power_eng_w)) for r in by_policy.values()) / 1e3
    for ax, (name, r) in zip(axes[2:], by_policy.items()):
        color, ls = POLICY_STYLE.get(name, ("tab:gray", "-"))
        tr = r.trajectory
        t_end = np.append(tr.t_s, tr.t_s[-1] + (tr.t_s[1] - tr.t_s[0] if tr.t_s.size > 1 else 1.0))
        label = (f"{name}: {r.fuel_l_per_100km_corrected:.2f} L/100 km SoC-corr., "
                 f"final SoC {r.soc_final:.3f}")
        axes[1].plot(t_end, tr.soc, color=color, ls=ls, lw=1.5, label=label)
        ax.fill_between(tr.t_s, tr.power_eng_w / 1e3, step="post", color=color, alpha=0.55, lw=0)
        ax.set_ylim(0, max(p_top * 1.1, 1.0))
        ax.set_ylabel(f"{name}\nengine [kW]", fontsize=9)
        ax.text(0.995, 0.9, f"{r.engine_starts} starts", transform=ax.transAxes, ha="right",
                va="top", fontsize=8, color="0.3")
    axes[1].axhline(first.soc[0], color="0.6", lw=0.8, zorder=0)
    axes[1].set_ylabel("SoC [–]")
    axes[1].legend(loc="best", fontsize=8, frameon=True, framealpha=0.85, edgecolor="none")
    axes[-1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.spines[["top", "right"]].set_visible(False)
    fig.suptitle(f"{cycle_name}: DP optimum vs adaptive ECMS vs rule-based", fontsize=11)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path
