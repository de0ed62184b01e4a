"""The study pipeline, end to end and resumable: ``run_study(cfg)`` → ``<study>/REPORT.md``.

Layout of ``<runs_dir>/<name>/``::

    config.yaml / config.json   the resolved StudyConfig
    source/   target/           one BatchedTrainer run each (phase.json, timing.json, DONE.json,
                                <agent>/metrics.csv, <agent>/checkpoints/latest.pt, resume/)
    selection.json              the selected source run per initialisation, with the figures
    eval/evaluations.json       every fuel evaluation entry (target, source, generalisation)
    tables/*.csv|md  figures/*.png  bags/<run>/  REPORT.md

Killing it and rerunning continues: a finished phase is skipped (its DONE marker matches), an
unfinished one resumes exactly through the trainer; evaluation, tables, figures and the report
are cheap and deterministic and are simply recomputed.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from hev_sim import configtools
from hev_sim.configtools import atomic_write_text

from . import grid, phases, selection
from .config import INITIALISATIONS, StudyConfig, package_config_dir, profile


@dataclass(frozen=True)
class StudyPaths:
    """Folders of one study."""

    root: Path
    """<runs_dir>/<name>."""

    @property
    def source(self) -> Path:
        """Source-phase run folder."""
        return self.root / "source"

    @property
    def target(self) -> Path:
        """Target-phase run folder."""
        return self.root / "target"

    @property
    def tables(self) -> Path:
        """Tables folder."""
        return self.root / "tables"

    @property
    def figures(self) -> Path:
        """Figures folder."""
        return self.root / "figures"

    @property
    def bags(self) -> Path:
        """MCAP bags folder."""
        return self.root / "bags"

    @property
    def dp_cache(self) -> Path:
        """DP cache shared by every study under the same runs_dir."""
        return self.root.parent / "dp_cache"


def trainer_configs(cfg: StudyConfig):
    """(source TrainerConfig, target TrainerConfig) of the study."""
    from hev_ems_agent.config import DDPGConfig, TrainerConfig, target_domain_ddpg
    ddpg = DDPGConfig(learning_starts=cfg.learning_starts, buffer_size=cfg.buffer_size)
    common = dict(norm_cycles=tuple(cfg.source_cycles), soc_init=cfg.soc_init,
                  checkpoint_every=cfg.checkpoint_every, device=cfg.device, threads=cfg.threads,
                  progress=cfg.progress)
    src = TrainerConfig(ddpg=ddpg, episodes=cfg.source_episodes,
                        cycles=tuple(cfg.source_cycles), **common)
    tgt = TrainerConfig(ddpg=target_domain_ddpg(ddpg), episodes=cfg.target_episodes,
                        cycles=(cfg.target_cycle,), **common)
    return src, tgt


def _write_config(cfg: StudyConfig, paths: StudyPaths) -> None:
    paths.root.mkdir(parents=True, exist_ok=True)
    configtools.save_yaml(cfg, paths.root / "config.yaml")
    atomic_write_text(paths.root / "config.json", configtools.dumps_json(cfg))


def run_training(cfg: StudyConfig, paths: StudyPaths, log=print) -> dict:
    """Source phase → selection → target phase. Returns the training facts for the outputs."""
    src_cfg, tgt_cfg = trainer_configs(cfg)
    src_runs = grid.source_runs(cfg)
    t_src = phases.run_phase("source", src_cfg, [r.spec() for r in src_runs], paths.source, log,
                             cfg.workers)
    src_curves = {r.name: phases.learning_curve(paths.source, r.name) for r in src_runs}
    choices = selection.select_sources(src_runs, src_curves, cfg.selection_window,
                                       cfg.selection_converged_tol)
    atomic_write_text(paths.root / "selection.json",
                      json.dumps(selection.choices_to_json(choices), indent=1))
    for init, ch in choices.items():
        log(f"[selection] {init}: {ch.name}" + ("" if ch.converged else " (not converged)"))
    ckpts = {init: str(phases.final_checkpoint(paths.source, ch.name).resolve())
             for init, ch in choices.items()}
    tgt_runs = grid.target_runs(cfg)
    t_tgt = phases.run_phase("target", tgt_cfg, [r.spec(ckpts) for r in tgt_runs],
                             paths.target, log, cfg.workers)
    tgt_curves = {r.name: phases.learning_curve(paths.target, r.name) for r in tgt_runs}
    return {"src_runs": src_runs, "src_curves": src_curves, "choices": choices,
            "tgt_runs": tgt_runs, "tgt_curves": tgt_curves,
            "timings": {"source": t_src, "target": t_tgt}}


def cell_metrics(cfg: StudyConfig, tgt_runs, tgt_curves) -> dict:
    """(exploration, init) → {"JP", "AP", "TT", "AUC": per-seed arrays} from the target curves.

    AUC is Taylor & Stone's area ratio of a run against the TFS run of the same exploration and
    seed index (NaN for TFS itself, or when the baseline has no area above the common floor).
    """
    from hev_sim.configtools import ConfigError
    from .transfer_metrics import transfer_metrics
    tfs = {(r.exploration, r.seed_index): tgt_curves[r.name] for r in tgt_runs if r.init == "TFS"}
    cells: dict = {}
    for r in tgt_runs:
        base = tfs.get((r.exploration, r.seed_index)) if r.init != "TFS" else None
        try:
            m = transfer_metrics(tgt_curves[r.name], cfg, baseline=base)
        except ConfigError:             # degenerate baseline area: no ratio
            m = {**transfer_metrics(tgt_curves[r.name], cfg), "AUC": math.nan}
        d = cells.setdefault(r.cell, {"JP": [], "AP": [], "TT": [], "AUC": []})
        for key in d:
            d[key].append(m.get(key, math.nan))
    return {k: {m: np.asarray(v, dtype=float) for m, v in d.items()} for k, d in cells.items()}


#: Seconds per hour (the projection reports hours).
SECONDS_PER_HOUR = 3600.0


def phase_workload(cfg: StudyConfig) -> dict:
    """Agents, agent-steps and checkpoint windows of each training phase of ``cfg``.

    An episode on a cycle of n steps is n agent-steps (the trainer ends it after the last step).

    Returns:
        {"source" | "target" | "target_one_seed": {"agents", "agent_steps", "windows"}}, where
        ``target`` is every seed in one batch (cells × target_seeds agents), ``target_one_seed``
        the batch a 1-seed run trains (one agent per cell), and ``windows`` = checkpoint windows
        per agent = ceil(episodes / checkpoint_every) (the whole batch checkpoints at each).
    """
    from hev_sim.cycles import get_cycle
    src_runs = grid.source_runs(cfg)
    src_cycles = [r.cycles or cfg.source_cycles for r in src_runs]
    src_steps = sum(sum(get_cycle(cyc[e % len(cyc)]).n_steps for e in range(cfg.source_episodes))
                    for cyc in src_cycles)
    cells = sum(1 for r in grid.target_runs(cfg) if r.seed_index == 0)
    per_agent = cfg.target_episodes * get_cycle(cfg.target_cycle).n_steps
    src_windows = math.ceil(cfg.source_episodes / cfg.checkpoint_every)
    tgt_windows = math.ceil(cfg.target_episodes / cfg.checkpoint_every)
    return {"source": {"agents": len(src_runs), "agent_steps": src_steps, "windows": src_windows},
            "target": {"agents": cells * cfg.target_seeds,
                       "agent_steps": cells * cfg.target_seeds * per_agent, "windows": tgt_windows},
            "target_one_seed": {"agents": cells, "agent_steps": cells * per_agent,
                                "windows": tgt_windows}}


def _phase_hours(work: dict, timing: Mapping) -> float:
    """Hours of one phase: agent-steps at the measured rate plus its checkpoint windows."""
    ckpt_s = float(timing.get("checkpoint_s", 0.0))
    seconds = work["agent_steps"] / float(timing["agent_steps_per_s"]) + work["windows"] * ckpt_s
    return seconds / SECONDS_PER_HOUR


def projection(cfg_paper: StudyConfig, timings: Mapping) -> dict | None:
    """Projected agent-steps and hours of a profile (the paper's) at measured throughputs.

    Args:
        cfg_paper: the profile to project (the study passes ``profile("paper")``).
        timings: phase → {"agent_steps_per_s" (wall-clock rate), optional "agents" (the K it
            was measured at), optional "checkpoint_s" (seconds one checkpoint window of the
            whole batch takes, for rates measured without checkpoints; default 0)}. Phases:
            "source", "target" (required), "target_one_seed" (optional: the rate at one agent
            per cell, what a 1-seed run trains; defaults to "target"'s). The study's
            ``timing.json`` and ``scripts/bench_study.py`` both give this shape.

    Returns:
        None when a required rate is missing or not positive; else {"agent_steps", "hours"
        (the whole protocol, every seed), "hours_one_seed" (source + one target seed, trained as
        a 1-seed run), "hours_per_seed_amortized" (hours / target_seeds), "hours_per_seed"
        (alias of hours_one_seed), "target_seeds", "k_needed" and "k_measured" (phase → K, None
        where unknown), "rates" (phase → agent-steps/s used)}.
    """
    picked = {"source": timings.get("source"), "target": timings.get("target"),
              "target_one_seed": timings.get("target_one_seed") or timings.get("target")}
    rates = {p: float((t or {}).get("agent_steps_per_s", math.nan)) for p, t in picked.items()}
    if not all(math.isfinite(r) and r > 0 for r in rates.values()):
        return None
    work = phase_workload(cfg_paper)
    hours = {p: _phase_hours(work[p], picked[p]) for p in picked}
    total = hours["source"] + hours["target"]
    one_seed = hours["source"] + hours["target_one_seed"]
    return {"agent_steps": work["source"]["agent_steps"] + work["target"]["agent_steps"],
            "hours": total, "hours_one_seed": one_seed,
            "hours_per_seed_amortized": total / cfg_paper.target_seeds,
            "hours_per_seed": one_seed, "target_seeds": cfg_paper.target_seeds,
            "k_needed": {p: w["agents"] for p, w in work.items()},
            "k_measured": {p: (picked[p] or {}).get("agents") for p in picked},
            "rates": rates}


def _hours_text(hours: float) -> str:
    """Hours as text: one decimal from an hour up, else minutes."""
    return f"{hours:.1f} h" if hours >= 1.0 else f"{hours * 60.0:.1f} min"


def describe_projection(p: Mapping, name: str = "paper") -> str:
    """One sentence stating a :func:`projection`: both per-seed times and each rate's K."""
    def rate(phase: str) -> str:
        k_m, k_n = p["k_measured"].get(phase), p["k_needed"][phase]
        at = f"measured at K={k_m}" if k_m is not None else "measured at unknown K"
        flag = "" if k_m == k_n else f", runs at K={k_n}"
        return f"{phase} {p['rates'][phase]:.0f} agent-steps/s ({at}{flag})"
    seeds = p["target_seeds"]
    return (f"{name} profile projection: {p['agent_steps']:.3g} agent-steps ≈ "
            f"{_hours_text(p['hours'])} in all ({seeds} target seed(s)); one seed (source + 1 "
            f"target seed, a 1-seed run) {_hours_text(p['hours_one_seed'])}; per seed amortised "
            f"over the {seeds} seeds {_hours_text(p['hours_per_seed_amortized'])}. Rates: "
            + "; ".join(rate(ph) for ph in ("source", "target", "target_one_seed")) + ".")


def run_study(cfg: StudyConfig, log=print) -> Path:
    """Run (or resume) the whole study; returns the path of REPORT.md."""
    from .evaluation import check_cycles
    from .outputs import write_outputs
    check_cycles(cfg)  # every cycle file is read and checked before the first episode
    paths = StudyPaths(Path(cfg.runs_dir) / cfg.name)
    _write_config(cfg, paths)
    t0 = time.perf_counter()
    facts = run_training(cfg, paths, log)
    facts["cells"] = cell_metrics(cfg, facts["tgt_runs"], facts["tgt_curves"])
    facts["projection"] = projection(profile("paper"), facts["timings"])
    paper_values = Path(cfg.paper_values) if cfg.paper_values else \
        package_config_dir() / "study_paper_table3.yaml"
    facts["wall"] = _wall_times(paths)
    report = write_outputs(cfg, paths, facts, paper_values, log)
    wall = time.perf_counter() - t0
    _record_invocation(paths, wall)
    _print_summary(facts, wall, log)
    return report


def _wall_times(paths: StudyPaths) -> dict:
    """{previous_s, invocations}: wall time of the earlier completed invocations, and count."""
    prev = _read_invocations(paths)
    return {"previous_s": sum(prev), "invocations": len(prev) + 1}


def _read_invocations(paths: StudyPaths) -> list:
    try:
        return list(json.loads((paths.root / "wall_time.json").read_text())["invocations_s"])
    except (OSError, ValueError, KeyError):
        return []


def _record_invocation(paths: StudyPaths, wall_s: float) -> None:
    runs = _read_invocations(paths) + [wall_s]
    atomic_write_text(paths.root / "wall_time.json",
                      json.dumps({"invocations_s": runs, "total_s": sum(runs)}, indent=1))


def _print_summary(facts: dict, wall_s: float, log) -> None:
    log(f"[study] wall time of this invocation: {wall_s:.1f} s")
    for phase, t in facts["timings"].items():
        log(f"[study] {phase}: {t['agent_steps']} agent-steps, {t['wall_s']:.1f} s training, "
            f"{t['agent_steps_per_s']:.0f} agent-steps/s (K = {t['agents']} agents)")
    p = facts.get("projection")
    if p:
        log(f"[study] {describe_projection(p)}")


__all__ = ["run_study", "StudyPaths", "trainer_configs", "projection", "describe_projection",
           "phase_workload", "INITIALISATIONS"]
