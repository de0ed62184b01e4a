"""The power-split Prius powertrain: composes the components and projects commands onto the limits.

Backward-facing, one step of ``dt_s``: the cycle's speed and acceleration fix the wheel demand, the
command is the engine brake power, MG2 and the battery supply the rest. The command is projected
onto the feasible set, in this order (each bound that acts sets a :class:`~hev_sim.model.operating_point.Limit` bit):

1. engine power clipped to [0, P_max] (ENGINE_POWER); below ``power_on_min_w`` — or while braking,
   if ``engine_off_when_braking`` — the engine is off;
2. engine speed on the best-efficiency line, moved into the band that keeps |ω_MG1| ≤ ω_max
   (MG1_SPEED; an off engine is spun, unfuelled, when the vehicle is too fast for MG1);
3. engine torque capped by its envelope (ENGINE_POWER) and by MG1's reaction torque (MG1_TORQUE);
4. MG2 torque clipped to its envelope (MG2_TORQUE at the torque plateau, MG2_POWER above base
   speed): traction beyond it is ``power_unmet_w``, braking beyond it goes to the friction brake;
5. battery power within [P_min, P_max] of :meth:`Battery.power_limits` (BATT_POWER, BATT_CURRENT,
   SOC_LOW, SOC_HIGH): first the engine power is corrected (secant iterations), then MG2 gives up
   traction (unmet) or regeneration (friction brake); at standstill the engine torque is reduced.

Energy identity per step (exact up to rounding; see tests/test_sim_energy.py):
``power_fuel_w + power_batt_chem_w = power_loss_eng_w + power_loss_mg1_w + power_loss_mg2_w
+ power_loss_batt_w + power_brake_w + power_wheel_w − power_unmet_w``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from hev_sim.model.battery import Battery
from hev_sim.model.engine import Engine
from hev_sim.model.maps import NUMPY_OPS, SCALAR_OPS
from hev_sim.model.motor_generator import MotorGenerator, efficiency_from_powers
from hev_sim.model.operating_point import drive_from_command, fuel_rate, project_battery
from hev_sim.model.params import PriusParams, prius
from hev_sim.model.planetary_gear import PlanetaryGear
from hev_sim.model.vehicle_body import VehicleBody

__all__ = ["Powertrain", "StepResult"]


@dataclass(frozen=True)
class StepResult:
    """One step for N vehicles; every field an array of the inputs' broadcast shape."""

    soc_next: np.ndarray
    """State of charge after the step, –."""
    fuel_rate_g_s: np.ndarray
    """Fuel mass flow, g/s."""
    fuel_g: np.ndarray
    """Fuel burnt during the step, g."""
    power_batt_w: np.ndarray
    """Battery terminal power, W (positive = discharging)."""
    current_batt_a: np.ndarray
    """Battery current, A (positive = discharging)."""
    voltage_batt_v: np.ndarray
    """Battery terminal voltage, V."""
    power_eng_w: np.ndarray
    """Engine brake power applied (after projection), W."""
    speed_eng_rad_s: np.ndarray
    """Engine (carrier) speed, rad/s."""
    torque_eng_nm: np.ndarray
    """Engine brake torque, Nm."""
    eng_on: np.ndarray
    """Engine fuelled (bool)."""
    speed_mg1_rad_s: np.ndarray
    """MG1 (sun) speed, rad/s."""
    torque_mg1_nm: np.ndarray
    """MG1 torque, Nm (positive along positive sun speed)."""
    power_mg1_elec_w: np.ndarray
    """MG1 DC-bus power, W (positive = motoring)."""
    speed_mg2_rad_s: np.ndarray
    """MG2 (ring) speed, rad/s."""
    torque_mg2_nm: np.ndarray
    """MG2 torque, Nm (positive = traction)."""
    power_mg2_elec_w: np.ndarray
    """MG2 DC-bus power, W (positive = motoring)."""
    eff_eng: np.ndarray
    """Engine brake efficiency, – (0 when off)."""
    eff_mg1: np.ndarray
    """MG1 efficiency from its powers, – (P_mech/P_elec motoring, P_elec/P_mech generating, else 0)."""
    eff_mg2: np.ndarray
    """MG2 efficiency from its powers, – (as eff_mg1)."""
    power_wheel_w: np.ndarray
    """Wheel power demanded by the cycle, W (positive = traction)."""
    power_brake_w: np.ndarray
    """Friction-brake power, W (≥ 0)."""
    power_unmet_w: np.ndarray
    """Traction power demanded but not delivered, W (≥ 0)."""
    limit_flags: np.ndarray
    """Bits of :class:`Limit` that acted (int)."""
    power_eng_cmd_w: np.ndarray
    """Engine power command as received, W."""
    power_fuel_w: np.ndarray
    """Fuel chemical power, fuel rate × LHV, W."""
    power_batt_chem_w: np.ndarray
    """Rate of decrease of stored battery energy, W (positive = discharging)."""
    power_loss_eng_w: np.ndarray
    """Engine loss, fuel power − brake power, W."""
    power_loss_mg1_w: np.ndarray
    """MG1 + inverter loss, P_elec − P_mech, W (≥ 0; the loss map at the operating point)."""
    power_loss_mg2_w: np.ndarray
    """MG2 + inverter loss, P_elec − P_mech, W (≥ 0; the loss map at the operating point)."""
    power_loss_batt_w: np.ndarray
    """Battery internal loss (I²R and coulombic), W (≥ 0)."""
    power_road_load_w: np.ndarray
    """Rolling + aerodynamic + grade power, W."""
    power_inertia_w: np.ndarray
    """m·a·v, W."""
    power_bus_demand_w: np.ndarray
    """DC-bus power the command asked for before the battery limits, W."""


