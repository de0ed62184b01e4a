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


EXACT_REL = 1e-9
"""Relative agreement held in the efficiency-map mode: float rounding (measured worst 1.1e-15,
MG2 electrical power); the script's own 1 % tolerance is what it reports for any map."""


def test_single_steps_match_to_float_precision_in_efficiency_map_mode(tmp_path):
    """The paper code's formulation (P/η, P·η from efficiency maps): every comparable row within
    the script's 1 %, and in fact equal to float rounding."""
    result = _script().compare_steps(REFERENCE, tmp_path, map_mode="efficiency")
    for name, (ok, n, worst) in result.items():
        assert n >= 100, f"{name}: only {n} comparable rows"
        assert ok == n, f"{name}: {n - ok} of {n} rows beyond 1 % (worst {worst:.3g})"
        assert worst <= EXACT_REL, f"{name}: worst relative error {worst:.3g}"


MG2_SHARE_LOSS_MODE = 0.95
"""Share of rows whose MG2 electrical power must agree to 1 % in the default (loss-map) mode.
Not derived from first principles: the loss map is continuous through T = 0 where the reference's
P/η is not, so the two formulations part near MG2's zero-torque crossings, and how many of the
reference rows sit near one is a property of the reference trace. Measured 146 of 152 rows
(0.961); the limit allows one row more (145/152 = 0.954, rounded down to 0.95), so a single row
moving across 1 % by rounding does not fail it while a change of the MG2 map on the loaded rows
(most rows) does. MG1, which works near zero torque most of the time, is not held to 1 % here
(24 of 108 rows; up to 1.2 kW apart)."""


def test_single_steps_in_the_default_loss_map_mode(tmp_path):
    """The default formulation: same operating points and fuel as the reference, MG2 power
    within 1 % on ≥ 95 % of the rows."""
    vr = _script()
    result = vr.compare_steps(REFERENCE, tmp_path, map_mode="loss")
    ok, n, worst = result["fuel_rate_g_s"]
    assert n >= 100 and ok == n and worst <= 1e-9      # the machine maps do not enter the fuel
    ok, n, _ = result["power_mg2_elec_w"]
    assert n >= 100 and ok >= MG2_SHARE_LOSS_MODE * n
    rows = vr._read(REFERENCE / "reference_model_steps.csv")
    col = lambda k: [float(r[k]) for r in rows]  # noqa: E731
    args = (col("v_mps"), col("a_mps2"), col("eng_pwr_cmd_W"), col("soc"))
    loss = Powertrain(vr.reference_params(REFERENCE, tmp_path, map_mode="loss")).step(*args)
    eff = Powertrain(vr.reference_params(REFERENCE, tmp_path, map_mode="efficiency")).step(*args)
    both = (loss.limit_flags == 0) & (eff.limit_flags == 0)
    assert both.sum() >= 100
    for name in ("power_eng_w", "torque_mg1_nm", "speed_mg1_rad_s", "torque_mg2_nm",
                 "fuel_rate_g_s"):                 # only the machines' electrical side differs
        assert list(getattr(loss, name)[both]) == list(getattr(eff, name)[both]), name


@pytest.mark.parametrize("cycle", ["NEDC", "UDDS"])
def test_default_maps_within_ten_percent_of_reference_maps(tmp_path, cycle):
    vr = _script()
    c = get_cycle(cycle)
    mine = vr.corrected_l_per_100km(Powertrain(), c)
    theirs = vr.corrected_l_per_100km(Powertrain(vr.reference_params(REFERENCE, tmp_path)), c)
    assert abs(mine / theirs - 1.0) <= 0.10


def test_script_runs_end_to_end(capsys):
    assert _script().main(["--reference", str(REFERENCE)]) == 0
    out = capsys.readouterr().out
    assert "EPA" in out and "UDDS" in out and "HWFET" in out
