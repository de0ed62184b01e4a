"""Smoke test of scripts/bench_trainer.py: a tiny batched case runs and the FLOP count is right."""
import importlib.util
import math
from pathlib import Path

import torch

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_trainer.py"


def _load():
    spec = importlib.util.spec_from_file_location("bench_trainer", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_update_flops_matches_hand_count():
    bench = _load()
    fa = 2 * (3 * 200 + 200 * 100 + 100 * 50 + 50 * 1)
    fc = 2 * (4 * 200 + 200 * 100 + 100 * 50 + 50 * 1)
    assert bench.update_flops() == 64 * (4 * fa + 6 * fc) + fa


def test_tiny_batched_case_reports_a_rate():
    bench = _load()
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        rate = bench.run_batched(2, steps=4, warm=bench.BATCH)
    finally:
        torch.set_num_threads(n)
    assert math.isfinite(rate) and rate > 0
