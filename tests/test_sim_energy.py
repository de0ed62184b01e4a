"""Whole-cycle energy balance of the Prius model, and its fuel figure against the EPA's.

The model's loss fields are defined as differences (loss = input − output), so summing them is
a bookkeeping identity that any wrong fuel map or machine map also satisfies. These tests close
the books with terms computed apart from those fields instead: road load from the body
equation, kinetic energy from the trace, stored energy from the SoC path, battery loss R·I²,
machine losses from their loss maps at the reported operating points
(:func:`test_books_close_with_every_term_computed_apart`,
:func:`test_chemical_to_mechanical_chain_with_independent_terms`). The fuel map itself is
anchored outside the code: DP on UDDS against the Gen-2 Prius's EPA test figure
(:func:`test_dp_on_udds_is_the_epa_derived_prius_figure`) and, in test_sim_model, the engine's
best brake efficiency against Toyota's published figure."""
from __future__ import annotations

import functools

import numpy as np
import pytest

from hev_sim.control.baselines.dp.solver import DPConfig, solve
from hev_sim.control.evaluate import evaluate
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
"""Relative closure of the books over a cycle: float rounding of ~1400 sums of 10⁴ W terms
(measured ~1e-15), far below any physical error (a 1 % error in one machine's losses is ~1e-3)."""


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


@functools.lru_cache(maxsize=1)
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
    assert p_fuel.sum() > 1e6


def test_books_close_with_every_term_computed_apart():
    """Over UDDS: engine shaft work + energy drawn from the cells = road load + kinetic energy
    + friction brake + battery R·I² + the two machines' map losses, every term from its own
    primary formula (none is a model ``power_loss_*`` field): a machine map, battery resistance
    or gear error opens the books. (Fuel is anchored by the EPA test below.)"""
    pt, c, steps, socs = _udds_steps()
    g = lambda k: np.array([float(getattr(r, k)) for r in steps])  # noqa: E731
    b, bp, dt = pt.params.body, pt.params.battery, c.dt_s
    v, tr = c.speed_mps, c.trace_speed_mps
    shaft = np.sum(g("torque_eng_nm") * g("speed_eng_rad_s")) * dt
    soc_path = np.append(socs, g("soc_next")[-1])
    voc = pt.battery.voc_map(NUMPY_OPS, socs)
    drawn = np.sum(voc * (soc_path[:-1] - soc_path[1:])) * bp.capacity_c     # Voc · ΔQ
    road = np.sum((b.mass_kg * b.gravity_mps2 * b.rolling_coeff * (v > 0)
                   + 0.5 * b.air_density_kg_m3 * b.drag_coeff * b.frontal_area_m2 * v ** 2) * v) * dt
    kinetic = 0.5 * b.mass_kg * (tr[-1] ** 2 - tr[0] ** 2)
    _, r_dis, r_chg = (np.asarray(x) for x in pt.battery.tables(NUMPY_OPS, socs))
    i = g("current_batt_a")
    ohmic = np.sum(np.where(g("power_batt_w") > 0, r_dis, r_chg) * i * i) * dt
    machines = sum(np.sum(mg.loss(NUMPY_OPS, g(f"speed_{n}_rad_s"), g(f"torque_{n}_nm"))) * dt
                   for n, mg in (("mg1", pt.mg1), ("mg2", pt.mg2)))
    brake = np.sum(g("power_brake_w")) * dt
    assert shaft > 1e6 and ohmic > 0 and machines > 0 and brake > 0
    supplied, used = shaft + drawn, road + kinetic + brake + ohmic + machines
    assert abs(supplied - used) <= BOOKS_REL_TOL * supplied, (supplied, used)


EPA_UNADJUSTED_CITY_L_PER_100KM = 235.214583 / (60.0 / 0.90)
"""Gen-2 (2004) Prius, EPA unadjusted city figure, L/100 km (3.528; derivation in
:func:`test_dp_on_udds_is_the_epa_derived_prius_figure`)."""
EPA_BAND_REL = 0.05
"""Accepted relative distance of the model's DP figure from the EPA-derived one."""
DP_UDDS = DPConfig(soc_step=0.004, power_step_w=4000.0, terminal_tol=0.008)
"""A coarse DP grid (~4 s on UDDS): 3.523 L/100 km against 3.519 at the default 0.001 / 1 kW."""


def test_dp_on_udds_is_the_epa_derived_prius_figure():
    """DP on UDDS within ±5 % of the 2004 Prius's EPA city test result.

    Derivation of 3.53 L/100 km: the 2004 Prius was labelled 60 mpg city / 51 mpg highway under
    the pre-2008 EPA method (fueleconomy.gov, model year 2004 "original" ratings), in which the
    city label is 0.90 × the unadjusted FTP city result (40 CFR 600.209-95; superseded by the
    5-cycle method, 71 FR 77872, 2006). The unadjusted city figure is therefore 60 / 0.90 =
    66.7 mpg, and with 1 US gal = 3.785411784 L and 1 mile = 1.609344 km
    (L/100 km = 235.2146 / mpg): 235.2146 / 66.67 = 3.528 L/100 km.

    The FTP city test is UDDS with a cold start and a hot repeat of its first 505 s, driven by
    Toyota's controller; DP is this model's optimum on one warm UDDS. The differences pull both
    ways (DP's optimality and the missing cold start and accessories lower the figure, the
    model's generic maps may raise it), so the band is a magnitude anchor, not a controller
    validation: a fuel map or body 10 % off lands outside it. Measured 2026-12-22: 3.523 L/100
    km SoC-corrected (−0.2 %).
    """
    pt, c = Powertrain(), get_cycle("UDDS")
    assert EPA_UNADJUSTED_CITY_L_PER_100KM == pytest.approx(3.528, abs=1e-3)
    sol = solve(c, pt, SOC_START, DP_UDDS)
    res = evaluate(sol.policy(), c, pt, SOC_START, name="DP")
    assert sol.feasible
    assert res.fuel_l_per_100km_corrected == pytest.approx(EPA_UNADJUSTED_CITY_L_PER_100KM,
                                                           rel=EPA_BAND_REL)
