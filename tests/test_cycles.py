"""Built-in driving cycles: published figures, the step convention, composition and sets."""
from __future__ import annotations

import hashlib
import re
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from hev_sim.cycles import library as cycle_defs
from hev_sim.cycles.cycle import Cycle, CycleError
from hev_sim.cycles.files import load_cycle_csv
from hev_sim.cycles.library import CYCLE_SETS, available_cycles, cycle_set, get_cycle
from hev_sim.units import KMH_PER_MPS

REFERENCE = Path(__file__).resolve().parents[1] / ".." / "shared" / "reference"

# name, duration s, distance km, distance rel. tol., top speed km/h (None: not checked), speed tol.
PUBLISHED = [
    ("UDDS", 1369, 11.99, 0.002, 91.25, 0.05),     # EPA: 1369 s, 7.45 mi, 56.7 mph
    ("FTP75", 1874, 17.77, 0.002, 91.25, 0.05),    # EPA: 1874 s, 11.04 mi (no soak)
    ("HWFET", 765, 16.5, 0.003, 96.4, 0.1),        # EPA: 765 s, 10.26 mi, 59.9 mph
    ("US06", 600, 12.89, 0.002, 129.2, 0.1),       # EPA: 600 s, 8.01 mi, 80.3 mph
    ("WLTC3b", 1800, 23.27, 0.002, 131.3, 0.05),   # UNECE GTR 15: 1800 s, 23.266 km, 131.3 km/h
    ("NEDC", 1180, 11.03, 0.005, 120.0, 1e-6),     # UNECE R83: 1180 s, ≈ 11.0 km, 120 km/h
    ("ECE15", 195, 1.013, 0.003, 50.0, 1e-6),      # R83: 195 s, 1.013 km (theoretical)
    ("EUDC", 400, 6.955, 0.002, 120.0, 1e-6),      # R83: 400 s, 6.955 km
]


@pytest.mark.parametrize("name,duration_s,km,rtol,vmax_kmh,vtol", PUBLISHED)
def test_published_figures(name, duration_s, km, rtol, vmax_kmh, vtol):
    c = get_cycle(name)
    assert c.dt_s == 1.0
    assert c.duration_s == duration_s and c.n_steps == duration_s
    assert c.distance_m / 1e3 == pytest.approx(km, rel=rtol)
    assert c.max_speed_mps * KMH_PER_MPS == pytest.approx(vmax_kmh, abs=vtol)
    assert c.trace_speed_mps[0] == 0.0 and c.trace_speed_mps[-1] == 0.0


@pytest.mark.parametrize("name", available_cycles())
def test_step_convention_is_exact(name):
    """speed = mean of the step, accel = slope: distance and kinetic energy telescope exactly."""
    c = get_cycle(name)
    v = c.trace_speed_mps
    assert c.speed_mps.shape == c.accel_mps2.shape == c.time_s.shape == (c.n_steps,)
    np.testing.assert_allclose(v[0] + np.cumsum(c.accel_mps2 * c.dt_s), v[1:], atol=1e-9)
    assert c.distance_m == pytest.approx(np.trapezoid(v, dx=c.dt_s), rel=1e-12)
    kinetic = np.sum(c.accel_mps2 * c.speed_mps * c.dt_s)          # per unit mass, J/kg
    assert kinetic == pytest.approx(0.5 * (v[-1] ** 2 - v[0] ** 2), abs=1e-8)
    assert np.all(c.speed_mps >= 0)
    np.testing.assert_array_equal(c.time_s, np.arange(c.n_steps) * c.dt_s)


def test_arrays_are_read_only_and_cycle_frozen():
    c = get_cycle("UDDS")
    with pytest.raises(ValueError):
        c.speed_mps[0] = 1.0
    with pytest.raises(ValueError):
        c.trace_speed_mps[3] = 1.0
    with pytest.raises(AttributeError):
        c.name = "x"


@pytest.mark.parametrize("table", [cycle_defs.ECE15_TABLE, cycle_defs.EUDC_TABLE])
def test_r83_rows_match_their_stated_accelerations(table):
    """Each ramp row's slope equals the acceleration R83 prints (durations are whole seconds, so ±0.015 m/s²)."""
    start_kmh, checked = 0.0, 0
    for op, duration_s, end_kmh in table:
        m = re.search(r"(-?\d+\.\d+)$", op)
        if m:
            slope = (end_kmh - start_kmh) / KMH_PER_MPS / duration_s
            assert slope == pytest.approx(float(m.group(1)), abs=0.015), op
            checked += 1
        elif op in ("steady", "idle", "gear change"):
            assert end_kmh == start_kmh, op
        start_kmh = end_kmh
    assert checked >= 10


def test_nedc_is_four_ece_plus_eudc():
    nedc, ece, eudc = get_cycle("NEDC"), get_cycle("ECE15"), get_cycle("EUDC")
    assert ece.duration_s == 195 and eudc.duration_s == 400
    for i in range(4):
        np.testing.assert_array_equal(nedc.trace_speed_mps[195 * i:195 * (i + 1) + 1], ece.trace_speed_mps)
    np.testing.assert_array_equal(nedc.trace_speed_mps[780:], eudc.trace_speed_mps)
    assert nedc.distance_m == pytest.approx(4 * ece.distance_m + eudc.distance_m)


