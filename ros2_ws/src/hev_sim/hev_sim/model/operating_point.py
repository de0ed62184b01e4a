"""Operating point of the power split for an engine command, and its projection onto the limits.

The functions take an array namespace ``o`` (:data:`hev_sim.model.maps.NUMPY_OPS` or
:data:`hev_sim.model.maps.SCALAR_OPS`) and a bundle of component instances ``parts`` (see
:class:`hev_sim.model.powertrain.Powertrain`) and pass the operating point around as an
:class:`~hev_sim.model.states.OperatingPoint` whose cycle-fixed ring side is a
:class:`~hev_sim.model.states.RingDemand` (speeds rad/s, torques Nm, powers W). The battery
projection gathers the vehicles that violate a bound, corrects them, and writes back exactly the
point's own fields (:data:`~hev_sim.model.states.POINT_FIELDS`); the ring side and the wheel
demand are never changed. The projection order and the flags are described in
:mod:`hev_sim.model.powertrain`; :class:`Limit` names the bits.
"""
from __future__ import annotations

import enum

import numpy as np

from hev_sim.model.states import POINT_FIELDS, RING_FIELDS, OperatingPoint, RingDemand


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
_BATT_KIND_MAX = (Limit.BATT_POWER, Limit.BATT_CURRENT, Limit.SOC_LOW, Limit.BATT_POWER)
"""Flag per ``kind_max`` of Battery.power_limits: power, current, SoC window, Voc²/4R."""
_BATT_KIND_MIN = (Limit.BATT_POWER, Limit.BATT_CURRENT, Limit.SOC_HIGH)
"""Flag per ``kind_min`` of Battery.power_limits: power, current, SoC window."""
_KIND_BIT_ARRAYS = {t: np.array([int(b) for b in t], dtype=np.int64) for t in (_BATT_KIND_MAX, _BATT_KIND_MIN)}
"""The kind → bit tables as arrays (one gather per lookup)."""


def drive(o, parts, p_req, on, ring: RingDemand, mg2_at_ring=None, brake=True) -> OperatingPoint:
    """Engine point, gear, MG1 and MG2 for an engine power request (no battery limits).

    Args:
        ring: the ring side fixed by the cycle (ring speed and torque, the engine speed band
            allowed by MG1, MG2's torque cap and plateau flag).
        mg2_at_ring: ``parts.mg2.speed_part(o, ring.speed_rad_s)`` if the caller has it (same result).
        brake: also compute the brake and unmet powers (an intermediate projection pass, whose
            point is superseded, leaves them to :func:`_finish_brake`).

    Returns:
        The operating point (speeds rad/s, torques Nm, powers W, flags) on ``ring``.
    """
    eng, gear, mg1, mg2 = parts.engine, parts.gear, parts.mg1, parts.mg2
    w_ring, t_ring, t2_cap = ring.speed_rad_s, ring.torque_nm, ring.torque_mg2_max_nm
    w_target = o.where(on, eng.optimal_speed(o, p_req), 0.0)
    w_e = o.clip(w_target, ring.speed_eng_min_rad_s, ring.speed_eng_max_rad_s)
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
    moving = ring.moving                        # at standstill the wheel brakes hold the ring
    t2 = o.where(moving, o.clip(t2_req, -t2_cap, t2_cap), 0.0)
    mg2_bit = o.where(ring.mg2_plateau, int(Limit.MG2_TORQUE), int(Limit.MG2_POWER))
    flags = flags | o.where(moving & (t2 != t2_req), mg2_bit, 0)
    p1_elec = mg1.electrical_power(o, w_s, t_s, p1_mech)
    p2_mech = t2 * w_ring
    p2_elec = mg2.electrical_power(o, w_ring, t2, p2_mech, mg2_at_ring)
    op = OperatingPoint(ring=ring, power_eng_req_w=p_req, eng_on=on, speed_eng_rad_s=w_e,
                        torque_eng_nm=t_e, speed_mg1_rad_s=w_s, torque_mg1_nm=t_s,
                        power_mg1_mech_w=p1_mech, power_mg1_elec_w=p1_elec, torque_mg2_nm=t2,
                        power_mg2_mech_w=p2_mech, power_mg2_elec_w=p2_elec, limit_flags=flags,
                        power_eng_w=t_e * w_e, power_bus_w=p1_elec + p2_elec)
    return _finish_brake(o, parts, op) if brake else op


def _finish(o, parts, op: OperatingPoint) -> OperatingPoint:
    """Engine, bus, brake and unmet power of an operating point whose torques changed (in place)."""
    op.power_eng_w = op.torque_eng_nm * op.speed_eng_rad_s
    op.power_bus_w = op.power_mg1_elec_w + op.power_mg2_elec_w
    return _finish_brake(o, parts, op)


def _finish_brake(o, parts, op: OperatingPoint) -> OperatingPoint:
    """Friction-brake power (ring torque in excess) and unmet traction power, W (in place)."""
    ring = op.ring
    excess = op.torque_mg2_nm + parts.gear.ring_torque(op.torque_eng_nm) - ring.torque_nm
    op.power_brake_w = o.maximum(excess, 0.0) * ring.speed_rad_s
    op.power_unmet_w = o.maximum(-excess, 0.0) * ring.speed_rad_s
    return op


