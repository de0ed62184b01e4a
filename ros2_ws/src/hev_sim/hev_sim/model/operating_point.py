"""Operating point of the power split for an engine command, and its projection onto the limits.

The functions take an array namespace ``o`` (:data:`hev_sim.model.maps.NUMPY_OPS` or
:data:`hev_sim.model.maps.SCALAR_OPS`) and a bundle of component instances ``parts`` (see
:class:`hev_sim.model.powertrain.Powertrain`) and pass the operating point around as a dict of arrays
(speeds rad/s, torques Nm, powers W). The projection order and the flags are described in
:mod:`hev_sim.model.powertrain`; :class:`Limit` names the bits.
"""
from __future__ import annotations

import enum

import numpy as np


class Limit(enum.IntFlag):
    """Bits of ``StepResult.limit_flags``: which bound changed the command this step."""

    NONE = 0
    ENGINE_POWER = 1
    MG1_SPEED = 2
    MG1_TORQUE = 4
    MG2_TORQUE = 8
    MG2_POWER = 16
    BATT_POWER = 32
    BATT_CURRENT = 64
    SOC_LOW = 128
    SOC_HIGH = 256


_EPS_SPEED = 1e-6
"""Ring speeds below this (rad/s) count as standstill (no MG2 power path), rad/s."""
_ENGINE_TOL_REL = 0.01
"""Engine corrections stop once the bus power is within this fraction of its bound (+ _ENGINE_TOL_W);
the remainder is absorbed exactly by MG2 / the brake (or the engine torque at standstill)."""
_ENGINE_TOL_W = 50.0
"""Absolute part of the engine-correction tolerance, W."""
_TINY_POWER_W = 1e-9
"""MG2 shaft power below which the first engine correction assumes slope −1 bus W per engine W, W."""
_SLOPE_MIN, _SLOPE_MAX = -2.0, -0.3
"""Bounds on the slope dP_bus/dP_eng used by the engine corrections, – (a bus watt per engine watt)."""
_RING_KEYS = ("w_ring", "t_ring", "w_lo", "w_hi", "t2_cap", "plateau", "moving")
"""Operating-point entries fixed by the cycle (unchanged by engine corrections)."""
_UNCHANGED_KEYS = frozenset(_RING_KEYS + ("allowed", "p_wheel", "p_in", "p_road", "limit_flags"))
"""Entries the battery projection never changes (not merged back)."""
_SUBSET_SKIP = frozenset(("p_wheel", "p_in", "p_road", "limit_flags"))
"""Entries the battery projection neither reads nor changes (not gathered for the subset)."""
_BATT_KIND_MAX = (Limit.BATT_POWER, Limit.BATT_CURRENT, Limit.SOC_LOW, Limit.BATT_POWER)
"""Flag per ``kind_max`` of Battery.power_limits: power, current, SoC window, Voc²/4R."""
_BATT_KIND_MIN = (Limit.BATT_POWER, Limit.BATT_CURRENT, Limit.SOC_HIGH)
"""Flag per ``kind_min`` of Battery.power_limits: power, current, SoC window."""
_KIND_BIT_ARRAYS = {t: np.array([int(b) for b in t], dtype=np.int64) for t in (_BATT_KIND_MAX, _BATT_KIND_MIN)}
"""The kind → bit tables as arrays (one gather per lookup)."""