def test_ftp75_is_udds_plus_bag1_and_soak_option():
    udds, ftp = get_cycle("UDDS"), get_cycle("FTP75")
    np.testing.assert_array_equal(ftp.trace_speed_mps[:1370], udds.trace_speed_mps)
    np.testing.assert_array_equal(ftp.trace_speed_mps[1369:], udds.trace_speed_mps[:506])
    assert udds.trace_speed_mps[505] == 0.0        # bag 1 ends at a stop
    soak = cycle_defs.ftp75(include_soak=True)
    assert soak.duration_s == 1874 + 600
    assert np.all(soak.trace_speed_mps[1369:1970] == 0.0)
    assert soak.distance_m == pytest.approx(ftp.distance_m)
    np.testing.assert_array_equal(soak.trace_speed_mps[1969:], udds.trace_speed_mps[:506])


def test_get_cycle_names_and_errors():
    assert get_cycle("nedc") is get_cycle("NEDC")
    assert get_cycle("wltc_3b").name == "WLTC3b" and get_cycle("FTP-75").name == "FTP75"
    with pytest.raises(CycleError, match="known cycles"):
        get_cycle("Artemis")


def test_resampling_keeps_distance():
    c1, c05 = get_cycle("ECE15"), get_cycle("ECE15", dt_s=0.5)
    assert c05.dt_s == 0.5 and c05.n_steps == 2 * c1.n_steps
    assert c05.distance_m == pytest.approx(c1.distance_m, rel=1e-12)   # piecewise-linear trace


def test_cycle_sets_are_named_and_ordered():
    assert [c.name for c in cycle_set("source")] == ["UDDS", "FTP75", "HWFET", "US06", "WLTC3b"]
    assert [c.name for c in cycle_set("target")] == ["NEDC"]
    assert [c.name for c in cycle_set("all")] == list(CYCLE_SETS["all"])
    assert [c.name for c in cycle_set("us06, nedc")] == ["US06", "NEDC"]
    assert [c.name for c in cycle_set("NEDC,source")] == ["NEDC", "UDDS", "FTP75", "HWFET",
                                                          "US06", "WLTC3b"]   # sets in a list
    with pytest.raises(CycleError):
        cycle_set("")
    with pytest.raises(CycleError, match="known cycles"):
        cycle_set("UDDS,nope")


def test_cycle_rejects_bad_traces():
    with pytest.raises(CycleError, match="negative"):
        Cycle("x", 1.0, np.array([0.0, -1.0, 0.0]))
    with pytest.raises(CycleError, match="NaN"):
        Cycle("x", 1.0, np.array([0.0, np.nan]))
    with pytest.raises(CycleError, match="dt_s"):
        Cycle("x", 0.0, np.array([0.0, 1.0]))


def test_shipped_csvs_match_notice_hashes():
    folder = resources.files("hev_sim.cycles").joinpath("data")
    notice = folder.joinpath("NOTICE").read_text()
    assert "Apache License" in notice and "FASTSim 2.1.5" in notice
    for name in ("udds.csv", "hwfet.csv", "us06.csv", "wltc_3b.csv"):
        digest = hashlib.sha256(folder.joinpath(name).read_bytes()).hexdigest()
        assert f"{digest}  {name}" in notice, name


def test_extraction_converter_on_fastsim_format():
    from importlib.util import module_from_spec, spec_from_file_location
    path = Path(__file__).resolve().parents[1] / "scripts" / "extract_fastsim_cycles.py"
    spec = spec_from_file_location("extract_fastsim_cycles", path)
    mod = module_from_spec(spec)
    spec.loader.exec_module(mod)
    raw = "\ufeffcycSecs,cycMps,cycGrade,cycRoadType\n0,0,0,0\n1,1.5,0,0\n".encode()
    assert mod.convert(raw, "t.csv") == "time_s,speed_mps\n0,0\n1,1.5\n"
    with pytest.raises(ValueError, match="grade"):
        mod.convert(b"cycSecs,cycMps,cycGrade,cycRoadType\n0,0,0.01,0\n", "t.csv")


def test_against_reference_udds_through_user_loader():
    """The paper code's UDDS (a non-regulatory variant, peak 90.72 km/h) loads as a user CSV."""
    ref = REFERENCE / "cycles" / "Standard_UDDS.csv"
    if not ref.is_file():
        pytest.skip("../shared/reference is absent (validation data only)")
    theirs, ours = load_cycle_csv(ref), get_cycle("UDDS")
    assert theirs.distance_m == pytest.approx(ours.distance_m, rel=0.01)
    assert theirs.max_speed_mps * KMH_PER_MPS == pytest.approx(90.72, abs=0.01)
    assert abs(theirs.duration_s - ours.duration_s) <= 2
