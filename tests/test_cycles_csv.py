"""User cycle CSVs (load_cycle_csv, the text reader at a fixed step): units, resampling and the
error for every kind of bad input."""
from __future__ import annotations

import numpy as np
import pytest

from hev_sim.cycles.cycle import cycle_from_samples, CycleError
from hev_sim.cycles.files import load_cycle_csv
from hev_sim.units import KMH_PER_MPS, MPH_PER_MPS


def write(tmp_path, text, name="c.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_kmh_header_and_default_name(tmp_path):
    p = write(tmp_path, "time_s,speed_kmh\n0,0\n10,36\n20,0\n", "my_trip.csv")
    c = load_cycle_csv(p)
    assert c.name == "my_trip" and c.n_steps == 20
    assert c.max_speed_mps == pytest.approx(10.0)
    assert c.distance_m == pytest.approx(100.0)           # triangle 20 s × 10 m/s / 2


def test_mph_minutes_and_explicit_columns(tmp_path):
    p = write(tmp_path, "# a comment line\nfoo,t,v\n1,0,0\n2,0.5,30\n3,1.0,0\n")
    c = load_cycle_csv(p, time_column="t", speed_column="v", time_unit="min", speed_unit="mph")
    assert c.duration_s == 60
    assert c.max_speed_mps == pytest.approx(30 / MPH_PER_MPS)


def test_resamples_non_uniform_time_to_dt(tmp_path):
    p = write(tmp_path, "time_s,speed_mps\n5,0\n6,1\n8.5,3.5\n10,5\n")
    c = load_cycle_csv(p, dt_s=0.5)
    assert c.dt_s == 0.5 and c.n_steps == 10                # time shifted to start at 0
    np.testing.assert_allclose(c.trace_speed_mps, np.arange(11) * 0.5)
    np.testing.assert_allclose(c.accel_mps2, 1.0)


@pytest.mark.parametrize("body,match", [
    ("time_s,speed_mps\n0,0\n1,nan\n2,0\n", "NaN"),
    ("time_s,speed_mps\n0,0\n1,-0.5\n2,0\n", "negative speed"),
    ("time_s,speed_mps\n0,0\n2,1\n1,0\n", "time goes backwards"),
    ("time_s,speed_mps\n0,0\n1,1\n1,2\n", "duplicated time"),
    ("time_s,speed_mps\n0,0\n1,20\n2,0\n", r"implausible for a road vehicle: \|acceleration\| up to 20"),
    ("time,speed\n0,0\n1,1\n", "speed unit is not declared"),
    ("time_s,speed_furlong\n0,0\n1,1\n", "speed unit is not declared"),
    ("time_s,speed_mps\n0,0\n1,abc\n", "'abc' is not a number"),
    ("time_s,speed_mps\n0,0\n", "needs ≥ 2 data rows"),
])
def test_bad_files_raise_clear_errors(tmp_path, body, match):
    with pytest.raises(CycleError, match=match):
        load_cycle_csv(write(tmp_path, body))


def test_km_h_in_ms_would_be_implausible(tmp_path):
    """Declaring km/h data as m/s is caught by the plausibility check (a typical unit mix-up)."""
    p = write(tmp_path, "time_s,speed_mps\n0,0\n1,10\n2,20\n3,30\n")
    with pytest.raises(CycleError, match="looks like km/h or mph declared as m/s"):
        load_cycle_csv(p)
    assert load_cycle_csv(p, speed_unit="kmh").max_speed_mps == pytest.approx(30 / KMH_PER_MPS)


def test_unknown_units_and_missing_things(tmp_path):
    p = write(tmp_path, "time_s,speed_mps\n0,0\n1,1\n")
    with pytest.raises(CycleError, match="unknown speed unit"):
        load_cycle_csv(p, speed_unit="knots")
    with pytest.raises(CycleError, match="unknown time unit"):
        load_cycle_csv(p, time_unit="fortnight")
    with pytest.raises(CycleError, match="no speed column 'v'"):
        load_cycle_csv(p, speed_column="v")
    with pytest.raises(CycleError, match="does not exist"):
        load_cycle_csv(tmp_path / "missing.csv")


def test_cycle_from_samples_limits():
    with pytest.raises(CycleError, match="equal length"):
        cycle_from_samples("x", [0, 1, 2], [0, 1])
    with pytest.raises(CycleError, match="shorter than one step"):
        cycle_from_samples("x", [0, 0.5], [0, 0], dt_s=1.0)
    c = cycle_from_samples("x", [0, 1], [0, 9], max_abs_accel_mps2=10.0)
    assert c.accel_mps2[0] == pytest.approx(9.0)
