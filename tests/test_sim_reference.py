"""The Prius model against the paper code's reference numbers (skips when ../shared/reference is absent)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from hev_sim.cycles.library import get_cycle
from hev_sim.model.powertrain import Powertrain

REPO = Path(__file__).resolve().parents[1]
REFERENCE = REPO.parent / "shared" / "reference"

pytestmark = pytest.mark.skipif(not (REFERENCE / "reference_model_steps.csv").exists(),
                                reason=f"reference data not present at {REFERENCE}")


def _script():
    spec = importlib.util.spec_from_file_location("validate_reference", REPO / "scripts" / "validate_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_single_steps_agree_within_one_percent(tmp_path):
    result = _script().compare_steps(REFERENCE, tmp_path)
    for name, (ok, n, worst) in result.items():
        assert n >= 100, f"{name}: only {n} comparable rows"
        assert ok == n, f"{name}: {n - ok} of {n} rows beyond 1 % (worst {worst:.3g})"


@pytest.mark.parametrize("cycle", ["NEDC", "UDDS"])
def test_default_maps_within_ten_percent_of_reference_maps(tmp_path, cycle):
    vr = _script()
    c = get_cycle(cycle)
    mine = vr.corrected_l_100km(Powertrain(), c)
    theirs = vr.corrected_l_100km(Powertrain(vr.reference_params(REFERENCE, tmp_path)), c)
    assert abs(mine / theirs - 1.0) <= 0.10


def test_script_runs_end_to_end(capsys):
    assert _script().main(["--reference", str(REFERENCE)]) == 0
    out = capsys.readouterr().out
    assert "EPA" in out and "UDDS" in out and "HWFET" in out
