#!/usr/bin/env python3
"""Check the Prius model against the paper code's reference numbers (../shared/reference).

1. Loads the reference maps through the project's CSV map format (an adapter rewrites the
   reference files' column names into that format in a temporary folder — nothing is copied into
   the project) and compares single steps with ``reference_model_steps.csv``: engine fuel rate and
   MG1/MG2 electrical power, on the rows where the reference model's documented defects do not bite
   (no limit acts in either model; MG1 not generating, since the reference reads the generating
   half of its MG1 map from the wrong column). It also re-runs every row with that MG1 defect
   emulated, which checks the rest of the chain on the generating rows too. The reference model
   computes machine power as P/η (motoring) and P·η (generating) from its efficiency maps, so
   this comparison runs the machines with ``map_mode="efficiency"`` (the legacy formulation); the
   agreement of the project's own formulation (loss map, continuous through T = 0) is printed too.
2. Prints the project's default-map fuel vs the reference maps' for one simple charge-sustaining
   rule on NEDC and UDDS (goal ±10 %).
3. Prints the rule's SoC-corrected L/100 km on UDDS and HWFET next to EPA's unadjusted 2022 Prius
   test values (FTP 78.0 mpg, HWFE 71.2 mpg).

Usage: ``python scripts/validate_reference.py [--reference DIR]``. Exits 2 if the folder is absent.
"""
from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from pathlib import Path

import numpy as np

from hev_sim import configtools
from hev_sim.cycles.library import get_cycle
from hev_sim.model.accounting import soc_corrected_l_per_100km
from hev_sim.model.params import prius
from hev_sim.model.powertrain import Powertrain

DEFAULT_REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"
"""../shared/reference relative to the repository."""
TOLERANCE = 0.01
"""Relative agreement asked of single steps (1 %)."""
ABS_FLOOR_W = 1.0
"""Powers below this magnitude (W) are compared absolutely (0 vs 1e-13 is agreement)."""
EPA_MPG = {"UDDS": 78.0, "HWFET": 71.2}
"""EPA unadjusted 2022 Prius test values: FTP (city, UDDS-based) and HWFE, mpg (fueleconomy.gov)."""
L_PER_100KM_MPG = 235.214583
"""L/100 km = this / mpg (US gallon 3.785411784 L, mile 1.609344 km)."""
SOC_START = 0.6
"""Initial (and target) SoC of the rule runs, –."""
RULE_SOC_GAIN_W = 60e3
"""Charge-sustaining rule: engine power added per unit SoC below SOC_START, W."""
RULE_ON_W = 6e3
"""Charge-sustaining rule: commands below this run electric only, W."""


def _write_table(path: Path, header: list[str], rows) -> str:
    configtools.atomic_write_text(path, ",".join(header) + "\n" + "\n".join(
        ",".join(repr(float(x)) for x in r) for r in rows) + "\n")
    return str(path)


def _read(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(ln for ln in path.read_text().splitlines() if not ln.startswith("#")))


def _mg1_as_coded(ref: Path, out: Path) -> str:
    """The reference's full MG1 map as its code builds it (negative-torque half not mirrored)."""
    rows = [r for r in csv.reader(ln for ln in (ref / "maps/mg_generator_eta_quarter.csv").read_text()
                                  .splitlines() if not ln.startswith("#"))]
    torque = np.array([float(x) for x in rows[0][1:]])
    speed = np.array([float(r[0]) for r in rows[1:]])
    q = np.array([[float(x) for x in r[1:]] for r in rows[1:]])
    full = np.concatenate((q[:, 1:], q), axis=1)                    # the reference's concatenate
    full = np.concatenate((np.flipud(full[1:]), full), axis=0)      # speed mirrored with flipud
    t_full = np.concatenate((-torque[:0:-1], torque))
    s_full = np.concatenate((-speed[:0:-1], speed))
    lines = ["speed_rpm\\torque_nm," + ",".join(repr(float(t)) for t in t_full)]
    lines += [repr(float(s)) + "," + ",".join(repr(float(v)) for v in row) for s, row in zip(s_full, full)]
    configtools.atomic_write_text(out / "mg1_as_coded.csv", "\n".join(lines) + "\n")
    return str(out / "mg1_as_coded.csv")


def reference_params(ref: Path, out: Path, mg1_as_coded: bool = False, map_mode: str = "loss"):
    """PriusParams using the reference maps, via the project's CSV format (files written to out).

    ``map_mode``: the machines' electrical-power formulation (``loss`` — the project's — or the
    reference model's own ``efficiency``, P/η; see hev_sim.model.motor_generator).
    """
    m = ref / "maps"
    eng_t = _write_table(out / "eng_tmax.csv", ["speed_rad_s", "torque_max_nm"],
                         [(r["speed_radps"], r["tmax_Nm"]) for r in _read(m / "engine_max_torque_poly.csv")])
    line = _write_table(out / "eng_line.csv", ["power_w", "speed_rad_s"],
                        [(r["power_W"], r["speed_radps"]) for r in _read(m / "engine_optimal_curve.csv")])
    mot_t = _write_table(out / "mg2_tmax.csv", ["speed_rad_s", "torque_max_nm"],
                         [(r["speed_radps"], r["tmax_Nm"]) for r in _read(m / "mg_traction_motor_max_torque.csv")])
    gen_t = _write_table(out / "mg1_tmax.csv", ["speed_rad_s", "torque_max_nm"],
                         [(r["speed_radps"], r["tmax_Nm"]) for r in _read(m / "mg_generator_max_torque.csv")])
    mg1_eff = _mg1_as_coded(ref, out) if mg1_as_coded else str(m / "mg_generator_eta_quarter.csv")
    return prius(**{
        "engine.fuel_map_csv": str(m / "engine_fuel_rate_g_per_s.csv"), "engine.torque_max_csv": eng_t,
        "engine.optimal_line_csv": line, "mg2.eff_map_csv": str(m / "mg_traction_motor_eta_quarter.csv"),
        "mg2.torque_max_csv": mot_t, "mg1.eff_map_csv": mg1_eff, "mg1.torque_max_csv": gen_t,
        "battery.table_csv": str(m / "battery_voc_rint.csv"),
        "mg1.map_mode": map_mode, "mg2.map_mode": map_mode})


