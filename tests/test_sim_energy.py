"""Whole-cycle energy balance of the Prius model: the books close to float precision.

The model's loss fields are defined as differences, so summing them is a bookkeeping
identity (:func:`test_model_books_close_over_udds`); the physics is checked by
:func:`test_chemical_to_mechanical_chain_with_independent_terms`, which recomputes each link
from primary quantities."""
from __future__ import annotations

import numpy as np
import pytest

from hev_sim.cycles.library import get_cycle
from hev_sim.model.maps import NUMPY_OPS
from hev_sim.model.powertrain import Powertrain

SOC_START = 0.6
"""Initial state of charge of the runs, –."""


def thermostat_rule(power_wheel_w, soc, power_max_w):
    """A simple charge-sustaining rule: wheel power plus a SoC-error correction, engine off at low load."""
    cmd = power_wheel_w + 60e3 * (SOC_START - soc)
    return np.where(cmd < 6e3, 0.0, np.clip(cmd, 0.0, power_max_w))


def run_cycle(pt: Powertrain, speed_mps, accel_mps2, dt_s=1.0):
    """Simulate a trace with :func:`thermostat_rule`; returns summed energies (J) and the SoC path."""
    soc = SOC_START
    sums: dict[str, float] = {}
    socs = [soc]
    for v, a in zip(speed_mps, accel_mps2):
        demand = pt.step(v, a, 0.0, soc, dt_s).power_wheel_w
        r = pt.step(v, a, thermostat_rule(demand, soc, pt.params.engine.power_max_w), soc, dt_s)
        for k in ("power_fuel_w", "power_batt_chem_w", "power_loss_eng_w", "power_loss_mg1_w",
                  "power_loss_mg2_w", "power_loss_batt_w", "power_brake_w", "power_road_load_w",
                  "power_inertia_w", "power_unmet_w", "power_wheel_w"):
            sums[k] = sums.get(k, 0.0) + float(getattr(r, k)) * dt_s
        soc = float(r.soc_next)
        socs.append(soc)
    return sums, np.array(socs)


@pytest.fixture(scope="module")
def udds_run():
    pt = Powertrain()
    c = get_cycle("UDDS")
    return pt, c, run_cycle(pt, c.speed_mps, c.accel_mps2, c.dt_s)


BOOKS_REL_TOL = 1e-9
"""Relative closure of the model's own books over a cycle (float rounding; measured ~3e-16)."""


def test_model_books_close_over_udds(udds_run):
    """Bookkeeping, not physics: supplied = reported losses + brake + road load + inertia."""
    _, _, (e, _) = udds_run
    supplied = e["power_fuel_w"] + e["power_batt_chem_w"]
    used = (e["power_loss_eng_w"] + e["power_loss_mg1_w"] + e["power_loss_mg2_w"]
            + e["power_loss_batt_w"] + e["power_brake_w"] + e["power_road_load_w"]
            + e["power_inertia_w"] - e["power_unmet_w"])
    assert e["power_fuel_w"] > 1e6                     # the engine really ran
    assert abs(supplied - used) <= BOOKS_REL_TOL * e["power_fuel_w"]


def test_road_load_and_kinetic_energy_match_independent_formulas(udds_run):
    pt, c, (e, _) = udds_run
    b = pt.params.body
    v = c.speed_mps
    road = np.sum((b.mass_kg * b.gravity_mps2 * b.rolling_coeff * (v > 0)
                   + 0.5 * b.air_density_kg_m3 * b.drag_coeff * b.frontal_area_m2 * v ** 2) * v) * c.dt_s
    tr = c.trace_speed_mps
    kinetic = 0.5 * b.mass_kg * (tr[-1] ** 2 - tr[0] ** 2)
    assert e["power_road_load_w"] == pytest.approx(road, rel=1e-9)
    assert e["power_inertia_w"] == pytest.approx(kinetic, abs=1e-6 * b.mass_kg * tr.max() ** 2)
    assert e["power_unmet_w"] == pytest.approx(0.0, abs=1.0)   # UDDS is within the Prius' reach


def test_losses_brake_nonnegative_and_soc_sustained(udds_run):
    pt, _, (e, socs) = udds_run
    for k in ("power_loss_mg1_w", "power_loss_mg2_w", "power_loss_batt_w", "power_brake_w", "power_loss_eng_w"):
        assert e[k] >= 0.0, k
    bp = pt.params.battery
    assert socs.min() >= bp.soc_min - 1e-9 and socs.max() <= bp.soc_max + 1e-9
    assert abs(socs[-1] - SOC_START) < 0.1


def test_stored_energy_follows_the_soc_path(udds_run):
    pt, c, (e, socs) = udds_run
    voc = pt.battery.voc_map(NUMPY_OPS, socs[:-1])
    stored = np.sum(voc * (socs[:-1] - socs[1:])) * pt.params.battery.capacity_c
    assert e["power_batt_chem_w"] == pytest.approx(stored, rel=1e-6, abs=1.0)


