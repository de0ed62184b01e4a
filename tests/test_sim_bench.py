"""Smoke run of scripts/bench_sim.py with a tiny budget (the figures themselves are a benchmark)."""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_sim.py"


def test_bench_prints_a_rate_per_size(capsys):
    spec = importlib.util.spec_from_file_location("bench_sim", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--sizes", "1,16", "--seconds", "0.05"]) == 0
    out = capsys.readouterr().out
    rates = re.findall(r"N = +(\d+): +([\d,]+) vehicle-steps/s", out)
    assert [n for n, _ in rates] == ["1", "16"]
    assert all(int(r.replace(",", "")) > 0 for _, r in rates)