def _rel_err(mine, theirs):
    mine, theirs = np.asarray(mine, float), np.asarray(theirs, float)
    scale = np.maximum(np.abs(theirs), ABS_FLOOR_W * 1e-3)
    return np.where(np.abs(theirs) < ABS_FLOOR_W * 1e-3, np.abs(mine - theirs), np.abs(mine - theirs) / scale)


def compare_steps(ref: Path, out: Path, map_mode: str = "efficiency") -> dict[str, tuple[int, int, float]]:
    """Single-step agreement: name → (rows within tolerance, rows compared, worst relative error)."""
    rows = _read(ref / "reference_model_steps.csv")
    col = lambda k: np.array([float(r[k]) for r in rows])
    v, a, cmd, soc = col("v_mps"), col("a_mps2"), col("eng_pwr_cmd_W"), col("soc")
    pt = Powertrain(reference_params(ref, out, map_mode=map_mode))
    r = pt.step(v, a, cmd, soc)
    clean = (r.limit_flags == 0) & (col("out_inf_batt") == 0) & (col("out_inf_batt_one") == 0)
    gen_ok = clean & (r.torque_mg1_nm >= 0)
    checks = {"fuel_rate_g_s": (r.fuel_rate_g_s, col("cost_fuel_g_per_s"), clean),
              "power_mg2_elec_w": (r.power_mg2_elec_w, col("out_Mot_pwr"), clean),
              "power_mg1_elec_w": (r.power_mg1_elec_w, col("out_Gen_pwr"), gen_ok)}
    coded = Powertrain(reference_params(ref, out, mg1_as_coded=True, map_mode=map_mode)).step(v, a, cmd, soc)
    checks["power_mg1_elec_w (MG1 defect emulated)"] = (coded.power_mg1_elec_w, col("out_Gen_pwr"), clean)
    result = {}
    for name, (mine, theirs, mask) in checks.items():
        err = _rel_err(mine[mask], theirs[mask])
        result[name] = (int(np.sum(err <= TOLERANCE)), int(mask.sum()), float(err.max(initial=0.0)))
    return result


def rule_command(power_wheel_w, soc, power_max_w):
    """A simple charge-sustaining rule: wheel power plus a SoC-error term; electric at low load."""
    cmd = power_wheel_w + RULE_SOC_GAIN_W * (SOC_START - soc)
    return np.where(cmd < RULE_ON_W, 0.0, np.clip(cmd, 0.0, power_max_w))


def rule_run(pt: Powertrain, cycle) -> tuple[float, float]:
    """(fuel g, final SoC) of :func:`rule_command` over a cycle."""
    soc, fuel = SOC_START, 0.0
    for v, acc in zip(cycle.speed_mps, cycle.accel_mps2):
        demand = pt.step(v, acc, 0.0, soc, cycle.dt_s).power_wheel_w
        r = pt.step(v, acc, rule_command(demand, soc, pt.params.engine.power_max_w), soc, cycle.dt_s)
        fuel += float(r.fuel_g)
        soc = float(r.soc_next)
    return fuel, soc


def corrected_l_per_100km(pt, cycle) -> float:
    """SoC-corrected L/100 km of the rule on a cycle (hev_sim.model.accounting)."""
    fuel, soc = rule_run(pt, cycle)
    return float(soc_corrected_l_per_100km(fuel, SOC_START, soc, cycle.distance_m, pt.params.battery))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE, help="reference folder")
    args = ap.parse_args(argv)
    if not (args.reference / "reference_model_steps.csv").exists():
        print(f"reference folder {args.reference} not found; nothing to validate", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for mode in ("efficiency", "loss"):
            print(f"single steps vs reference_model_steps.csv (tolerance {TOLERANCE:.0%}), "
                  f"machines map_mode={mode}{' (as the reference model)' if mode == 'efficiency' else ''}:")
            for name, (ok, n, worst) in compare_steps(args.reference, out, mode).items():
                print(f"  {name:42s} {ok:4d}/{n:<4d} within, worst {worst:.2e}")
        default, refmaps = Powertrain(), Powertrain(reference_params(args.reference, out))
        print("rule fuel, SoC-corrected L/100 km: default maps vs reference maps")
        for name in ("NEDC", "UDDS"):
            c = get_cycle(name)
            mine, theirs = corrected_l_per_100km(default, c), corrected_l_per_100km(refmaps, c)
            print(f"  {name:6s} default {mine:6.3f}  reference maps {theirs:6.3f}  "
                  f"difference {100 * (mine / theirs - 1):+6.1f} %  (goal ±10 %)")
        print("rule vs EPA unadjusted 2022 Prius (for the record):")
        for name, mpg in EPA_MPG.items():
            mine = corrected_l_per_100km(default, get_cycle(name))
            print(f"  {name:6s} model {mine:6.3f} L/100 km   EPA {L_PER_100KM_MPG / mpg:6.3f} L/100 km ({mpg} mpg)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
