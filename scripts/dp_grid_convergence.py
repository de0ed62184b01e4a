#!/usr/bin/env python3
"""DP grid convergence: halve ΔSoC and the engine power step; fuel must change by < 0.5 %.

    .venv/bin/python scripts/dp_grid_convergence.py               # NEDC, 0.001/1 kW vs 0.0005/500 W
    .venv/bin/python scripts/dp_grid_convergence.py --cycles UDDS --soc-step 0.002

Compares SoC-corrected fuel of the replayed DP solutions (both through the same simulator).
Exit status 1 if any cycle changes by 0.5 % or more (the grid-convergence criterion).
"""
from __future__ import annotations

import argparse
import sys

from hev_sim.control.baselines.dp.solver import DPConfig, solve
from hev_sim.control.evaluate import evaluate
from hev_sim.cycles.library import get_cycle
from hev_sim.model.powertrain import Powertrain

TOLERANCE_PCT = 0.5
"""Largest acceptable fuel change when the grid is halved, %."""


def corrected_fuel(cycle, pt, soc0: float, cfg: DPConfig) -> tuple[float, float, float]:
    """(SoC-corrected L/100 km, raw L/100 km, solve time s) of the DP solution on ``cfg``'s grid."""
    sol = solve(cycle, pt, soc0, cfg)
    r = evaluate(sol.policy(), cycle, pt, soc0, name="DP")
    return r.fuel_l_per_100km_corrected, r.fuel_l_per_100km, sol.solve_time_s


def main(argv: list[str] | None = None) -> int:
    """Print the convergence table; returns 0 when every cycle converged."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cycles", default="NEDC", help="comma-separated cycle names")
    p.add_argument("--soc-step", type=float, default=DPConfig.soc_step, help="coarse ΔSoC")
    p.add_argument("--power-step-w", type=float, default=DPConfig.power_step_w, help="coarse W")
    p.add_argument("--soc0", type=float, default=0.6, help="initial SoC")
    args = p.parse_args(argv)
    pt, worst = Powertrain(), 0.0
    coarse = DPConfig(soc_step=args.soc_step, power_step_w=args.power_step_w)
    fine = DPConfig(soc_step=args.soc_step / 2, power_step_w=args.power_step_w / 2)
    print(f"grid A: ΔSoC {coarse.soc_step}, ΔP {coarse.power_step_w:.0f} W;  "
          f"grid B: ΔSoC {fine.soc_step}, ΔP {fine.power_step_w:.0f} W")
    for name in args.cycles.split(","):
        cycle = get_cycle(name)
        fa, ra, ta = corrected_fuel(cycle, pt, args.soc0, coarse)
        fb, rb, tb = corrected_fuel(cycle, pt, args.soc0, fine)
        change = 100.0 * (fa - fb) / fb
        worst = max(worst, abs(change))
        print(f"{cycle.name:7s} A {fa:.4f} L/100km corr. ({ra:.4f} raw, {ta:.1f} s)  "
              f"B {fb:.4f} ({rb:.4f} raw, {tb:.1f} s)  change {change:+.3f} %")
    ok = worst < TOLERANCE_PCT
    print(f"largest change {worst:.3f} % -> {'converged' if ok else 'NOT converged'} "
          f"(criterion < {TOLERANCE_PCT} %)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
