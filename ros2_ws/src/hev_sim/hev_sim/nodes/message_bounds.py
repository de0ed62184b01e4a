"""The topic value envelope (:class:`hev_msgs_py.bounds.Bounds`) of one vehicle, from its parameters.

The nodes check every message against these bounds (:mod:`hev_msgs_py.validation`); the agent
clips its actor's inputs to them. Each bound is a rating of the model, or a physical limit no
legitimate publisher exceeds:

* top speed: MG2 sits on the ring, ω_ring = K·ω_wheel, so v_max = ω_MG2,max / K · r_wheel
  (Prius: 628 rad/s / 3.93 · 0.287 m = 45.9 m/s, 165 km/h);
* |acceleration| ≤ μ_max·g, with μ_max = :data:`TYRE_FRICTION_MAX` (dry asphalt);
* engine power ≤ the engine rating; the battery power, voltage and current bounds are the
  pack's ratings times :data:`RATING_MARGIN` (reports of projected, saturated steps stay inside);
* fuel rate ≤ P_eng,max / (LHV · :data:`ENGINE_EFF_FLOOR`).
"""
from __future__ import annotations

from hev_msgs_py.bounds import Bounds

TYRE_FRICTION_MAX = 1.0
"""Peak tyre-road friction coefficient μ on dry asphalt (≈ 0.8–1.0, e.g. Pacejka, *Tire and
Vehicle Dynamics*, 3rd ed., ch. 1): no car accelerates or brakes harder than μ·g."""
RATING_MARGIN = 2.0
"""Factor on the battery ratings for the envelope of reported values (never hit by the model)."""
ENGINE_EFF_FLOOR = 0.1
"""Lowest brake efficiency assumed for the fuel-rate bound (real engines: > 0.2 when firing)."""
CELL_VOLTAGE_MAX_V = 2.0
"""Upper bound of one Ni-MH cell's terminal voltage, V (nominal 1.2 V, charge end ≈ 1.5 V)."""


def message_bounds(params=None) -> Bounds:
    """:class:`Bounds` of the vehicle ``params`` (default: :func:`hev_sim.params.prius`)."""
    if params is None:
        from hev_sim.model.params import prius
        params = prius()
    body, batt = params.body, params.battery
    speed_max = params.mg2.speed_max_rad_s / params.gear.final_drive_ratio * body.wheel_radius_m
    return Bounds(
        speed_max_mps=float(speed_max),
        accel_max_mps2=float(TYRE_FRICTION_MAX * body.gravity_mps2),
        power_eng_max_w=float(params.engine.power_max_w),
        power_batt_max_w=RATING_MARGIN * max(batt.power_dis_max_w, batt.power_chg_max_w),
        voltage_max_v=RATING_MARGIN * batt.n_cells * CELL_VOLTAGE_MAX_V,
        current_max_a=RATING_MARGIN * max(batt.current_dis_max_a, batt.current_chg_max_a),
        fuel_rate_max_g_s=float(params.engine.power_max_w
                                / (params.engine.fuel_lhv_j_g * ENGINE_EFF_FLOOR)))
