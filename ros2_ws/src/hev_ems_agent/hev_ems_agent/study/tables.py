"""The study's tables: Table III (JP/AP/TT), the fuel tables and the generalisation table.

Every table is written twice, atomically: ``<stem>.csv`` (one row per entry, numbers only:
``mean``, ``ci95`` half-width, ``n`` per quantity, for machines) and ``<stem>.md`` (formatted
``mean ± ci95`` cells, for people). The paper's published Table III values come from a YAML
(``config/study_paper_table3.yaml``: the paper's figures, transcribed with their provenance, or
another file given by ``--paper-values``); a null or a missing file shows as ``n/a``. Table III
shows JP / AP / TT in every reward basis the runs logged (the project's and the paper code's,
``hev_sim.envs.reward``), labelled, so the paper-code column and the published one share units.
The fuel tables can carry the rule-based and ECMS figures of each row's cycle beside the DDPG
ones (``baselines`` of :func:`fuel_rows`).
"""
from __future__ import annotations

import csv
import dataclasses
import io
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from hev_sim import configtools
from hev_sim.configtools import ConfigError, atomic_write_text

from .config import EXPLORATIONS, INITIALISATIONS
from .grid import EXPLORATION_LABELS
from .stats import SeedStat, seed_stat

#: Table III quantities: key → (header, unit, digits).
TABLE3_METRICS = {"JP": ("JP", "mean reward/step", 4), "AP": ("AP", "mean reward/step", 4),
                  "TT": ("TT", "episodes", 3)}


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured markdown table (cells converted with str)."""
    out = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out) + "\n"


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write dict rows as CSV atomically (columns = keys of the first row)."""
    if not rows:
        raise ValueError(f"no rows to write to {path}")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0].keys()), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _csv_value(v) for k, v in row.items()})
    atomic_write_text(path, buf.getvalue())


