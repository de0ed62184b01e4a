"""``hev-baselines``: DP, adaptive ECMS and rule-based EMS on standard cycles → table + figures.

Example::

    hev-baselines --cycles NEDC,UDDS --out-dir runs/baselines
    hev-baselines --config my_baselines.yaml --dp.soc-step 0.002

Writes ``<out_dir>/baselines.csv``, ``baselines.md``, ``<cycle>.png`` per cycle and the resolved
config ``baselines_config.yaml``; DP solutions are cached under ``cache_dir``.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from hev_sim import configtools
from hev_sim.control import clichecks
from hev_sim.control.baselines import report
from hev_sim.control.baselines.dp.cache import solve_cached
from hev_sim.control.baselines.dp.solver import DPConfig, solve
from hev_sim.control.baselines.ecms import EcmsConfig, EcmsPolicy
from hev_sim.control.baselines.report import to_markdown
from hev_sim.control.baselines.rule import RuleBasedPolicy, RuleConfig
from hev_sim.control.evaluate import evaluate, infeasible_warning
from hev_sim.cycles.library import check_unique_names, get_cycle
from hev_sim.model import accounting
from hev_sim.model.powertrain import Powertrain

DEFAULT_CYCLES = ("NEDC", "UDDS", "FTP75", "HWFET", "US06", "WLTC3b")
"""The issue-3 table's cycles."""


@dataclass(frozen=True)
class BaselinesConfig:
    """What ``hev-baselines`` runs and where it writes."""

    cycles: tuple = DEFAULT_CYCLES
    """Cycle names or cycle file paths (hev_sim.cycles.library.get_cycle), comma-separated on the CLI."""
    soc0: float = field(default=0.6, metadata={"range": (0.0, 1.0)})
    """Initial SoC of every run (DP's terminal target too)."""
    out_dir: str = "runs/baselines"
    """Folder for the CSV, markdown table, figures and the resolved config."""
    cache_dir: str = "runs/dp_cache"
    """Folder of cached DP solutions ('' disables the cache)."""
    plots: bool = True
    """Write one PNG per cycle."""
    same_soc_dp: bool = True
    """Also solve DP to each policy's final SoC for the like-for-like % column (2 more solves)."""
    dp: DPConfig = DPConfig()
    """Dynamic-programming grid and cost."""
    ecms: EcmsConfig = EcmsConfig()
    """Adaptive-ECMS parameters."""
    rule: RuleConfig = RuleConfig()
    """Rule-based thresholds."""


def _solve(cfg: BaselinesConfig, cycle, vehicle, soc_end=None):
    if cfg.cache_dir:
        return solve_cached(cycle, vehicle, cfg.soc0, cfg.dp, cache_dir=cfg.cache_dir,
                            soc_end=soc_end)
    return solve(cycle, vehicle, cfg.soc0, cfg.dp, soc_end=soc_end)


def _same_soc_fuel(cfg: BaselinesConfig, cycle, vehicle, by_policy: dict) -> dict[str, float]:
    """DP fuel (g) at each non-DP policy's final SoC, DP's own terminal miss corrected."""
    out = {}
    for name, r in by_policy.items():
        if name == "DP":
            continue
        sol = _solve(cfg, cycle, vehicle, soc_end=r.soc_final)
        out[name] = float(accounting.soc_corrected_fuel_g(sol.fuel_g, r.soc_final, sol.soc[-1],
                                                          vehicle.params.battery))
    return out


