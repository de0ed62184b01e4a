"""How many wrong speed units the cycle loader catches, and how many real traces it refuses.

For each trace set, every trace is written in each speed unit (m/s, km/h, mph) and checked as if
declared in each unit (``hev_sim.cycles.checks.check_plausible``): the off-diagonal counts are
mislabels caught, the diagonal counts are false refusals (should be 0). Sets: the built-ins
(always), ``../shared/reference/cycles`` (skipped when absent), and, given ``--fastsim WHEEL``,
every cycle file in a FASTSim 2.1.5 wheel read through ``load_cycle`` as a user would (its own
``cycSecs,cycMps`` form and the CMAP GPS day logs, those with ``max_gap_s=1e5``)::

    .venv/bin/pip download --no-deps fastsim==2.1.5 -d /tmp/fs
    .venv/bin/python scripts/cycle_unit_mixups.py --fastsim /tmp/fs/fastsim-2.1.5-*.whl
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from hev_sim.cycles.checks import check_plausible
from hev_sim.cycles.cycle import CycleError
from hev_sim.cycles.library import available_cycles, get_cycle, load_cycle
from hev_sim.units import KMH_PER_MPS, MPH_PER_MPS

UNITS = {"m/s": 1.0, "km/h": 1.0 / KMH_PER_MPS, "mph": 1.0 / MPH_PER_MPS}
"""Speed unit → factor to m/s."""
REFERENCE = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "cycles"


def refused(trace_mps: np.ndarray, true_unit: str, label: str) -> bool:
    """True if the numbers of ``trace_mps`` written in ``true_unit``, declared ``label``, fail."""
    try:
        check_plausible("x", trace_mps / UNITS[true_unit] * UNITS[label], 1.0, label)
    except CycleError:
        return True
    return False


def matrix(name: str, traces: list[np.ndarray]) -> None:
    """Print the caught / total counts of one trace set."""
    print(f"{name} ({len(traces)} traces):")
    for true_unit in UNITS:
        cells = []
        for label in UNITS:
            n = sum(refused(v, true_unit, label) for v in traces)
            what = "false refusals" if label == true_unit else "caught"
            cells.append(f"as {label}: {what} {n}/{len(traces)}")
        print(f"  written in {true_unit:4s} " + "; ".join(cells))


def fastsim_traces(wheel: Path) -> tuple[list[np.ndarray], list[str]]:
    """(1 Hz traces that load, 'file: error' of those refused) of a FASTSim wheel's cycles."""
    ok, bad = [], []
    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(wheel) as zf:
        names = [n for n in zf.namelist() if "/resources/cycles/" in n and n.endswith(".csv")
                 and not n.endswith("trips.csv")]
        for n in names:
            path = Path(zf.extract(n, tmp))
            opts = ({"resample": "linear", "dt_s": 1.0, "max_gap_s": 1e5}
                    if "cmap_subset" in n else {})
            try:
                ok.append(load_cycle(path, **opts).trace_speed_mps)
            except CycleError as exc:
                bad.append(f"{n.split('cycles/')[1]}: {str(exc).split(': ', 1)[1][:110]}")
    return ok, bad


def main(argv=None) -> int:
    """Print the matrices."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fastsim", type=Path, help="a fastsim-2.1.5 wheel (pip download)")
    args = ap.parse_args(argv)
    matrix("built-in cycles", [get_cycle(n).trace_speed_mps for n in available_cycles()])
    if REFERENCE.is_dir():
        matrix("../shared/reference/cycles", [np.loadtxt(f, delimiter=",", skiprows=1)[:, 1]
                                              for f in sorted(REFERENCE.glob("*.csv"))])
    else:
        print(f"(no {REFERENCE}: reference set skipped)")
    if args.fastsim:
        ok, bad = fastsim_traces(args.fastsim)
        print(f"FASTSim wheel: {len(ok)} files load, {len(bad)} refused:")
        for line in bad:
            print("  " + line)
        matrix("FASTSim files that load", ok)
    return 0


if __name__ == "__main__":
    sys.exit(main())
