#!/usr/bin/env python3
"""Convert a matrix stored in a MATLAB ``.mat`` file (e.g. the paper code's ``Eng_bsfc_map.mat``,
``Mot_eta_quarter.mat``) into the project's CSV matrix map format (docs/model.md).

A ``.mat`` matrix carries no axes, so they are given on the command line as ``start:step:stop``
(inclusive, MATLAB style)::

    python scripts/import_mat_maps.py Eng_bsfc_map.mat --key Eng_bsfc_map \\
        --speed-rpm 0:125:4500 --torque-nm 0:5.5:121 --out my_bsfc.csv

Load the result with ``engine.fuel_map_csv`` (and ``engine.fuel_map_quantity: bsfc_g_kwh``) or
``mg1/mg2.eff_map_csv``. The output is re-read through :func:`hev_sim.model.map_csv.load_matrix_csv` before
the script reports success, so a file it writes always loads.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hev_sim.configtools import atomic_write_text
from hev_sim.model.map_csv import MapError, load_matrix_csv


def parse_range(text: str, name: str) -> np.ndarray:
    """MATLAB ``start:step:stop`` (inclusive) → array; a comma list is accepted as is."""
    try:
        if ":" in text:
            start, step, stop = (float(x) for x in text.split(":"))
            if step <= 0:
                raise ValueError
            n = int(round((stop - start) / step)) + 1
            return start + step * np.arange(n)
        return np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise MapError(f"--{name}: {text!r} is not start:step:stop (step > 0) or a comma list") from None


def convert(mat_path: Path, key: str, speed: np.ndarray, torque: np.ndarray, out: Path,
            speed_unit: str = "rpm", comment: str = "") -> Path:
    """Write ``mat[key]`` (shape len(speed) × len(torque)) as a CSV matrix map; returns ``out``."""
    from scipy.io import loadmat

    data = loadmat(str(mat_path))
    if key not in data:
        keys = sorted(k for k in data if not k.startswith("__"))
        raise MapError(f"{mat_path}: no variable {key!r}; variables present: {keys}")
    z = np.asarray(data[key], dtype=float)
    if z.shape == (torque.size, speed.size):
        z = z.T                                     # stored torque × speed: transpose
    if z.shape != (speed.size, torque.size):
        raise MapError(f"{mat_path}:{key} has shape {z.shape}; the axes give "
                       f"({speed.size} speeds, {torque.size} torques) — check the ranges")
    lines = [f"# {comment or f'imported from {mat_path.name}:{key}'}",
             f"speed_{speed_unit}\\torque_nm," + ",".join(repr(float(t)) for t in torque)]
    lines += [repr(float(s)) + "," + ",".join(repr(float(v)) for v in row) for s, row in zip(speed, z)]
    atomic_write_text(out, "\n".join(lines) + "\n")
    load_matrix_csv(out)                            # proves the file loads
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mat", type=Path, help=".mat file")
    ap.add_argument("--key", required=True, help="variable name in the .mat file")
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--speed-rpm", help="row axis in rpm, start:step:stop")
    group.add_argument("--speed-rad-s", help="row axis in rad/s, start:step:stop")
    ap.add_argument("--torque-nm", required=True, help="column axis in Nm, start:step:stop")
    ap.add_argument("--out", type=Path, required=True, help="CSV file to write")
    args = ap.parse_args(argv)
    unit = "rpm" if args.speed_rpm else "rad_s"
    try:
        speed = parse_range(args.speed_rpm or args.speed_rad_s, "speed")
        out = convert(args.mat, args.key, speed, parse_range(args.torque_nm, "torque-nm"), args.out, unit)
    except (MapError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