_FIELDS = tuple(f.name for f in fields(StepResult))


def _result(values) -> StepResult:
    """Build a StepResult without the 34-argument frozen __init__ (hot path; same fields)."""
    r = object.__new__(StepResult)
    r.__dict__.update(zip(_FIELDS, values))
    return r


_I_ENG_ON, _I_FLAGS = _FIELDS.index("eng_on"), _FIELDS.index("limit_flags")


@dataclass(frozen=True)
class _Parts:
    """Component instances the core functions operate on."""

    body: VehicleBody
    gear: PlanetaryGear
    engine: Engine
    mg1: MotorGenerator
    mg2: MotorGenerator
    battery: Battery
    params: PriusParams


class Powertrain:
    """Vectorised Prius powertrain; ``step`` accepts scalars or arrays of any broadcast shape."""

    def __init__(self, params: PriusParams | None = None):
        self.params = params = params if params is not None else prius()
        self.body = VehicleBody(params.body)
        self.gear = PlanetaryGear(params.gear)
        self.engine = Engine(params.engine)
        self.mg1 = MotorGenerator(params.mg1)
        self.mg2 = MotorGenerator(params.mg2)
        self.battery = Battery(params.battery)
        self._parts = _Parts(self.body, self.gear, self.engine, self.mg1, self.mg2, self.battery, params)

    def step(self, speed_mps, accel_mps2, power_eng_cmd_w, soc, dt_s: float = 1.0,
             grade_rad=0.0) -> StepResult:
        """Advance N vehicles by one step.

        Args:
            speed_mps: vehicle speed ≥ 0, m/s.
            accel_mps2: acceleration over the step, m/s².
            power_eng_cmd_w: engine brake-power command, W (projected onto the limits).
            soc: battery state of charge at the start of the step, – (0–1).
            dt_s: step length, s.
            grade_rad: road grade, rad (uphill positive).

        Returns:
            StepResult with arrays of the inputs' broadcast shape (numpy scalars for scalars).
        """
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0 (got {dt_s!r})")
        args = (speed_mps, accel_mps2, power_eng_cmd_w, soc, grade_rad)
        if all(np.ndim(a) == 0 for a in args):
            out = self._scalar(*args, dt_s)
            vals = list(map(np.float64, out))
            vals[_I_ENG_ON], vals[_I_FLAGS] = np.bool_(out[_I_ENG_ON]), np.int64(out[_I_FLAGS])
            return _result(vals)
        scalar_grade = np.ndim(grade_rad) == 0
        if scalar_grade:                            # one grade for all: kept a scalar (no cos/sin of N)
            arrs, grade = _broadcast(args[:4]), float(grade_rad)
        else:
            *arrs, grade = _broadcast(args)
        shape = arrs[0].shape
        if arrs[0].size == 1:                       # one vehicle in an array: the fast scalar path
            out = self._scalar(*(a.reshape(-1)[0] for a in arrs), grade if scalar_grade else grade.reshape(-1)[0],
                               dt_s)
            block = np.array(out, dtype=float).reshape((len(out),) + shape)
            vals = list(block)
            vals[_I_ENG_ON], vals[_I_FLAGS] = block[_I_ENG_ON] != 0, block[_I_FLAGS].astype(np.int64)
            return _result(vals)
        v, a, p, s = arrs
        total = v.sum() + a.sum() + p.sum() + s.sum() + (grade if scalar_grade else grade.sum())
        if not (v.min() >= 0.0 and s.min() >= 0.0 and s.max() <= 1.0 and np.isfinite(total)):
            _check_inputs(v, a, p, s, grade)
        flat = [x.reshape(-1) for x in arrs]
        out = _physics(NUMPY_OPS, self._parts, *flat, float(dt_s), grade if scalar_grade else grade.reshape(-1))
        return _result(out if len(shape) == 1 else [x.reshape(shape) for x in out])

    def _scalar(self, speed_mps, accel_mps2, power_eng_cmd_w, soc, grade_rad, dt_s) -> tuple:
        """One vehicle through the scalar namespace; raw outputs in StepResult field order."""
        v, a, p, s, g = float(speed_mps), float(accel_mps2), float(power_eng_cmd_w), float(soc), float(grade_rad)
        if not (v >= 0.0 and 0.0 <= s <= 1.0 and math.isfinite(a + p + g + v)):
            _check_inputs(v, a, p, s, g)
        return _physics(SCALAR_OPS, self._parts, v, a, p, s, float(dt_s), g)

    def electrical_demand(self, speed_mps, accel_mps2, power_eng_cmd_w, grade_rad=0.0):
        """SoC-independent part of a step: DC-bus power and fuel for an engine command.

        Battery limits are *not* applied (they depend on SoC); combine with
        ``Battery.power_limits`` / ``Battery.step`` (e.g. dynamic programming over a SoC grid).

        Returns:
            dict of arrays: power_bus_w (positive = battery discharging), fuel_rate_g_s,
            power_eng_w, power_brake_w, power_unmet_w, limit_flags.
        """
        arrs = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                     for a in (speed_mps, accel_mps2, power_eng_cmd_w, grade_rad)))
        d = drive_from_command(NUMPY_OPS, self._parts, *(a.reshape(-1) for a in arrs))
        d["fuel_rate_g_s"] = fuel_rate(NUMPY_OPS, self._parts, d)
        keys = ("power_bus_w", "fuel_rate_g_s", "power_eng_w", "power_brake_w", "power_unmet_w", "limit_flags")
        return {k: d[k].reshape(arrs[0].shape) for k in keys}


