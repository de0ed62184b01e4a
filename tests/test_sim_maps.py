"""Grid maps and the CSV map format: interpolation, resampling, loaders, clear errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hev_sim.model.battery import Battery, BatteryParams
from hev_sim.model.engine import Engine, EngineParams
from hev_sim.model.map_csv import load_matrix_csv, MapError
from hev_sim.model.maps import NUMPY_OPS, SCALAR_OPS, Map1D, Map2D
from hev_sim.model.motor_generator import MotorGenerator, MotorGeneratorParams


def _write_matrix(path, rows_label, cols, rows):
    lines = ["# test map", rows_label + "," + ",".join(str(c) for c in cols)]
    lines += [",".join(str(x) for x in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_bilinear_is_exact_on_a_bilinear_function():
    x, y = np.linspace(0, 10, 11), np.linspace(-5, 5, 21)
    f = lambda a, b: 2.0 + 0.5 * a - 0.3 * b + 0.1 * a * b
    m = Map2D.from_grid("plane", x, y, f(*np.meshgrid(x, y, indexing="ij")))
    rng = np.random.default_rng(3)
    px, py = rng.uniform(0, 10, 500), rng.uniform(-5, 5, 500)
    np.testing.assert_allclose(m(NUMPY_OPS, px, py), f(px, py), atol=1e-12)
    for a, b in zip(px[:50], py[:50]):
        assert m(SCALAR_OPS, float(a), float(b)) == pytest.approx(f(a, b), abs=1e-12)


def test_lookups_clamp_at_the_edges_and_quarter_maps_mirror():
    m = Map2D.from_grid("q", [0.0, 1.0], [0.0, 2.0], [[1.0, 2.0], [3.0, 4.0]])
    assert m.mirror
    assert m(SCALAR_OPS, -0.5, -1.0) == pytest.approx(m(SCALAR_OPS, 0.5, 1.0))
    assert m(SCALAR_OPS, 9.0, 9.0) == pytest.approx(4.0)
    line = Map1D.from_points("l", [0.0, 1.0, 2.0], [0.0, 10.0, 0.0])
    np.testing.assert_allclose(line(NUMPY_OPS, np.array([-1.0, 0.5, 1.5, 5.0])), [0.0, 5.0, 5.0, 0.0])


def test_non_uniform_axes_are_resampled_exactly_at_nodes():
    x = np.array([0.0, 1.0, 3.0, 4.0])
    m = Map1D.from_points("nu", x, x ** 2)
    np.testing.assert_allclose(m(NUMPY_OPS, x), x ** 2)
    assert m.dx == pytest.approx(1.0)


@pytest.mark.parametrize("x, y, msg", [
    ([0.0], [1.0], "at least 2"),
    ([0.0, 0.0, 1.0], [1.0, 2.0, 3.0], "strictly increasing"),
    ([0.0, 1.0], [1.0, np.nan], "non-finite"),
    ([0.0, 1.0], [1.0, 2.0, 3.0], "values for"),
])
def test_bad_grids_are_refused(x, y, msg):
    with pytest.raises(MapError, match=msg):
        Map1D.from_points("bad", x, y)


def test_matrix_csv_roundtrip_with_rpm_axis(tmp_path):
    p = _write_matrix(tmp_path / "m.csv", "speed_rpm\\torque_nm", [0, 10, 20],
                      [[0, 0.5, 0.6, 0.7], [1000, 0.8, 0.9, 0.95]])
    w, t, v = load_matrix_csv(p)
    np.testing.assert_allclose(w, [0.0, 1000 * math.pi / 30])
    np.testing.assert_allclose(t, [0, 10, 20])
    assert v.shape == (2, 3) and v[1, 2] == 0.95


@pytest.mark.parametrize("label, rows, msg", [
    ("speed_rpm\\torque_nm", [[0, 1, 2], [1, 1]], "row 3 has 2 cells"),
    ("speed_rpm\\torque_nm", [[0, 1, "x"], [1, 1, 2]], "non-numeric"),
    ("speed_furlong\\torque_nm", [[0, 1, 2], [1, 1, 2]], "must name a speed"),
    ("speed_rpm", [[0, 1, 2], [1, 1, 2]], "first row"),
])
def test_malformed_matrix_csv_errors(tmp_path, label, rows, msg):
    p = _write_matrix(tmp_path / "bad.csv", label, [0, 10], rows)
    with pytest.raises(MapError, match=msg):
        load_matrix_csv(p)


def test_missing_file_and_missing_column(tmp_path):
    with pytest.raises(MapError, match="does not exist"):
        load_matrix_csv(tmp_path / "nope.csv")
    (tmp_path / "b.csv").write_text("soc,voc_v\n0,200\n1,230\n")
    with pytest.raises(MapError, match="r_dis_ohm"):
        Battery(BatteryParams(table_csv=str(tmp_path / "b.csv")))


def test_components_load_user_maps(tmp_path):
    eff = _write_matrix(tmp_path / "eff.csv", "speed_rad_s\\torque_nm", [0, 200, 400],
                        [[0, 0.5, 0.5, 0.5], [300, 0.9, 0.9, 0.9], [700, 0.9, 0.9, 0.9]])
    mg = MotorGenerator(MotorGeneratorParams(eff_map_csv=str(eff)))
    # at grid nodes the loss map reproduces the efficiency exactly, motoring and generating
    for w, t in ((300.0, 200.0), (300.0, -200.0), (-300.0, 400.0), (-300.0, -400.0)):
        assert mg.efficiency(SCALAR_OPS, w, t) == pytest.approx(0.9)
    assert mg.electrical_power(SCALAR_OPS, 300.0, 200.0) == pytest.approx(300 * 200 / 0.9)
    assert mg.electrical_power(SCALAR_OPS, 300.0, -200.0) == pytest.approx(-300 * 200 * 0.9)
    # between nodes the loss (not η) is interpolated; on T = 0 it is the mean of the two sides
    l_mot, l_gen = 300 * 200 * (1 / 0.9 - 1), 300 * 200 * (1 - 0.9)
    assert mg.loss(SCALAR_OPS, 300.0, 0.0) == pytest.approx(0.5 * (l_mot + l_gen))
    assert mg.loss(SCALAR_OPS, 150.0, -100.0) == pytest.approx(0.25 * (l_gen + 0.5 * (l_mot + l_gen)))
    legacy = MotorGenerator(MotorGeneratorParams(eff_map_csv=str(eff), map_mode="efficiency"))
    assert legacy.efficiency(SCALAR_OPS, 150.0, -100.0) == pytest.approx(0.7)   # η interpolated
    bsfc = _write_matrix(tmp_path / "bsfc.csv", "speed_rpm\\torque_nm", [0, 60, 130],
                         [[0, 400, 250, 240], [2500, 400, 250, 240], [5500, 400, 260, 250]])
    eng = Engine(EngineParams(fuel_map_csv=str(bsfc), fuel_map_quantity="bsfc_g_kwh"))
    w = 2500 * math.pi / 30
    assert eng.fuel_rate(SCALAR_OPS, w, 60.0) == pytest.approx(250 * w * 60 / 3.6e6)
    assert eng.optimal_speed(SCALAR_OPS, 20e3) >= eng.params.speed_idle_rad_s
    pct = _write_matrix(tmp_path / "pct.csv", "speed_rpm\\torque_nm", [0, 10], [[0, 90, 95], [10, 90, 95]])
    with pytest.raises(Exception, match="in %"):
        MotorGenerator(MotorGeneratorParams(eff_map_csv=str(pct)))
