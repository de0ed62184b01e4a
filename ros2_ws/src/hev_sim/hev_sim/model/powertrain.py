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
from dataclasses import dataclass
from typing import Callable

import numpy as np

from hev_sim.model.battery import Battery
from hev_sim.model.engine import Engine
from hev_sim.model.maps import NUMPY_OPS, SCALAR_OPS
from hev_sim.model.motor_generator import MotorGenerator, efficiency_from_powers
from hev_sim.model.operating_point import drive_from_command, fuel_rate, project_battery
from hev_sim.model.params import PriusParams, prius
from hev_sim.model.planetary_gear import PlanetaryGear
from hev_sim.model.states import BatteryState, BodyState, BusDemand, EngineState, MachineState, StepResult
from hev_sim.model.vehicle_body import VehicleBody

__all__ = ["Powertrain", "StepResult"]
"""StepResult is defined in :mod:`hev_sim.model.states` with the component states."""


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
            return self._scalar(*args, dt_s, _NUMPY_SCALARS)
        scalar_grade = np.ndim(grade_rad) == 0
        if scalar_grade:                            # one grade for all: kept a scalar (no cos/sin of N)
            arrs, grade = _broadcast(args[:4]), float(grade_rad)
        else:
            *arrs, grade = _broadcast(args)
        shape = arrs[0].shape
        if arrs[0].size == 1:                       # one vehicle in an array: the fast scalar path
            return self._scalar(*(a.reshape(-1)[0] for a in arrs), grade if scalar_grade else grade.reshape(-1)[0],
                                dt_s, _Leaves.shaped(shape))
        v, a, p, s = arrs
        total = v.sum() + a.sum() + p.sum() + s.sum() + (grade if scalar_grade else grade.sum())
        if not (v.min() >= 0.0 and s.min() >= 0.0 and s.max() <= 1.0 and np.isfinite(total)):
            _check_inputs(v, a, p, s, grade)
        flat = [x.reshape(-1) for x in arrs]
        leaves = _AS_IS if len(shape) == 1 else _Leaves.reshaped(shape)
        return _physics(NUMPY_OPS, self._parts, *flat, float(dt_s), grade if scalar_grade else grade.reshape(-1),
                        leaves)

    def _scalar(self, speed_mps, accel_mps2, power_eng_cmd_w, soc, grade_rad, dt_s, leaves) -> StepResult:
        """One vehicle through the scalar namespace; ``leaves`` converts its values."""
        v, a, p, s, g = float(speed_mps), float(accel_mps2), float(power_eng_cmd_w), float(soc), float(grade_rad)
        if not (v >= 0.0 and 0.0 <= s <= 1.0 and math.isfinite(a + p + g + v)):
            _check_inputs(v, a, p, s, g)
        return _physics(SCALAR_OPS, self._parts, v, a, p, s, float(dt_s), g, leaves)

    def electrical_demand(self, speed_mps, accel_mps2, power_eng_cmd_w, grade_rad=0.0) -> BusDemand:
        """SoC-independent part of a step: DC-bus power and fuel for an engine command.

        Battery limits are *not* applied (they depend on SoC); combine with
        ``Battery.power_limits`` / ``Battery.step`` (e.g. dynamic programming over a SoC grid).

        Returns:
            :class:`~hev_sim.model.states.BusDemand` of arrays of the inputs' broadcast shape.
        """
        arrs = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                     for a in (speed_mps, accel_mps2, power_eng_cmd_w, grade_rad)))
        op = drive_from_command(NUMPY_OPS, self._parts, *(a.reshape(-1) for a in arrs))
        shape = arrs[0].shape
        return BusDemand(power_bus_w=op.power_bus_w.reshape(shape),
                         fuel_rate_g_s=fuel_rate(NUMPY_OPS, self._parts, op).reshape(shape),
                         power_eng_w=op.power_eng_w.reshape(shape),
                         power_brake_w=op.power_brake_w.reshape(shape),
                         power_unmet_w=op.power_unmet_w.reshape(shape),
                         limit_flags=op.limit_flags.reshape(shape))


def _same(x):
    """The value unchanged."""
    return x