def _engine_correction(o, parts, op: OperatingPoint, p_lo, p_hi, prev, outside):
    """One secant step of the engine power towards the violated battery bound.

    The first step assumes each engine watt displaces one MG2 shaft watt at MG2's present
    efficiency: slope dP_bus/dP_eng = −P2_elec/P2_mech (= −1/η2 motoring, −η2 generating), kept
    within the secant's bounds; later steps use the secant through the previous point
    (``prev`` = its engine and bus power). Only ``outside`` vehicles move.

    Returns:
        ``(power_eng_req_w, eng_on)`` of the corrected request.
    """
    ep = parts.engine.params
    p_e, p_bus = op.power_eng_w, op.power_bus_w
    resid = p_bus - o.clip(p_bus, p_lo, p_hi)
    p2_mech = op.power_mg2_mech_w
    shaft = o.abs(p2_mech) > _TINY_POWER_W
    slope = o.where(shaft, -op.power_mg2_elec_w / o.where(shaft, p2_mech, 1.0), -1.0)
    if prev is not None:
        dp = p_e - prev[0]
        moved = o.abs(dp) > _ENGINE_TOL_W
        slope = o.where(moved, (p_bus - prev[1]) / o.where(moved, dp, 1.0), slope)
    slope = o.clip(slope, _SLOPE_MIN, _SLOPE_MAX)
    p_new = o.clip(p_e - resid / slope, 0.0, ep.power_max_w)
    raising = resid > 0.0
    p_new = o.where(p_new < ep.power_on_min_w, o.where(raising, ep.power_on_min_w, 0.0), p_new)
    p_new = o.where(op.ring.engine_allowed & outside, p_new, op.power_eng_req_w)
    return p_new, p_new >= ep.power_on_min_w


def project_battery(o, parts, op: OperatingPoint, soc, dt_s, tables=None) -> OperatingPoint:
    """Bring the DC-bus power within the battery limits (see module docstring, step 5)."""
    lim = parts.battery.power_limits(o, soc, dt_s, tables)
    p_lo, p_hi = lim.power_min_w, lim.power_max_w
    over0, under0 = op.power_bus_w > p_hi, op.power_bus_w < p_lo
    viol = over0 | under0
    if o.any(viol) and o.is_scalar:             # one vehicle: the subset is the whole point
        wheel = op.wheel
        op = _project_subset(o, parts, op, p_lo, p_hi)
        op.wheel = wheel
    elif o.any(viol):
        ring = op.ring
        full = [getattr(op, k) for k in POINT_FIELDS]
        sub, idx = o.select(full + [getattr(ring, k) for k in RING_FIELDS] + [p_lo, p_hi], viol)
        n = len(POINT_FIELDS)
        sub_ring = RingDemand(**dict(zip(RING_FIELDS, sub[n:-2], strict=True)))
        point = OperatingPoint(ring=sub_ring, **dict(zip(POINT_FIELDS, sub[:n], strict=True)))
        point = _project_subset(o, parts, point, sub[-2], sub[-1])
        merged = o.merge(full, [getattr(point, k) for k in POINT_FIELDS], idx)
        op = OperatingPoint(ring=ring, wheel=op.wheel, **dict(zip(POINT_FIELDS, merged, strict=True)))
    hi_bits = _kind_bits(o, lim.kind_max, _BATT_KIND_MAX)
    lo_bits = _kind_bits(o, lim.kind_min, _BATT_KIND_MIN)
    op.limit_flags = op.limit_flags | o.where(over0, hi_bits, 0) | o.where(under0, lo_bits, 0)
    return op


def _project_subset(o, parts, op: OperatingPoint, p_lo, p_hi) -> OperatingPoint:
    """Engine corrections, then the exact residual step, for vehicles violating a battery bound."""
    prev, at_ring, stale = None, None, False
    tol_hi = p_hi + _ENGINE_TOL_REL * o.abs(p_hi) + _ENGINE_TOL_W
    tol_lo = p_lo - _ENGINE_TOL_REL * o.abs(p_lo) - _ENGINE_TOL_W
    for _ in range(parts.params.projection_iterations):
        outside = (op.power_bus_w > tol_hi) | (op.power_bus_w < tol_lo)
        if not o.any(outside):
            break
        p_new, on_new = _engine_correction(o, parts, op, p_lo, p_hi, prev, outside)
        if not o.any(p_new != op.power_eng_req_w):
            break                                   # the engine cannot help any further
        prev = (op.power_eng_w, op.power_bus_w)
        flags = op.limit_flags
        if at_ring is None:                         # MG2's speed, hence its map column, stays put
            at_ring = parts.mg2.speed_part(o, op.ring.speed_rad_s)
        op = drive(o, parts, p_new, on_new, op.ring, at_ring, brake=False)
        op.limit_flags = flags | op.limit_flags
        stale = True                                # brake/unmet not yet computed for this point
    target = o.clip(op.power_bus_w, p_lo, p_hi)
    if o.any(target != op.power_bus_w):
        return _absorb_residual(o, parts, op, target)  # recomputes brake/unmet
    return _finish_brake(o, parts, op) if stale else op