def drive(o, parts, p_req, on, ring, mg2_at_ring=None, brake=True):
    """Engine point, gear, MG1 and MG2 for an engine power request (no battery limits).

    Args:
        ring: dict of the ring-side quantities fixed by the cycle (w_ring, t_ring, the engine
            speed band w_lo/w_hi allowed by MG1, MG2's torque cap t2_cap and plateau flag).
        mg2_at_ring: ``parts.mg2.speed_part(o, ring["w_ring"])`` if the caller has it (same result).
        brake: also compute the brake and unmet powers (an intermediate projection pass, whose
            point is superseded, leaves them to :func:`_finish_brake`).

    Returns:
        dict of the operating point (speeds rad/s, torques Nm, powers W, flags); includes ring.
    """
    eng, gear, mg1, mg2 = parts.engine, parts.gear, parts.mg1, parts.mg2
    w_ring, t_ring, t2_cap = ring["w_ring"], ring["t_ring"], ring["t2_cap"]
    w_target = o.where(on, eng.optimal_speed(o, p_req), 0.0)
    w_e = o.clip(w_target, ring["w_lo"], ring["w_hi"])
    flags = o.where(w_e != w_target, int(Limit.MG1_SPEED), 0)
    w_s = gear.sun_speed(w_e, w_ring)
    t_eng_max = eng.torque_max(o, w_e)
    t_mg1_cap = gear.carrier_torque_max_for_sun(mg1.torque_max(o, w_s))
    t_req = o.where(on, p_req / o.maximum(w_e, _EPS_SPEED), 0.0)
    flags = flags | o.where(t_req > t_eng_max, int(Limit.ENGINE_POWER), 0)
    flags = flags | o.where(t_req > t_mg1_cap, int(Limit.MG1_TORQUE), 0)
    t_e = o.minimum(t_req, o.minimum(t_eng_max, t_mg1_cap))
    t_s = gear.sun_torque(t_e)
    p1_mech = t_s * w_s
    t2_req = t_ring - gear.ring_torque(t_e)
    moving = ring["moving"]                     # at standstill the wheel brakes hold the ring
    t2 = o.where(moving, o.clip(t2_req, -t2_cap, t2_cap), 0.0)
    mg2_bit = o.where(ring["plateau"], int(Limit.MG2_TORQUE), int(Limit.MG2_POWER))
    flags = flags | o.where(moving & (t2 != t2_req), mg2_bit, 0)
    p1_elec = mg1.electrical_power(o, w_s, t_s, p1_mech)
    p2_mech = t2 * w_ring
    p2_elec = mg2.electrical_power(o, w_ring, t2, p2_mech, mg2_at_ring)
    d = dict(ring, w_e=w_e, t_e=t_e, on=on, w_s=w_s, t_s=t_s, p1_mech=p1_mech,
             p1_elec=p1_elec, t2=t2, p2_mech=p2_mech, p2_elec=p2_elec, flags=flags,
             p_req=p_req)
    return _finish(o, parts, d, brake)


def _finish(o, parts, d, brake=True):
    """Engine and bus power, and if ``brake`` brake and unmet power, of an operating point (in place)."""
    d["power_eng_w"] = d["t_e"] * d["w_e"]
    d["power_bus_w"] = d["p1_elec"] + d["p2_elec"]
    return _finish_brake(o, parts, d) if brake else d


def _finish_brake(o, parts, d):
    """Friction-brake power (ring torque in excess) and unmet traction power, W (in place)."""
    w_ring = d["w_ring"]
    excess = d["t2"] + parts.gear.ring_torque(d["t_e"]) - d["t_ring"]
    d["power_brake_w"] = o.maximum(excess, 0.0) * w_ring
    d["power_unmet_w"] = o.maximum(-excess, 0.0) * w_ring
    return d


def _engine_correction(o, parts, d, p_lo, p_hi, prev, outside):
    """One secant step of the engine power towards the violated battery bound.

    The first step assumes each engine watt displaces one MG2 shaft watt at MG2's present
    efficiency: slope dP_bus/dP_eng = −P2_elec/P2_mech (= −1/η2 motoring, −η2 generating), kept
    within the secant's bounds; later steps use the secant through the previous point. Only
    ``outside`` vehicles move.
    """
    ep = parts.engine.params
    p_e = d["power_eng_w"]
    resid = d["power_bus_w"] - o.clip(d["power_bus_w"], p_lo, p_hi)
    p2_mech = d["p2_mech"]
    shaft = o.abs(p2_mech) > _TINY_POWER_W
    slope = o.where(shaft, -d["p2_elec"] / o.where(shaft, p2_mech, 1.0), -1.0)
    if prev is not None:
        dp = p_e - prev[0]
        moved = o.abs(dp) > _ENGINE_TOL_W
        slope = o.where(moved, (d["power_bus_w"] - prev[1]) / o.where(moved, dp, 1.0), slope)
    slope = o.clip(slope, _SLOPE_MIN, _SLOPE_MAX)
    p_new = o.clip(p_e - resid / slope, 0.0, ep.power_max_w)
    raising = resid > 0.0
    p_new = o.where(p_new < ep.power_on_min_w, o.where(raising, ep.power_on_min_w, 0.0), p_new)
    p_new = o.where(d["allowed"] & outside, p_new, d["p_req"])
    return p_new, p_new >= ep.power_on_min_w