@dataclass(frozen=True)
class _Leaves:
    """How :func:`_physics` turns its raw values into the StepResult's: floats, ``eng_on``, flags."""

    num: Callable = _same
    """Applied to every float quantity."""
    flag: Callable = _same
    """Applied to ``engine.on`` (bool)."""
    bits: Callable = _same
    """Applied to ``limit_flags`` (int)."""

    @staticmethod
    def shaped(shape) -> "_Leaves":
        """Scalar values → arrays of ``shape`` (float64; bool ``eng_on``; int64 flags)."""
        def num(x):
            return np.array(x, dtype=float).reshape(shape)
        return _Leaves(num, lambda x: num(x) != 0, lambda x: num(x).astype(np.int64))

    @staticmethod
    def reshaped(shape) -> "_Leaves":
        """Flat arrays → arrays of ``shape``."""
        def num(x):
            return x.reshape(shape)
        return _Leaves(num, num, num)


_AS_IS = _Leaves()
"""Flat arrays for a flat batch: the values as computed."""
_NUMPY_SCALARS = _Leaves(np.float64, np.bool_, np.int64)
"""One vehicle from scalars: numpy scalars."""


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


def _physics(o, parts, speed_mps, accel_mps2, power_eng_cmd_w, soc, dt_s, grade_rad,
             leaves: _Leaves = _AS_IS) -> StepResult:
    """The whole step over namespace o; ``leaves`` converts each value of the result."""
    op = drive_from_command(o, parts, speed_mps, accel_mps2, power_eng_cmd_w, grade_rad)
    p_bus_demand = op.power_bus_w
    tables = parts.battery.tables(o, soc)
    op = project_battery(o, parts, op, soc, dt_s, tables)
    p1_elec, p1_mech = op.power_mg1_elec_w, op.power_mg1_mech_w
    p2_elec, p2_mech = op.power_mg2_elec_w, op.power_mg2_mech_w
    b = parts.battery.step(o, p1_elec + p2_elec, soc, dt_s, tables)
    fuel = fuel_rate(o, parts, op)
    p_fuel = fuel * parts.engine.params.fuel_lhv_j_g
    p_e = op.power_eng_w
    f = leaves.num
    engine = EngineState(speed_rad_s=f(op.speed_eng_rad_s), torque_nm=f(op.torque_eng_nm), power_w=f(p_e),
                         power_cmd_w=f(power_eng_cmd_w), on=leaves.flag(op.eng_on),
                         fuel_rate_g_s=f(fuel), fuel_g=f(fuel * dt_s), power_fuel_w=f(p_fuel),
                         power_loss_w=f(p_fuel - p_e),
                         eff=f(o.where(fuel > 0.0, p_e / o.maximum(p_fuel, 1e-12), 0.0)))
    mg1 = MachineState(speed_rad_s=f(op.speed_mg1_rad_s), torque_nm=f(op.torque_mg1_nm),
                       power_elec_w=f(p1_elec), power_loss_w=f(p1_elec - p1_mech),
                       eff=f(efficiency_from_powers(o, p1_mech, p1_elec)))
    mg2 = MachineState(speed_rad_s=f(op.ring.speed_rad_s), torque_nm=f(op.torque_mg2_nm),
                       power_elec_w=f(p2_elec), power_loss_w=f(p2_elec - p2_mech),
                       eff=f(efficiency_from_powers(o, p2_mech, p2_elec)))
    battery = BatteryState(soc_next=f(b.soc_next), power_w=f(b.power_w), current_a=f(b.current_a),
                           voltage_v=f(b.voltage_v), power_chem_w=f(b.power_chem_w),
                           power_loss_w=f(b.power_loss_w))
    w = op.wheel
    body = BodyState(power_wheel_w=f(w.power_wheel_w), power_inertia_w=f(w.power_inertia_w),
                     power_road_load_w=f(w.power_road_load_w), power_brake_w=f(op.power_brake_w),
                     power_unmet_w=f(op.power_unmet_w))
    return StepResult(engine=engine, mg1=mg1, mg2=mg2, battery=battery, body=body,
                      limit_flags=leaves.bits(op.limit_flags), power_bus_demand_w=f(p_bus_demand))
