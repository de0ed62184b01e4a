"""scripts/import_mat_maps.py: a .mat matrix becomes a CSV map the model loads (optional)."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

from hev_sim.model.maps import SCALAR_OPS
from hev_sim.model.motor_generator import MotorGenerator, MotorGeneratorParams

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "import_mat_maps.py"


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("import_mat_maps", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_mat_matrix_roundtrips_into_a_machine_map(tool, tmp_path):
    speed, torque = np.arange(0, 6001, 1000.0), np.arange(0, 401, 100.0)
    eta = 0.6 + 0.3 * np.outer(speed / 6000, torque / 400)
    savemat(tmp_path / "m.mat", {"Mot_eta": eta.T})                 # stored torque × speed
    assert tool.main([str(tmp_path / "m.mat"), "--key", "Mot_eta", "--speed-rpm", "0:1000:6000",
                      "--torque-nm", "0:100:400", "--out", str(tmp_path / "m.csv")]) == 0
    mg = MotorGenerator(MotorGeneratorParams(eff_map_csv=str(tmp_path / "m.csv")))
    w = 3000 * math.pi / 30
    assert mg.efficiency(SCALAR_OPS, w, 200.0) == pytest.approx(0.6 + 0.3 * 0.5 * 0.5)


def test_wrong_key_or_axes_fail_clearly(tool, tmp_path, capsys):
    savemat(tmp_path / "m.mat", {"A": np.ones((3, 4))})
    base = [str(tmp_path / "m.mat"), "--speed-rpm", "0:1:2", "--out", str(tmp_path / "o.csv")]
    assert tool.main(base + ["--key", "B", "--torque-nm", "0:1:3"]) == 1
    assert "variables present: ['A']" in capsys.readouterr().err
    assert tool.main(base + ["--key", "A", "--torque-nm", "0:1:5"]) == 1
    assert "check the ranges" in capsys.readouterr().err
    assert tool.main(base + ["--key", "A", "--torque-nm", "0:-1:3"]) == 1
    assert not (tmp_path / "o.csv").exists()
