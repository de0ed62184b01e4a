"""The baselines table (CSV + markdown) and one figure per cycle.

Table rows: cycle × policy (DP, ECMS, rule) → L/100 km raw and SoC-corrected, final SoC, ΔSoC,
and the fuel economy as a percentage of DP's,

    economy_pct_of_dp = 100 · FC_DP,corrected / FC_policy,corrected

(fuel economy is distance per fuel, so the optimum scores 100 % and every other policy less).
The figure per cycle stacks speed, SoC and engine power over time for the three policies.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Mapping

import numpy as np

from hev_sim.configtools import atomic_write_text

COLUMNS = ("cycle", "policy", "l_per_100km", "l_per_100km_corrected", "soc_final", "delta_soc",
           "economy_pct_of_dp", "fuel_g", "engine_starts", "unmet_traction_j")
"""Columns of the baselines table, in order."""
POLICY_STYLE = {"DP": ("black", "-"), "ECMS": ("tab:blue", "--"), "rule": ("tab:orange", ":")}
"""Line colour and style per policy in the figures."""


def table_rows(results: Mapping[str, Mapping[str, object]]) -> list[dict]:
    """Rows of the table from ``{cycle: {policy: EvalResult}}`` (DP first when present)."""
    rows = []
    for cycle, by_policy in results.items():
        dp = by_policy.get("DP")
        for policy, r in by_policy.items():
            pct = (100.0 * dp.fuel_l_per_100km_corrected / r.fuel_l_per_100km_corrected
                   if dp is not None and r.fuel_l_per_100km_corrected > 0 else float("nan"))
            rows.append({"cycle": cycle, "policy": policy, "l_per_100km": r.fuel_l_per_100km,
                         "l_per_100km_corrected": r.fuel_l_per_100km_corrected,
                         "soc_final": r.soc_final, "delta_soc": r.delta_soc,
                         "economy_pct_of_dp": pct, "fuel_g": r.fuel_g,
                         "engine_starts": r.engine_starts, "unmet_traction_j": r.unmet_traction_j})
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
            "% of DP economy | engine starts |")
    lines = [head, "|" + "---|" * 8]
    for r in rows:
        lines.append(f"| {r['cycle']} | {r['policy']} | {r['l_per_100km']:.3f} | "
                     f"{r['l_per_100km_corrected']:.3f} | {r['soc_final']:.3f} | "
                     f"{r['delta_soc']:+.3f} | {r['economy_pct_of_dp']:.1f} | {r['engine_starts']} |")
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
    """PNG of speed, SoC and engine power over time for each policy of one cycle."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(11, 7.5), sharex=True,
                             gridspec_kw={"height_ratios": [1, 1.4, 1.6]})
    first = next(iter(by_policy.values())).trajectory
    axes[0].plot(first.t_s, first.speed_mps * 3.6, color="0.35", lw=1)
    axes[0].set_ylabel("speed\n[km/h]")
    for name, r in by_policy.items():
        color, ls = POLICY_STYLE.get(name, (None, "-"))
        tr = r.trajectory
        t_end = np.append(tr.t_s, tr.t_s[-1] + (tr.t_s[1] - tr.t_s[0] if tr.t_s.size > 1 else 1.0))
        label = f"{name}: {r.fuel_l_per_100km_corrected:.2f} L/100 km (SoC-corr.)"
        axes[1].plot(t_end, tr.soc, color=color, ls=ls, lw=1.4, label=label)
        axes[2].plot(tr.t_s, tr.power_eng_w / 1e3, color=color, ls=ls, lw=1.0, label=name,
                     drawstyle="steps-post", alpha=0.85)
    axes[1].axhline(first.soc[0], color="0.6", lw=0.8, zorder=0)
    axes[1].set_ylabel("SoC [–]")
    axes[1].legend(loc="best", fontsize=8, frameon=False)
    axes[2].set_ylabel("engine power\n[kW]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="upper left", fontsize=8, frameon=False, ncol=len(by_policy))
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
