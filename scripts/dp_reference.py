#!/usr/bin/env python3
"""Our DP optimum with the reference Prius maps next to the published DP (Lian et al. 2020).

    .venv/bin/python scripts/dp_reference.py [--reference DIR] [--soc-step 0.001]

Loads the paper code's maps from ``../shared/reference`` through the project's CSV map format
(``scripts/validate_reference.py: reference_params`` — nothing is copied into the project), solves
DP on NEDC, UDDS and FTP-75 (the project's traces and the reference repo's own traces), and prints
raw and SoC-corrected L/100 km beside the published values and the project's default maps.
Exits 0 after printing; prints a notice and exits 0 when the reference folder is absent (the
project runs without it).

Published DP (Lian et al., "Rule-interposing deep reinforcement learning based energy management
strategy for power-split hybrid electric vehicle", Energy 197, 2020): NEDC 3.47, UDDS 3.33,
FTP-75 3.45 L/100 km.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from hev_sim.control.baselines.dp.solver import DPConfig, solve
from hev_sim.control.evaluate import evaluate
from hev_sim.cycles.files import load_cycle_csv
from hev_sim.cycles.library import get_cycle
from hev_sim.model.powertrain import Powertrain

DEFAULT_REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"
"""../shared/reference relative to the repository."""
PUBLISHED_L_100KM = {"NEDC": 3.47, "UDDS": 3.33, "FTP75": 3.45}
"""Lian et al. 2020 DP fuel consumption for the same Prius model, L/100 km."""
REFERENCE_TRACES = {"NEDC": "Standard_NEDC.csv", "UDDS": "Standard_UDDS.csv", "FTP75": "FTP75-2.csv"}
"""The reference repo's own trace for each cycle (NEDC with 52 s extra idle, FTP-75 without soak)."""
SOC0 = 0.6
"""Initial and terminal SoC, – (the paper's SoC_ref)."""
GAP_NOTES = (
    "Reading the gap (hypotheses; Lian et al. do not publish their DP grid or terminal rule):",
    "- battery current: the reference model divides by 0.8 instead of 2R, so its SoC moves 3-10 %"
    " less per joule; that makes ITS fuel lower - it cannot explain ours being lower;",
    "- its battery/engine/MG1 limits are flags only and SoC is unbounded; ours are enforced"
    " (that too would favour the reference model);",
    "- grid: our DP's fuel keeps falling as the power step shrinks (it exploits the jump of MG"
    " electric power at zero MG torque that efficiency maps P_mech/eta create; docs/baselines.md)"
    " - a coarser DP finds less of it: compare --soc-step 0.01 --power-step-w 5000;",
    "- operating rules: our model switches the engine off whenever it brakes, has no start cost"
    " and lets DP pulse the engine second by second (pulse-and-glide); a DP that forbids frequent"
    " starts or keeps the engine idling burns more;",
    "- terminal SoC: ours is SoC_end = SoC_0 +- tol with SoC correction; theirs is not stated;",
    "- traces: the reference NEDC has 52 s of extra idle and its FTP-75 no soak (rows above).",
)
"""Printed after the table."""


def _run(cycle, pt, cfg, published: float) -> str:
    sol = solve(cycle, pt, SOC0, cfg)
    r = evaluate(sol.policy(), cycle, pt, SOC0, name="DP")
    gap = 100.0 * (r.fuel_l_per_100km_corrected - published) / published
    return (f"{r.fuel_l_per_100km:6.3f} raw {r.fuel_l_per_100km_corrected:6.3f} corr "
            f"({gap:+5.1f} % vs published; SoC_end {r.soc_final:.3f}, {sol.solve_time_s:4.1f} s)")


def main(argv: list[str] | None = None) -> int:
    """Print the comparison; 0 on success or when the reference data are absent."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE, help="reference folder")
    p.add_argument("--soc-step", type=float, default=DPConfig.soc_step, help="DP ΔSoC")
    p.add_argument("--power-step-w", type=float, default=DPConfig.power_step_w, help="DP ΔP, W")
    args = p.parse_args(argv)
    if not (args.reference / "maps").is_dir():
        print(f"reference data not found at {args.reference}; nothing to compare (skipped)")
        return 0
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from validate_reference import reference_params

    cfg = DPConfig(soc_step=args.soc_step, power_step_w=args.power_step_w)
    ours = Powertrain()
    with tempfile.TemporaryDirectory() as tmp:
        ref_pt = Powertrain(reference_params(args.reference, Path(tmp)))
        print(f"DP, SoC_0 = SoC_end = {SOC0}, grid dSoC {cfg.soc_step}, dP {cfg.power_step_w:.0f} W;"
              " L/100 km")
        for name, published in PUBLISHED_L_100KM.items():
            cycle = get_cycle(name)
            trace = load_cycle_csv(args.reference / "cycles" / REFERENCE_TRACES[name], name=name)
            print(f"{name:6s} published {published:.2f}")
            print(f"   reference maps, project trace  : {_run(cycle, ref_pt, cfg, published)}")
            print(f"   reference maps, reference trace: {_run(trace, ref_pt, cfg, published)}")
            print(f"   project maps,   project trace  : {_run(cycle, ours, cfg, published)}")
    print("\n".join(GAP_NOTES))
    return 0


if __name__ == "__main__":
    sys.exit(main())
