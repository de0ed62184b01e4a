"""What ``hev-ems cycles`` prints and draws: one summary row per cycle, and a PNG of a trace.

:func:`summary` gives duration, distance, top and mean speed, largest acceleration and
deceleration, and the share of standstill; :func:`table` formats rows for a terminal;
:func:`plot_cycle` draws speed (km/h) and acceleration over time, with the figures in the title,
so a person can check a cycle by looking at it; :func:`plot_path` says where ``--out`` puts it.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from hev_sim.cycles.cycle import Cycle, CycleError
from hev_sim.units import KMH_PER_MPS

STANDSTILL_MPS = 0.1
"""Speed below which a sample counts as standstill, m/s."""
COLUMNS = (("name", "cycle", "{}"), ("duration_s", "duration s", "{:.0f}"),
           ("distance_km", "distance km", "{:.3f}"), ("top_kmh", "top km/h", "{:.2f}"),
           ("mean_kmh", "mean km/h", "{:.2f}"), ("max_accel_mps2", "max a m/s²", "{:.2f}"),
           ("max_decel_mps2", "max decel m/s²", "{:.2f}"), ("idle_pct", "idle %", "{:.1f}"))
"""(key, heading, format) of the summary table."""


def summary(c: Cycle) -> dict:
    """Figures of one cycle (units in the keys)."""
    v = c.trace_speed_mps
    return {"name": c.name, "duration_s": c.duration_s, "distance_km": c.distance_m / 1e3,
            "top_kmh": c.max_speed_mps * KMH_PER_MPS,
            "mean_kmh": c.distance_m / c.duration_s * KMH_PER_MPS,
            "max_accel_mps2": float(max(c.accel_mps2.max(), 0.0)),
            "max_decel_mps2": float(max(-c.accel_mps2.min(), 0.0)),
            "idle_pct": 100.0 * float(np.mean(v < STANDSTILL_MPS)), "dt_s": c.dt_s,
            "source": c.source}


def table(rows: list[dict]) -> str:
    """A fixed-width text table of :func:`summary` rows."""
    cells = [[h for _, h, _ in COLUMNS]] + [[f.format(r[k]) for k, _, f in COLUMNS] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(COLUMNS))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in
                       enumerate(zip(row, widths))) for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def png_name(name: str) -> str:
    """A file name for a cycle's plot (``file:US06`` → ``file_US06.png``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name) + ".png"


def plot_path(out: str | Path | None, name: str) -> Path:
    """Where ``cycles show --out OUT`` writes a cycle's plot, said before anything is drawn.

    None: ``<name>.png`` here; an existing folder: ``OUT/<name>.png`` inside it; a path without
    a suffix: ``OUT.png`` (matplotlib adds it anyway); else OUT, if matplotlib writes that format.

    Raises:
        CycleError: a suffix matplotlib cannot write.
    """
    if out is None:
        return Path(png_name(name))
    path = Path(out)
    if path.is_dir():
        return path / png_name(name)
    if not path.suffix:
        return path.with_suffix(".png")
    from matplotlib.backend_bases import FigureCanvasBase
    formats = FigureCanvasBase.get_supported_filetypes()
    if path.suffix.lower().lstrip(".") not in formats:
        raise CycleError(f"--out {path}: matplotlib cannot write {path.suffix!r} files; use "
                         f"one of {sorted('.' + f for f in formats)} (e.g. .png)")
    return path


def plot_cycle(c: Cycle, path: str | Path) -> Path:
    """Speed and acceleration of ``c`` over time, written as a PNG at ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    s = summary(c)
    t_min = c.trace_time_s / 60.0
    fig, (ax_v, ax_a) = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True,
                                     gridspec_kw={"height_ratios": [3, 1.3]})
    ax_v.plot(t_min, c.trace_speed_mps * KMH_PER_MPS, color="#1f4e79", lw=1.2)
    ax_v.fill_between(t_min, 0, c.trace_speed_mps * KMH_PER_MPS, color="#1f4e79", alpha=0.12)
    ax_v.axhline(s["mean_kmh"], color="#c55a11", lw=0.9, ls="--",
                 label=f"mean {s['mean_kmh']:.1f} km/h")
    ax_v.set_ylabel("speed [km/h]")
    ax_v.set_ylim(bottom=0)
    ax_v.legend(loc="upper left", frameon=False)
    ax_v.grid(alpha=0.3)
    ax_v.set_title(f"{c.name}: {s['duration_s']:.0f} s, {s['distance_km']:.2f} km, top "
                   f"{s['top_kmh']:.1f} km/h, idle {s['idle_pct']:.0f} %", loc="left")
    mid_min = c.time_s / 60.0 + 0.5 * c.dt_s / 60.0
    ax_a.plot(mid_min, c.accel_mps2, color="#548235", lw=0.8)
    ax_a.axhline(0, color="black", lw=0.5)
    ax_a.set_ylabel("accel. [m/s²]")
    ax_a.set_xlabel("time [min]")
    ax_a.grid(alpha=0.3)
    ax_a.set_xlim(0, t_min[-1])
    fig.text(0.995, 0.005, c.source[:140], ha="right", va="bottom", fontsize=7, color="gray")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
