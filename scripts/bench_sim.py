#!/usr/bin/env python3
"""Benchmark ``Powertrain.step``: vehicle-steps per second for N vehicles stepped at once.

Inputs are realistic: speed/acceleration pairs drawn from the UDDS and US06 cycles, engine commands
uniform in [0, P_max] (an exploring agent), SoC uniform in [0.35, 0.75]. Each N is timed as the best
of several repeats (less sensitive to other load on the machine). Goals: ≥ 1 M
vehicle-steps/s at N = 1024 and ≥ 20 k steps/s for one vehicle.

Usage: ``python scripts/bench_sim.py [--sizes 1,64,1024] [--seconds 1.0]``.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from hev_sim.cycles.library import get_cycle
from hev_sim.model.powertrain import Powertrain

# CPU-second rates discount time the process spent waiting for a core on a shared machine.

SEED = 0
"""RNG seed of the benchmark inputs."""
N_INPUT_SETS = 64
"""Distinct input batches cycled through per size (defeats branch-prediction luck)."""
REPEATS = 3
"""Timed repeats per size; the best is reported."""


def _inputs(rng, n: int, power_max_w: float):
    c = [get_cycle("UDDS"), get_cycle("US06")]
    v = np.concatenate([x.speed_mps for x in c])
    a = np.concatenate([x.accel_mps2 for x in c])
    sets = []
    for _ in range(N_INPUT_SETS):
        k = rng.integers(0, v.size, n)
        sets.append((v[k], a[k], rng.uniform(0.0, power_max_w, n), rng.uniform(0.35, 0.75, n)))
    if n == 1:
        sets = [tuple(float(x[0]) for x in s) for s in sets]
    return sets


def bench(pt: Powertrain, n: int, seconds: float, rng) -> float:
    """Best-of-REPEATS vehicle-steps/s for batches of n vehicles: (per wall second, per CPU second)."""
    sets = _inputs(rng, n, pt.params.engine.power_max_w)
    for s in sets[:4]:
        pt.step(*s)                                   # warm-up
    best_wall = best_cpu = 0.0
    for _ in range(REPEATS):
        calls, t0, c0 = 0, time.perf_counter(), time.process_time()
        while True:
            for s in sets:
                pt.step(*s)
            calls += len(sets)
            elapsed = time.perf_counter() - t0
            if elapsed >= seconds / REPEATS:
                break
        cpu = max(time.process_time() - c0, 1e-9)
        best_wall, best_cpu = max(best_wall, calls * n / elapsed), max(best_cpu, calls * n / cpu)
    return best_wall, best_cpu


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="1,64,1024", help="comma-separated batch sizes N")
    ap.add_argument("--seconds", type=float, default=1.5, help="time budget per size, s")
    args = ap.parse_args(argv)
    pt = Powertrain()
    rng = np.random.default_rng(SEED)
    print(f"Powertrain.step benchmark (load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs)")
    for n in (int(s) for s in args.sizes.split(",")):
        wall, cpu = bench(pt, n, args.seconds, rng)
        print(f"  N = {n:6d}: {wall:12,.0f} vehicle-steps/s wall ({1e6 * n / wall:8.1f} µs per call), "
              f"{cpu:12,.0f} per CPU-second")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