def project_battery(o, parts, d, soc, dt_s, tables=None):
    """Bring the DC-bus power within the battery limits (see module docstring, step 5)."""
    p_lo, p_hi, k_lo, k_hi = parts.battery.power_limits(o, soc, dt_s, tables)
    over0, under0 = d["power_bus_w"] > p_hi, d["power_bus_w"] < p_lo
    viol = over0 | under0
    if o.any(viol):
        need = {k: v for k, v in d.items() if k not in _SUBSET_SKIP}
        sub, idx = o.select({**need, "p_lo": p_lo, "p_hi": p_hi}, viol)
        sub = _project_subset(o, parts, sub)
        changed = [k for k in d if k not in _UNCHANGED_KEYS]
        d = {**d, **o.merge({k: d[k] for k in changed}, {k: sub[k] for k in changed}, idx)}
    hi_bits = _kind_bits(o, k_hi, _BATT_KIND_MAX)
    lo_bits = _kind_bits(o, k_lo, _BATT_KIND_MIN)
    d["flags"] = d["flags"] | o.where(over0, hi_bits, 0) | o.where(under0, lo_bits, 0)
    return d


def _project_subset(o, parts, d):
    """Engine corrections, then the exact residual step, for vehicles violating a battery bound."""
    p_lo, p_hi, prev, at_ring, stale = d["p_lo"], d["p_hi"], None, None, False
    tol_hi = p_hi + _ENGINE_TOL_REL * o.abs(p_hi) + _ENGINE_TOL_W
    tol_lo = p_lo - _ENGINE_TOL_REL * o.abs(p_lo) - _ENGINE_TOL_W
    for _ in range(parts.params.projection_iterations):
        outside = (d["power_bus_w"] > tol_hi) | (d["power_bus_w"] < tol_lo)
        if not o.any(outside):
            break
        p_new, on_new = _engine_correction(o, parts, d, p_lo, p_hi, prev, outside)
        if not o.any(p_new != d["p_req"]):
            break                                   # the engine cannot help any further
        prev = (d["power_eng_w"], d["power_bus_w"])
        keep = {k: d[k] for k in ("allowed", "p_lo", "p_hi")}
        flags = d["flags"]
        if at_ring is None:                         # MG2's speed, hence its map column, stays put
            at_ring = parts.mg2.speed_part(o, d["w_ring"])
        d = drive(o, parts, p_new, on_new, {k: d[k] for k in _RING_KEYS}, at_ring, brake=False)
        d.update(keep, flags=flags | d["flags"])
        stale = True                                # brake/unmet not yet computed for this point
    target = o.clip(d["power_bus_w"], p_lo, p_hi)
    if o.any(target != d["power_bus_w"]):
        return _absorb_residual(o, parts, d, target)  # recomputes brake/unmet
    return _finish_brake(o, parts, d) if stale else d


def _kind_bits(o, kind, table):
    """Map a limit-kind code (0, 1, …) to its Limit bit via ``table``."""
    return int(table[kind]) if o.is_scalar else _KIND_BIT_ARRAYS[table].take(kind)


