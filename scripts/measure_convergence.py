#!/usr/bin/env python3
"""Measure learning curves long enough to see convergence, to size the `converged` profile.

Trains, with the study's own code (grid, phases, trainer), in both noise-scale bases
(``StudyConfig.noise_basis``: ``variance`` = the paper's text, ``paper_code`` = its code):

* **source**: one run per noise family (Gaussian, OU, parameter noise, OU & PS mixture; the
  paper's selected values 0.06, 0.09, 0.03, 0.09 & 0.03) plus one noiseless run, on the study's
  source cycles for ``--source-episodes`` episodes each;
* **target**: transfers of those source runs' final checkpoints (all but the output layer) to
  NEDC, plus TFS, for ``--target-episodes`` episodes, over a cut of the exploration grid.

Every run resumes (kill and rerun the same command). ``--analyse`` only (re)writes the analysis:
``<out>/convergence.md`` (episodes to convergence by the study's stability criterion for several
windows, per run), ``<out>/curves.png``.

    .venv/bin/python scripts/measure_convergence.py --out runs/convergence
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from hev_ems_agent.study import grid, phases, runner
from hev_ems_agent.study.config import profile

BASES = ("variance", "paper_code")
SOURCE_KEEP = ("gaussian_v0.06", "ou_v0.09", "ps_v0.03", "mix_ou_v0.09_ps_v0.03", "no_noise")
"""Source runs measured (one per family: the paper's selected values)."""
INIT_SOURCE = {"Gaussian_AS": "gaussian_v0.06", "OU_AS": "ou_v0.09", "Gaussian_PS": "ps_v0.03",
               "APS": "mix_ou_v0.09_ps_v0.03"}
PAPER_CODE_PS = "ps_adaptive_v0.03"
"""paper_code basis: an extra source run with adaptive (Plappert) parameter noise at the code's
scale; it initialises the Gaussian_PS target runs of that basis (the code's in-place `legacy`
parameter noise is measured too)."""


def basis_config(basis: str, args, param_kind: str | None = None):
    """The study config of one basis (paper hyper-parameters, one level per family)."""
    kind = param_kind or ("legacy" if basis == "paper_code" else "adaptive")
    return profile("paper", noise_basis=basis, param_noise_kind=kind,
                   gaussian_variances=(0.06,), ou_variances=(0.09,), param_variances=(0.03,),
                   mix_ou_ps=(0.09, 0.03), source_episodes=args.source_episodes,
                   target_episodes=args.target_episodes, target_seeds=1, workers=args.workers,
                   threads=args.workers, progress=False, checkpoint_every=10)


def source_specs(args):
    """AgentSpecs of the source phase (both bases; the noiseless run once)."""
    specs = []
    for basis in BASES:
        cfg = basis_config(basis, args)
        for r in grid.source_runs(cfg):
            if r.name not in SOURCE_KEEP or (r.name == "no_noise" and basis != BASES[0]):
                continue
            name = r.name if r.name == "no_noise" else f"{basis}__{r.name}"
            specs.append(dataclasses.replace(r.spec(), name=name))
    adaptive = [r for r in grid.source_runs(basis_config("paper_code", args, "adaptive"))
                if r.name == "ps_v0.03"]
    specs += [dataclasses.replace(r.spec(), name=f"paper_code__{PAPER_CODE_PS}") for r in adaptive]
    return specs


def target_specs(args, src_dir: Path):
    """AgentSpecs of the target phase: inits × explorations per basis (TFS × none once)."""
    specs = []
    inits = [i for i in args.inits.split(",")]
    for basis in BASES:
        cfg = basis_config(basis, args, "adaptive")
        src_of = {**INIT_SOURCE, **({"Gaussian_PS": PAPER_CODE_PS} if basis == "paper_code" else {})}
        ckpts = {init: str(phases.final_checkpoint(src_dir, f"{basis}__{src}").resolve())
                 for init, src in src_of.items() if init in inits}
        for run in grid.target_runs(cfg):
            if run.init not in inits or run.exploration not in args.explorations.split(","):
                continue
            if run.init == "TFS" and run.exploration == "none" and basis != BASES[0]:
                continue
            spec = run.spec(ckpts)
            name = (run.name if (run.init == "TFS" and run.exploration == "none")
                    else f"{basis}__{run.name}")
            specs.append(dataclasses.replace(spec, name=name))
    return specs


def main(argv=None) -> int:
    """Train (resumably) and analyse."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="runs/convergence", help="output folder")
    ap.add_argument("--source-episodes", type=int, default=200)
    ap.add_argument("--target-episodes", type=int, default=150)
    ap.add_argument("--inits", default="TFS,Gaussian_AS,Gaussian_PS")
    ap.add_argument("--explorations", default="none,gaussian_as,ps")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--analyse", action="store_true", help="only write the analysis")
    args = ap.parse_args(argv)
    out = Path(args.out)
    cfg0 = basis_config(BASES[0], args)
    src_cfg, tgt_cfg = runner.trainer_configs(cfg0)
    if not args.analyse:
        phases.run_phase("source", src_cfg, source_specs(args), out / "source", print, args.workers)
        phases.run_phase("target", tgt_cfg, target_specs(args, out / "source"), out / "target",
                         print, args.workers)
    from hev_ems_agent.study.convergence_report import write_report
    write_report(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