def test_array_run_matches_scalar_run_over_a_synthetic_trace():
    pt = Powertrain()
    rng = np.random.default_rng(7)
    trace = np.clip(np.cumsum(rng.normal(0.0, 0.8, 301)), 0.0, 30.0)
    v, a = 0.5 * (trace[1:] + trace[:-1]), np.diff(trace)
    e_scalar, soc_scalar = run_cycle(pt, v, a)
    soc = np.full(3, SOC_START)
    fuel = np.zeros(3)
    for vk, ak in zip(v, a):
        demand = pt.step(np.full(3, vk), ak, 0.0, soc).power_wheel_w
        r = pt.step(np.full(3, vk), ak, thermostat_rule(demand, soc, pt.params.engine.power_max_w), soc)
        fuel += r.power_fuel_w
        soc = r.soc_next
    np.testing.assert_allclose(fuel, e_scalar["power_fuel_w"], rtol=1e-9)
    np.testing.assert_allclose(soc, soc_scalar[-1], rtol=1e-12)


def _udds_steps():
    """Per-step StepResults and start-of-step SoCs of the thermostat rule over UDDS."""
    pt, c = Powertrain(), get_cycle("UDDS")
    soc, steps, socs = SOC_START, [], []
    for v, a in zip(c.speed_mps, c.accel_mps2):
        demand = pt.step(v, a, 0.0, soc, c.dt_s).power_wheel_w
        r = pt.step(v, a, thermostat_rule(demand, soc, pt.params.engine.power_max_w), soc, c.dt_s)
        steps.append(r)
        socs.append(soc)
        soc = float(r.soc_next)
    return pt, c, steps, np.array(socs)


def test_chemical_to_mechanical_chain_with_independent_terms():
    """Each link from fuel and cell chemistry to the wheel, recomputed from primary quantities
    (torque × speed, Voc(SoC) × current, LHV × fuel rate, the body's road-load formula, the
    Willis equation) instead of the model's loss fields, closes step by step to float precision."""
    pt, c, steps, socs = _udds_steps()
    g = lambda k: np.array([float(getattr(r, k)) for r in steps])  # noqa: E731
    tol_w = 1e-9 * 60e3                                 # float rounding at the 10⁴ W scale
    voc, r_dis, r_chg = (np.asarray(x) for x in pt.battery.tables(NUMPY_OPS, socs))
    current, volt, p_batt = g("current_batt_a"), g("voltage_batt_v"), g("power_batt_w")
    r_int = np.where(p_batt > 0, r_dis, r_chg)
    assert pt.params.battery.coulombic_eff_chg == 1.0   # so stored-energy rate = Voc·I
    chem = voc * current                                 # cell chemistry
    np.testing.assert_allclose(volt, voc - r_int * current, atol=1e-9)
    np.testing.assert_allclose(p_batt, volt * current, atol=tol_w)
    np.testing.assert_allclose(g("power_batt_chem_w"), chem, atol=tol_w)
    # DC bus: the battery feeds exactly the two machines' electrical powers
    np.testing.assert_allclose(p_batt, g("power_mg1_elec_w") + g("power_mg2_elec_w"), atol=tol_w)
    p1_mech = g("torque_mg1_nm") * g("speed_mg1_rad_s")
    p2_mech = g("torque_mg2_nm") * g("speed_mg2_rad_s")
    p_eng = g("torque_eng_nm") * g("speed_eng_rad_s")
    p_fuel = g("fuel_rate_g_s") * pt.params.engine.fuel_lhv_j_g
    np.testing.assert_allclose(g("power_eng_w"), p_eng, atol=tol_w)
    assert np.all(p_fuel - p_eng >= -tol_w) and np.all(g("power_mg1_elec_w") - p1_mech >= -tol_w)
    assert np.all(g("power_mg2_elec_w") - p2_mech >= -tol_w)
    # kinematics: ring = wheel speed × final drive, sun from the Willis equation
    gp, b = pt.params.gear, pt.params.body
    v, a = c.speed_mps, c.accel_mps2
    np.testing.assert_allclose(g("speed_mg2_rad_s"), v / b.wheel_radius_m * gp.final_drive_ratio,
                               rtol=1e-12)
    sun = ((gp.teeth_ring + gp.teeth_sun) * g("speed_eng_rad_s")
           - gp.teeth_ring * g("speed_mg2_rad_s")) / gp.teeth_sun
    np.testing.assert_allclose(g("speed_mg1_rad_s"), sun, atol=1e-9)
    # shafts → wheel: the three machines' mechanical power meets the body's demand
    road = (b.mass_kg * b.gravity_mps2 * b.rolling_coeff * (v > 0)
            + 0.5 * b.air_density_kg_m3 * b.drag_coeff * b.frontal_area_m2 * v ** 2) * v
    wheel = road + b.mass_kg * a * v
    np.testing.assert_allclose(p_eng + p1_mech + p2_mech,
                               wheel - g("power_unmet_w") + g("power_brake_w"), atol=tol_w)
    # over the cycle: chemical in (fuel + cells) = losses the model reports + brake + wheel work
    supplied = np.sum(p_fuel + chem) * c.dt_s
    used = np.sum(g("power_loss_eng_w") + g("power_loss_mg1_w") + g("power_loss_mg2_w")
                  + g("power_loss_batt_w") + g("power_brake_w") + wheel - g("power_unmet_w")) * c.dt_s
    assert p_fuel.sum() > 1e6 and abs(supplied - used) <= 1e-9 * supplied