def _broadcast(args) -> list:
    """Float arrays of the step inputs in their broadcast shape (views; no copy if already so)."""
    arrs = [np.asarray(a, dtype=float) for a in args]
    shape = arrs[0].shape
    if all(x.shape == shape for x in arrs):
        return arrs
    return np.broadcast_arrays(*arrs)


def _check_inputs(speed_mps, accel_mps2, power_eng_cmd_w, soc, grade_rad) -> None:
    """Raise a ValueError naming the first bad step input and the fix."""
    named = dict(speed_mps=speed_mps, accel_mps2=accel_mps2, power_eng_cmd_w=power_eng_cmd_w,
                 soc=soc, grade_rad=grade_rad)
    for name, x in named.items():
        if not np.all(np.isfinite(x)):
            raise ValueError(f"step input {name} has NaN/inf values; pass finite numbers")
    if np.any(np.asarray(speed_mps) < 0):
        raise ValueError("step input speed_mps must be ≥ 0 (the model drives forwards only)")
    if np.any((np.asarray(soc) < 0) | (np.asarray(soc) > 1)):
        raise ValueError("step input soc must lie in [0, 1] (a fraction, not %)")


def _physics(o, parts, speed_mps, accel_mps2, power_eng_cmd_w, soc, dt_s, grade_rad):
    """The whole step over namespace o; returns values in StepResult field order."""
    d = drive_from_command(o, parts, speed_mps, accel_mps2, power_eng_cmd_w, grade_rad)
    p_bus_demand = d["power_bus_w"]
    tables = parts.battery.tables(o, soc)
    d = project_battery(o, parts, d, soc, dt_s, tables)
    p_batt = d["p1_elec"] + d["p2_elec"]
    current, voltage, chem, soc_next = parts.battery.step(o, p_batt, soc, dt_s, tables)
    lhv = parts.engine.params.fuel_lhv_j_g
    fuel = fuel_rate(o, parts, d)
    p_fuel = fuel * lhv
    p_e = d["power_eng_w"]
    eff_eng = o.where(fuel > 0.0, p_e / o.maximum(p_fuel, 1e-12), 0.0)
    return (soc_next, fuel, fuel * dt_s, p_batt, current, voltage, p_e, d["w_e"], d["t_e"], d["on"],
            d["w_s"], d["t_s"], d["p1_elec"], d["w_ring"], d["t2"], d["p2_elec"], eff_eng,
            efficiency_from_powers(o, d["p1_mech"], d["p1_elec"]),
            efficiency_from_powers(o, d["p2_mech"], d["p2_elec"]), d["p_wheel"], d["power_brake_w"], d["power_unmet_w"],
            d["flags"], power_eng_cmd_w, p_fuel, chem, p_fuel - p_e, d["p1_elec"] - d["p1_mech"],
            d["p2_elec"] - d["p2_mech"], chem - p_batt, d["p_road"], d["p_in"], p_bus_demand)
