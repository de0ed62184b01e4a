#!/usr/bin/env python3
"""Publish a finished study's readable artefacts under ``docs/results/<name>/``.

Copies REPORT.md, ``tables/`` (Markdown + CSV), ``figures/`` (PNG), ``config.yaml`` and
``wall_time.json`` of ``<runs_dir>/<name>/`` — never checkpoints, replay state or bags (the
report's bag list is kept as text, marked as not published) — and writes a README.md with the
provenance a reader needs: the exact command(s), the commit the study ran on, the machine and the
wall time. Every write is atomic; an existing output folder is replaced only with ``--force``.

Usage::

    python scripts/publish_study.py runs/converged --out docs/results/converged-2026-12-17 \\
        --command "hev-ems study --profile converged" --commit 07a2122
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
from pathlib import Path

PUBLISHED_GLOBS = ("REPORT.md", "config.yaml", "wall_time.json", "tables/*.md", "tables/*.csv",
                   "figures/*.png")
"""What of a study folder is published (relative globs); everything else stays in runs/."""


def machine_summary() -> str:
    """CPU model, logical cores, memory and OS of this machine, one line."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kib = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kib / 2**20:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    return (f"{cpu}, {os.cpu_count()} logical cores{mem}; {platform.system()} "
            f"{platform.release()}; Python {platform.python_version()}")


def published_files(study: Path) -> list[Path]:
    """The study's files :data:`PUBLISHED_GLOBS` selects, sorted, relative to ``study``."""
    found = {p.relative_to(study) for g in PUBLISHED_GLOBS for p in study.glob(g) if p.is_file()}
    return sorted(found)


def readme_text(study: Path, commands: list[str], commit: str, machine: str,
                note: str) -> str:
    """The provenance README of a published study."""
    wall = ""
    wall_file = study / "wall_time.json"
    if wall_file.is_file():
        runs = json.loads(wall_file.read_text()).get("invocations_s", [])
        wall = (f"- **Wall time:** {sum(runs) / 3600:.2f} h over {len(runs)} invocation(s) "
                f"({', '.join(f'{s / 60:.0f} min' for s in runs)}).\n")
    cmd = "\n".join(commands)
    return (f"# Study `{study.name}`: published result\n\n"
            f"[REPORT.md](REPORT.md) is the study's own report, unedited; `tables/` and `figures/`"
            f" are the files it links. Checkpoints, replay state and MCAP bags stay in the run "
            f"folder (not published).\n\n"
            f"- **Command:**\n  ```bash\n  {cmd.replace(chr(10), chr(10) + '  ')}\n  ```\n"
            f"- **Commit:** `{commit}`\n- **Machine:** {machine}\n{wall}"
            + (f"\n{note.strip()}\n" if note.strip() else ""))


def publish(study: Path, out: Path, commands: list[str], commit: str, note: str = "",
            force: bool = False) -> list[Path]:
    """Copy the artefacts of ``study`` to ``out`` (atomically, via a sibling temp folder)."""
    if not (study / "REPORT.md").is_file():
        raise SystemExit(f"publish_study: {study} has no REPORT.md; finish the study first "
                         f"(rerun its command: it resumes)")
    if out.exists() and not force:
        raise SystemExit(f"publish_study: {out} exists; pass --force to replace it")
    tmp = out.with_name(f".{out.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    files = published_files(study)
    for rel in files:
        (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(study / rel, tmp / rel)
    (tmp / "README.md").write_text(readme_text(study, commands, commit, machine_summary(), note))
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study", type=Path, help="the study folder, <runs_dir>/<name>")
    ap.add_argument("--out", type=Path, required=True, help="docs/results/<name> to write")
    ap.add_argument("--command", action="append", required=True,
                    help="a command that ran the study (repeat for several invocations)")
    ap.add_argument("--commit", required=True, help="the commit the study ran on")
    ap.add_argument("--note", default="", help="Markdown appended to the README")
    ap.add_argument("--force", action="store_true", help="replace an existing --out folder")
    args = ap.parse_args(argv)
    files = publish(args.study, args.out, args.command, args.commit, args.note, args.force)
    print(f"published {len(files)} files of {args.study} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