def _csv_value(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return ""
    return v


def _stat_fields(prefix: str, st: SeedStat) -> dict[str, Any]:
    return {f"{prefix}_mean": st.mean, f"{prefix}_ci95": st.half_width, f"{prefix}_n": st.n}


def load_paper_values(path: str | Path | None) -> dict[tuple[str, str], dict[str, float | None]]:
    """Read the paper's published Table III values (null → None); missing file → all None.

    Raises:
        ConfigError: when the file names an unknown exploration, initialisation or metric.
    """
    out = {(e, i): {m: None for m in TABLE3_METRICS} for e in EXPLORATIONS for i in INITIALISATIONS}
    if path is None or not Path(path).is_file():
        return out
    data = configtools.read_yaml(path, what="paper values file")      # bounded, no aliases
    data = (data.get("values") if isinstance(data, dict) else data) or {}
    for expl, inits in _mapping(path, "values", data).items():
        if expl not in EXPLORATIONS:
            raise ConfigError(f"{path}: unknown exploration {expl!r}; use one of {EXPLORATIONS}")
        for init, metrics in _mapping(path, expl, inits or {}).items():
            if init not in INITIALISATIONS:
                raise ConfigError(f"{path}: unknown initialisation {init!r} under {expl}; "
                                  f"use one of {INITIALISATIONS}")
            for m, v in _mapping(path, f"{expl}/{init}", metrics or {}).items():
                if m not in TABLE3_METRICS:
                    raise ConfigError(f"{path}: unknown metric {m!r} under {expl}/{init}; "
                                      f"use one of {list(TABLE3_METRICS)}")
                if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
                    raise ConfigError(f"{path}: {expl}/{init}/{m} is {v!r}; give a number or null")
                out[(expl, init)][m] = None if v is None else float(v)
    return out


def _mapping(path, where: str, value):
    """``value`` if it is a mapping; else the ConfigError naming the file and the section."""
    if not isinstance(value, dict):
        raise ConfigError(f"{path}: {where} is {value!r:.60}, not a mapping; see "
                          "hev_ems_agent/config/study_paper_table3.yaml for the layout")
    return value


def _paper_cell(v: float | None) -> str:
    return "n/a" if v is None else f"{v:g}"


#: The training-free yardsticks shown beside every DDPG fuel figure (hev_sim.control.baselines).
BASELINE_POLICIES = ("rule", "ECMS")
#: Reward basis → its label in the tables (hev_sim.envs.reward.REWARD_BASES).
BASIS_LABELS = {"project": "project basis", "paper_code": "paper-code basis"}


def table3(cells_by_basis: Mapping[str, Mapping[tuple[str, str], Mapping[str, Sequence[float]]]],
           paper: Mapping[tuple[str, str], Mapping[str, float | None]],
           auc_basis: str | None = None) -> tuple[list, str]:
    """Build Table III: every reward basis of the runs, labelled, beside the published values.

    Args:
        cells_by_basis: basis (``project``, ``paper_code``) → (exploration, initialisation) →
            {"JP"|"AP"|"TT": per-seed values}, and optionally "AUC" (area ratio vs TFS, Taylor
            & Stone 2009; no paper value; shown for ``auc_basis``, default the first basis).
        paper: The published values (see :func:`load_paper_values`; the paper code's basis).

    Returns:
        (csv_rows, markdown); CSV columns ``<metric>_<basis>_{mean,ci95,n}``, ``<metric>_paper``,
        and ``AUC_{mean,ci95,n,na}`` (``na``: seeds without a ratio).
    """
    bases = list(cells_by_basis)
    auc_basis = auc_basis if auc_basis is not None else bases[0]
    metrics = cells_by_basis[auc_basis]
    rows, md_rows = [], []
    with_auc = any("AUC" in v for v in metrics.values())
    for expl in EXPLORATIONS:
        for init in INITIALISATIONS:
            if (expl, init) not in metrics:
                continue
            row: dict[str, Any] = {"exploration": expl, "initialisation": init}
            md = [EXPLORATION_LABELS[expl], init]
            for m, (_, _, digits) in TABLE3_METRICS.items():
                for b in bases:
                    st = seed_stat(cells_by_basis[b].get((expl, init), {}).get(m, []))
                    row.update(_stat_fields(f"{m}_{b}", st))
                    md.append(st.format(digits))
                pv = paper.get((expl, init), {}).get(m)
                row[f"{m}_paper"] = pv
                md.append(_paper_cell(pv))
            if with_auc:
                st = seed_stat(metrics[(expl, init)].get("AUC", [math.nan]))
                row.update(_stat_fields("AUC", st))
                row["AUC_na"] = 0 if init == "TFS" else st.n_missing
                md.append("—" if init == "TFS" else auc_cell(st))
            rows.append(row)
            md_rows.append(md)
    headers = ["target exploration", "initialisation"]
    for m, (head, unit, _) in TABLE3_METRICS.items():
        headers += [f"{head} {BASIS_LABELS.get(b, b)} ({unit})" for b in bases]
        headers.append(f"{head} paper (published)")
    if with_auc:
        headers.append(f"AUC ratio vs TFS ({BASIS_LABELS.get(auc_basis, auc_basis)})")
    return rows, markdown_table(headers, md_rows)


def auc_cell(st: SeedStat) -> str:
    """An AUC-ratio cell: mean ± CI of the seeds with a ratio, '(k n/a)' for the seeds without
    (their TFS baseline had too little area above the floor, ``transfer_metrics.auc_ratios``)."""
    if st.n == 0:
        return "n/a"
    text = dataclasses.replace(st, n_missing=0).format(3)
    return text + (f" ({st.n_missing} n/a)" if st.n_missing else "")


def tt_vs_tfs_table(rows_by_basis: Mapping[str, Sequence[Mapping[str, Any]]],
                    paper: Mapping[tuple[str, str], Mapping[str, float | None]]) -> tuple[list, str]:
    """TT of every transferred cell against TFS's, per basis, beside the paper's pair.

    Args:
        rows_by_basis: basis → ``conclusions.tt_vs_tfs`` rows (same cells in the same order).
        paper: The published values (:func:`load_paper_values`).

    Returns:
        (csv_rows, markdown); CSV ``TT_TFS_<basis>_*``, ``TT_<basis>_*``, ``verdict_<basis>``,
        ``TT_TFS_paper``, ``TT_paper``, ``verdict_paper``.
    """
    from .conclusions import tt_text
    bases = list(rows_by_basis)
    rows, md_rows = [], []
    for k, first in enumerate(rows_by_basis[bases[0]]):
        e, i = first["exploration"], first["initialisation"]
        row: dict[str, Any] = {"exploration": e, "initialisation": i}
        md = [EXPLORATION_LABELS[e], i]
        for b in bases:
            r = rows_by_basis[b][k]
            row.update(_stat_fields(f"TT_TFS_{b}", r["tfs"]))
            row.update(_stat_fields(f"TT_{b}", r["transfer"]))
            row[f"verdict_{b}"] = r["verdict"]
            md += [tt_text(r["tfs"]), tt_text(r["transfer"]), r["verdict"]]
        pt, pi = paper.get((e, "TFS"), {}).get("TT"), paper.get((e, i), {}).get("TT")
        verdict = "n/a" if pt is None or pi is None else ("below" if pi < pt else "not below")
        row.update({"TT_TFS_paper": pt, "TT_paper": pi, "verdict_paper": verdict})
        md += [_paper_cell(pt), _paper_cell(pi), verdict]
        rows.append(row)
        md_rows.append(md)
    headers = ["target exploration", "initialisation"]
    for b in bases:
        label = BASIS_LABELS.get(b, b)
        headers += [f"TFS TT {label}", f"TT {label}", f"below TFS? ({label})"]
    headers += ["TFS TT paper (published)", "TT paper (published)", "below TFS? (paper)"]
    return rows, markdown_table(headers, md_rows)


def fuel_rows(entries: Sequence[Mapping[str, Any]], group_keys: Sequence[str],
              baselines: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None
              ) -> tuple[list, str]:
    """Aggregate per-seed fuel evaluations into a table.

    Args:
        entries: One dict per evaluated policy × cycle with the ``group_keys`` plus
            ``fuel_l_per_100km_corrected`` (SoC-corrected L/100 km), ``soc_final`` and ``pct_of_dp``
            (DP fuel economy as a percentage: 100 · DP L/100 km / policy L/100 km).
        group_keys: Keys that identify a row (e.g. exploration, initialisation, cycle).
        baselines: Optional cycle → policy (``rule``, ``ECMS``) → fuel entry of that policy on
            the cycle; each row then also shows their % of DP and final SoC on the row's
            ``cycle`` (CSV ``<policy>_pct_of_dp``, ``<policy>_soc_final``).

    Returns:
        (csv_rows, markdown); rows keep the first-seen order of their groups.
    """
    groups: dict[tuple, list] = {}
    policies = [p for p in BASELINE_POLICIES if any(p in by for by in (baselines or {}).values())]
    for e in entries:
        groups.setdefault(tuple(e[k] for k in group_keys), []).append(e)
    quantities = (("fuel_l_per_100km_corrected", "L/100 km (SoC-corr.)", 4), ("soc_final", "final SoC", 3),
                  ("pct_of_dp", "% of DP", 3))
    rows, md_rows = [], []
    for key, items in groups.items():
        row: dict[str, Any] = dict(zip(group_keys, key))
        md = [str(k) for k in key]
        for q, _, digits in quantities:
            st = seed_stat([float(i[q]) for i in items])
            row.update(_stat_fields(q, st))
            md.append(st.format(digits))
        unmet = max(float(i.get("infeasible_share", 0.0)) for i in items)
        row["infeasible_share_max"] = unmet
        if unmet > 0:  # the fuel figure is for a slower drive than the cycle: say so loudly
            md[len(group_keys)] += f" (**demand unmet on {100 * unmet:.1f} % of steps!**)"
        dp, feasible = items[0].get("dp_l_per_100km"), items[0].get("dp_feasible", True)
        row["dp_l_per_100km"], row["dp_feasible"] = dp, feasible
        md.append("n/a" if dp is None else f"{dp:.4g}" + ("" if feasible else " (infeasible!)"))
        md += _baseline_cells(row, (baselines or {}).get(items[0].get("cycle"), {}), policies)
        rows.append(row)
        md_rows.append(md)
    headers = list(group_keys) + [h for _, h, _ in quantities] + ["DP L/100 km"]
    headers += [f"{p} % of DP (final SoC)" for p in policies]
    return rows, markdown_table(headers, md_rows)


def _baseline_cells(row: dict[str, Any], by_policy: Mapping[str, Mapping[str, Any]],
                    policies: Sequence[str]) -> list[str]:
    """Add ``<policy>_pct_of_dp`` / ``_soc_final`` to ``row``; the markdown cells, n/a if absent."""
    cells = []
    for p in policies:
        e = by_policy.get(p)
        pct, soc = (e["pct_of_dp"], e["soc_final"]) if e else (math.nan, math.nan)
        row[f"{p}_pct_of_dp"], row[f"{p}_soc_final"] = pct, soc
        cells.append(f"{pct:.4g} ({soc:.3f})" if e else "n/a")
    return cells


def write_table(out_dir: Path, stem: str, rows: list, markdown: str, title: str,
                note: str = "") -> Path:
    """Write ``<stem>.csv`` and ``<stem>.md`` (with a title and note); returns the .md path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    write_csv(out_dir / f"{stem}.csv", rows)
    text = f"### {title}\n\n" + (f"{note}\n\n" if note else "") + markdown
    atomic_write_text(out_dir / f"{stem}.md", text)
    return out_dir / f"{stem}.md"