def _kind_bits(o, kind, table):
    """Map a limit-kind code (0, 1, …) to its Limit bit via ``table``."""
    return int(table[kind]) if o.is_scalar else _KIND_BIT_ARRAYS[table].take(kind)


def _absorb_residual(o, parts, op: OperatingPoint, target) -> OperatingPoint:
    """Exact last step: MG2 gives up traction/regeneration; at standstill the engine torque drops."""
    viol = target != op.power_bus_w
    ring = op.ring
    moving = ring.moving
    mg2_path = viol & moving
    p2_elec = o.where(mg2_path, target - op.power_mg1_elec_w, op.power_mg2_elec_w)
    if o.any(mg2_path):
        op.torque_mg2_nm = _machine_torque(o, parts.mg2, mg2_path, ring.speed_rad_s, p2_elec,
                                           op.torque_mg2_nm, op.power_mg2_elec_w,
                                           ring.torque_mg2_max_nm)
    op.power_mg2_mech_w = op.torque_mg2_nm * ring.speed_rad_s
    op.power_mg2_elec_w = o.where(mg2_path, p2_elec, op.power_mg2_elec_w)
    still = viol & o.logical_not(moving) & (op.speed_eng_rad_s > 0.0)
    if o.any(still):
        t_s_cap = o.abs(parts.gear.sun_torque(op.torque_eng_nm))   # MG1 may only reduce its reaction
        t_s = _machine_torque(o, parts.mg1, still, op.speed_mg1_rad_s, target - op.power_mg2_elec_w,
                              op.torque_mg1_nm, op.power_mg1_elec_w, t_s_cap)
        t_e = o.maximum(-t_s * op.speed_mg1_rad_s / o.maximum(op.speed_eng_rad_s, _EPS_SPEED), 0.0)
        op.torque_eng_nm = o.where(still, t_e, op.torque_eng_nm)
    op.torque_mg1_nm = parts.gear.sun_torque(op.torque_eng_nm)
    op.power_mg1_mech_w = op.torque_mg1_nm * op.speed_mg1_rad_s
    op.power_mg1_elec_w = o.where(still, target - op.power_mg2_elec_w, op.power_mg1_elec_w)
    return _finish(o, parts, op)


def _machine_torque(o, mg, mask, speed, power_elec_w, torque, power_elec_now_w, cap):
    """Torque drawing ``power_elec_w`` where ``mask`` holds (the rest keep ``torque``), Nm.

    The secant of :meth:`MotorGenerator.torque_for_electrical_power` runs on the gathered subset.
    """
    (w, p, t, pn, c), idx = o.select([speed, power_elec_w, torque, power_elec_now_w, cap], mask)
    t_new = mg.torque_for_electrical_power(o, w, p, t, pn, c)
    return o.merge([torque], [t_new], idx)[0]


def drive_from_command(o, parts, speed_mps, accel_mps2, power_eng_cmd_w, grade_rad) -> OperatingPoint:
    """Wheel demand + command clipping + drive evaluation (no battery limits)."""
    wheel = parts.body.wheel_demand(o, speed_mps, accel_mps2, grade_rad)
    k = parts.gear.params.final_drive_ratio
    w_ring, t_ring = wheel.speed_wheel_rad_s * k, wheel.torque_wheel_nm / k
    ep = parts.engine.params
    flags = o.where((power_eng_cmd_w > ep.power_max_w) | (power_eng_cmd_w < 0.0), int(Limit.ENGINE_POWER), 0)
    p_cmd = o.clip(power_eng_cmd_w, 0.0, ep.power_max_w)
    allowed = o.logical_not(t_ring < 0.0) if parts.params.engine_off_when_braking else (t_ring == t_ring)
    on = (p_cmd >= ep.power_on_min_w) & allowed
    w_lo, w_hi = parts.gear.carrier_speed_bounds(o, w_ring, parts.mg1.params.speed_max_rad_s)
    t2_cap = parts.mg2.torque_max(o, w_ring)
    plateau = t2_cap >= parts.mg2.params.torque_max_nm * (1.0 - 1e-9)
    ring = RingDemand(speed_rad_s=w_ring, torque_nm=t_ring, speed_eng_min_rad_s=w_lo,
                      speed_eng_max_rad_s=w_hi, torque_mg2_max_nm=t2_cap, mg2_plateau=plateau,
                      moving=w_ring > _EPS_SPEED, engine_allowed=allowed)
    op = drive(o, parts, o.where(on, p_cmd, 0.0), on, ring)
    op.limit_flags = op.limit_flags | flags
    op.wheel = wheel
    return op


def fuel_rate(o, parts, op: OperatingPoint):
    """Fuel mass flow of an operating point, g/s (0 when the engine is not fuelled)."""
    return o.where(op.eng_on, parts.engine.fuel_rate(o, op.speed_eng_rad_s, op.torque_eng_nm), 0.0)