def run(cfg: BaselinesConfig, vehicle=None, log=print) -> tuple[list[dict], dict]:
    """Evaluate the three baselines on every cycle; write tables/figures; return (rows, results)."""
    vehicle = vehicle or Powertrain()
    out = Path(cfg.out_dir)
    results, same, dp_times = {}, {}, {}
    for name in cfg.cycles:
        cycle = get_cycle(name)
        t0 = time.perf_counter()
        sol = _solve(cfg, cycle, vehicle)
        dp_times[cycle.name] = sol.solve_time_s
        if not sol.feasible:
            log(f"warning: DP on {cycle.name} did not meet the terminal SoC constraint "
                f"(final SoC {sol.soc[-1]:.4f}, target {cfg.soc0} ± {cfg.dp.terminal_tol})")
        by_policy = {
            "DP": evaluate(sol.policy(), cycle, vehicle, cfg.soc0, name="DP"),
            "ECMS": evaluate(EcmsPolicy(vehicle, cfg.ecms, cycle.dt_s), cycle, vehicle, cfg.soc0,
                             name="ECMS"),
            "rule": evaluate(RuleBasedPolicy(vehicle, cfg.rule, cycle.dt_s), cycle, vehicle,
                             cfg.soc0, name="rule"),
        }
        results[cycle.name] = by_policy
        for pol, res in by_policy.items():
            warning = infeasible_warning(res, f"{cycle.name} ({pol})")
            if warning:
                log(warning)
        if cfg.same_soc_dp:
            same[cycle.name] = _same_soc_fuel(cfg, cycle, vehicle, by_policy)
        log(f"{cycle.name}: DP solve {sol.solve_time_s:.1f} s, total {time.perf_counter() - t0:.1f} s")
        if cfg.plots:
            report.plot_cycle(cycle.name, by_policy, out / f"{cycle.name}.png")
    rows = report.table_rows(results, same)
    extra = {"DP solve time per cycle (s)": ", ".join(f"{k} {v:.1f}" for k, v in dp_times.items()),
             "DP grid": f"ΔSoC {cfg.dp.soc_step}, engine power step {cfg.dp.power_step_w:.0f} W, "
                        f"terminal tolerance ±{cfg.dp.terminal_tol}, cost {cfg.dp.cost}"}
    report.write_tables(rows, out, extra)
    configtools.save_yaml(cfg, out / "baselines_config.yaml")
    return rows, results


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser: ``--config`` YAML plus one flag per config field."""
    p = argparse.ArgumentParser(prog="hev-baselines", description=__doc__.split("\n")[0])
    p.add_argument("--config", default=None, help="YAML file with BaselinesConfig fields")
    configtools.add_arguments(p, BaselinesConfig)
    return p


def _check_cycles(names) -> None:
    """Resolve every cycle name before the first DP solve (raises CycleError naming the bad one)."""
    if not names:
        raise configtools.ConfigError("--cycles is empty; give comma-separated cycle names")
    blank = [i + 1 for i, name in enumerate(names) if not str(name).strip()]
    if blank:
        raise configtools.ConfigError(f"--cycles {','.join(map(str, names))!r} has an empty "
                                      f"entry (item {blank[0]}); give comma-separated cycle "
                                      "names or files without empty items")
    for name in names:
        get_cycle(name)


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the process exit status."""
    args = build_parser().parse_args(argv)
    try:
        base = configtools.load_yaml(BaselinesConfig, args.config) if args.config else None
        cfg = configtools.from_namespace(BaselinesConfig, args, base=base)
        _check_cycles(cfg.cycles)
        check_unique_names((n, get_cycle(n)) for n in cfg.cycles)   # results keyed by name
        clichecks.writable_dir(cfg.out_dir, "--out-dir")
        if cfg.cache_dir:
            clichecks.writable_dir(cfg.cache_dir, "--cache-dir")
    except (configtools.ConfigError, ValueError) as exc:     # CycleError is a ValueError
        print(f"hev-baselines: error: {exc}", file=sys.stderr)
        return 2
    try:
        rows, _ = run(cfg)
    except OSError as exc:                                   # e.g. the disk filled up
        print(f"hev-baselines: error: {clichecks.describe_os_error(exc)}", file=sys.stderr)
        return 2
    print(to_markdown(rows))
    print(f"written to {cfg.out_dir}/ (baselines.csv, baselines.md, <cycle>.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
