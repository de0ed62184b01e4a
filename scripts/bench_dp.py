#!/usr/bin/env python3
"""Benchmark the DP baseline: wall time per cycle at the default (or a given) grid.

    .venv/bin/python scripts/bench_dp.py                    # NEDC, ΔSoC 0.001, 1 kW
    .venv/bin/python scripts/bench_dp.py --cycles NEDC,UDDS,FTP75 --soc-step 0.002

Prints one line per cycle: grid size, backward+forward time, time per step, fuel (raw and
SoC-corrected L/100 km from the replay through the simulator), final SoC and feasibility.
Goal: NEDC at the default grid < 30 s on 2 cores.
"""
from __future__ import annotations

import argparse
import sys
import time

from hev_sim.control.baselines.dp.solver import DPConfig, solve
from hev_sim.control.evaluate import evaluate
from hev_sim.cycles.library import get_cycle
from hev_sim.model.powertrain import Powertrain

GOAL_NEDC_S = 30.0
"""Issue-3 goal for NEDC at the default grid, s."""


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns 0 (1 if a solution is infeasible)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cycles", default="NEDC", help="comma-separated cycle names")
    p.add_argument("--soc-step", type=float, default=DPConfig.soc_step, help="ΔSoC")
    p.add_argument("--power-step-w", type=float, default=DPConfig.power_step_w, help="W")
    p.add_argument("--soc0", type=float, default=0.6, help="initial SoC")
    args = p.parse_args(argv)
    pt = Powertrain()
    cfg = DPConfig(soc_step=args.soc_step, power_step_w=args.power_step_w)
    status = 0
    for name in args.cycles.split(","):
        cycle = get_cycle(name)
        t0 = time.perf_counter()
        sol = solve(cycle, pt, args.soc0, cfg)
        wall = time.perf_counter() - t0
        r = evaluate(sol.policy(), cycle, pt, args.soc0, name="DP")
        goal = f" (goal < {GOAL_NEDC_S:.0f} s)" if cycle.name == "NEDC" else ""
        print(f"{cycle.name:7s} steps {cycle.n_steps:5d}  grid {sol.n_soc} SoC x {sol.n_power} P  "
              f"solve {sol.solve_time_s:6.1f} s{goal}  ({1e3 * sol.solve_time_s / cycle.n_steps:.1f}"
              f" ms/step, wall incl. setup {wall:.1f} s)  fuel {r.fuel_l_per_100km:.3f} L/100km raw,"
              f" {r.fuel_l_per_100km_corrected:.3f} corrected  final SoC {r.soc_final:.4f}"
              f"  feasible {sol.feasible}")
        status |= int(not sol.feasible)
    return status


if __name__ == "__main__":
    sys.exit(main())