def _absorb_residual(o, parts, d, target):
    """Exact last step: MG2 gives up traction/regeneration; at standstill the engine torque drops."""
    viol = target != d["power_bus_w"]
    moving = d["moving"]
    mg2_path = viol & moving
    p2_elec = o.where(mg2_path, target - d["p1_elec"], d["p2_elec"])
    if o.any(mg2_path):
        d["t2"] = _machine_torque(o, parts.mg2, mg2_path, d["w_ring"], p2_elec, d["t2"],
                                  d["p2_elec"], d["t2_cap"])
    d["p2_mech"] = d["t2"] * d["w_ring"]
    d["p2_elec"] = o.where(mg2_path, p2_elec, d["p2_elec"])
    still = viol & o.logical_not(moving) & (d["w_e"] > 0.0)
    if o.any(still):
        t_s_cap = o.abs(parts.gear.sun_torque(d["t_e"]))       # MG1 may only reduce its reaction
        t_s = _machine_torque(o, parts.mg1, still, d["w_s"], target - d["p2_elec"], d["t_s"],
                              d["p1_elec"], t_s_cap)
        t_e = o.maximum(-t_s * d["w_s"] / o.maximum(d["w_e"], _EPS_SPEED), 0.0)
        d["t_e"] = o.where(still, t_e, d["t_e"])
    d["t_s"] = parts.gear.sun_torque(d["t_e"])
    d["p1_mech"] = d["t_s"] * d["w_s"]
    d["p1_elec"] = o.where(still, target - d["p2_elec"], d["p1_elec"])
    return _finish(o, parts, d)


def _machine_torque(o, mg, mask, speed, power_elec_w, torque, power_elec_now_w, cap):
    """Torque drawing ``power_elec_w`` where ``mask`` holds (the rest keep ``torque``), Nm.

    The secant of :meth:`MotorGenerator.torque_for_electrical_power` runs on the gathered subset.
    """
    sub, idx = o.select(dict(w=speed, p=power_elec_w, t=torque, pn=power_elec_now_w, cap=cap), mask)
    t = mg.torque_for_electrical_power(o, sub["w"], sub["p"], sub["t"], sub["pn"], sub["cap"])
    return o.merge({"t": torque}, {"t": t}, idx)["t"]


def drive_from_command(o, parts, speed_mps, accel_mps2, power_eng_cmd_w, grade_rad):
    """Wheel demand + command clipping + drive evaluation (no battery); returns a dict."""
    t_w, w_w, p_in, p_road = parts.body.wheel_demand(o, speed_mps, accel_mps2, grade_rad)
    k = parts.gear.params.final_drive_ratio
    w_ring, t_ring = w_w * k, t_w / k
    ep = parts.engine.params
    flags = o.where((power_eng_cmd_w > ep.power_max_w) | (power_eng_cmd_w < 0.0), int(Limit.ENGINE_POWER), 0)
    p_cmd = o.clip(power_eng_cmd_w, 0.0, ep.power_max_w)
    allowed = o.logical_not(t_ring < 0.0) if parts.params.engine_off_when_braking else (t_ring == t_ring)
    on = (p_cmd >= ep.power_on_min_w) & allowed
    w_lo, w_hi = parts.gear.carrier_speed_bounds(o, w_ring, parts.mg1.params.speed_max_rad_s)
    t2_cap = parts.mg2.torque_max(o, w_ring)
    plateau = t2_cap >= parts.mg2.params.torque_max_nm * (1.0 - 1e-9)
    ring = dict(w_ring=w_ring, t_ring=t_ring, w_lo=w_lo, w_hi=w_hi, t2_cap=t2_cap, plateau=plateau,
                moving=w_ring > _EPS_SPEED)
    d = drive(o, parts, o.where(on, p_cmd, 0.0), on, ring)
    d.update(flags=d["flags"] | flags, allowed=allowed, p_wheel=p_in + p_road, p_in=p_in, p_road=p_road)
    d["limit_flags"] = d["flags"]
    return d


def fuel_rate(o, parts, d):
    """Fuel mass flow of an operating point, g/s (0 when the engine is not fuelled)."""
    return o.where(d["on"], parts.engine.fuel_rate(o, d["w_e"], d["t_e"]), 0.0)
