"""Benchmark: read time and peak memory of a large cycle CSV through ``load_cycle``.

Writes a CSV of ``--rows`` samples at 100 Hz to a temporary folder, loads it in a fresh process
and prints rows/s and the peak RSS above the interpreter's (so the figure is the reader's)::

    .venv/bin/python scripts/bench_cycle_read.py --rows 1000000
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = """
import json, resource, sys, time
from hev_sim.cycles.library import load_cycle
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
c = load_cycle(sys.argv[1])
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"samples": c.trace_speed_mps.size, "wall_s": wall,
                  "peak_rss_mib": peak / 1024, "reader_rss_mib": (peak - base) / 1024}))
"""


def main(argv=None) -> int:
    """Write the file, load it in a child process, print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rows", type=int, default=1_000_000, help="samples in the CSV")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.csv"
        with path.open("w") as fh:
            fh.write("time_s,speed_mps\n")
            for k in range(args.rows):
                fh.write(f"{k / 100:.2f},{10 + 5 * math.sin(k / 2000):.4f}\n")
        size_mib = path.stat().st_size / 2**20
        out = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True,
                             text=True)
    if out.returncode:
        print(out.stderr, file=sys.stderr)
        return 1
    r = json.loads(out.stdout)
    print(f"{r['samples']} samples, {size_mib:.1f} MiB CSV: {r['wall_s']:.2f} s "
          f"({r['samples'] / r['wall_s']:.0f} rows/s), peak RSS {r['peak_rss_mib']:.0f} MiB "
          f"({r['reader_rss_mib']:.0f} MiB above the imports, "
          f"{r['reader_rss_mib'] * 2**20 / r['samples']:.0f} B/sample)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
