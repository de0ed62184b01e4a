"""Typed per-step states of the powertrain components and the step result that holds them.

Every field carries its unit in its name and holds a numpy array (N vehicles stepped at once,
any broadcast shape) or, on the one-vehicle path, a float. The classes are keyword-only and
slotted: a missing, extra or misspelt field is a ``TypeError`` at construction and an unknown
attribute cannot be set, so a swapped value cannot pass as another quantity. They are not
frozen: a frozen ``__init__`` sets each field through ``object.__setattr__``, about three times
slower per field on the per-step hot path (see docs/architecture.md, "Typed state").

Sign conventions: battery and DC-bus powers are positive when the battery discharges; machine
torques are positive along positive shaft speed (MG2: traction); wheel power is positive in
traction. Nothing here imports another model module (a leaf of :mod:`hev_sim.model`).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from operator import attrgetter
from typing import Any

__all__ = ["BatteryLimits", "BatteryState", "BodyState", "BusDemand", "EngineState", "FLAT_FIELDS",
           "MachineState", "OperatingPoint", "RingDemand", "StepResult", "WheelDemand"]

_STATE = dict(slots=True, kw_only=True)
"""Dataclass options of the per-step states (see the module docstring)."""


@dataclass(**_STATE)
class WheelDemand:
    """What the speed trace demands at the wheels (:meth:`VehicleBody.wheel_demand`)."""

    torque_wheel_nm: Any
    """Wheel torque, Nm (positive = traction)."""
    speed_wheel_rad_s: Any
    """Wheel speed, rad/s."""
    power_inertia_w: Any
    """m·a·v, W."""
    power_road_load_w: Any
    """Rolling + aerodynamic + grade power, W."""
    power_wheel_w: Any
    """power_inertia_w + power_road_load_w, W (positive = traction)."""


@dataclass(**_STATE)
class RingDemand:
    """Ring-side quantities fixed by the cycle for one step (no engine correction changes them)."""

    speed_rad_s: Any
    """Ring (= MG2) speed, rad/s."""
    torque_nm: Any
    """Ring torque the wheels demand, Nm."""
    speed_eng_min_rad_s: Any
    """Lowest carrier speed that keeps |ω_MG1| ≤ ω_max, rad/s."""
    speed_eng_max_rad_s: Any
    """Highest carrier speed that keeps |ω_MG1| ≤ ω_max, rad/s."""
    torque_mg2_max_nm: Any
    """MG2 torque cap at the ring speed, Nm (≥ 0)."""
    mg2_plateau: Any
    """MG2 is on its torque plateau (bool; else above base speed, power-limited)."""
    moving: Any
    """Ring turning (bool); at standstill the wheel brakes hold it."""
    engine_allowed: Any
    """The engine may be fuelled this step (bool; False while braking if so configured)."""


@dataclass(**_STATE)
class OperatingPoint:
    """Power-split operating point for an engine request (:mod:`hev_sim.model.operating_point`)."""

    ring: RingDemand
    """The cycle-fixed ring side."""
    power_eng_req_w: Any
    """Engine power requested of this point, W."""
    eng_on: Any
    """Engine fuelled (bool)."""
    speed_eng_rad_s: Any
    """Engine (carrier) speed, rad/s."""
    torque_eng_nm: Any
    """Engine brake torque, Nm."""
    speed_mg1_rad_s: Any
    """MG1 (sun) speed, rad/s."""
    torque_mg1_nm: Any
    """MG1 torque, Nm."""
    power_mg1_mech_w: Any
    """MG1 shaft power, W (positive = motoring)."""
    power_mg1_elec_w: Any
    """MG1 DC-bus power, W (positive = motoring)."""
    torque_mg2_nm: Any
    """MG2 torque, Nm (positive = traction)."""
    power_mg2_mech_w: Any
    """MG2 shaft power, W."""
    power_mg2_elec_w: Any
    """MG2 DC-bus power, W (positive = motoring)."""
    limit_flags: Any
    """Bits of :class:`~hev_sim.model.operating_point.Limit` set so far (int)."""
    power_eng_w: Any
    """Engine brake power, W."""
    power_bus_w: Any
    """DC-bus power, power_mg1_elec_w + power_mg2_elec_w, W (positive = battery discharging)."""
    power_brake_w: Any = None
    """Friction-brake power, W (≥ 0; None on an intermediate point not yet finished)."""
    power_unmet_w: Any = None
    """Traction demand not delivered, W (≥ 0; None as power_brake_w)."""
    wheel: WheelDemand | None = None
    """The wheel demand (None on a subset being projected, which never reads it)."""


POINT_FIELDS = tuple(f.name for f in fields(OperatingPoint) if f.name not in ("ring", "wheel"))
"""Fields of an OperatingPoint that the battery projection may change (its arrays)."""
RING_FIELDS = tuple(f.name for f in fields(RingDemand))
"""Fields of a RingDemand."""


@dataclass(**_STATE)
class BatteryLimits:
    """Feasible terminal-power range of one step (:meth:`Battery.power_limits`)."""

    power_min_w: Any
    """Lowest terminal power, W (≤ 0: the most charging)."""
    power_max_w: Any
    """Highest terminal power, W (≥ 0: the most discharging)."""
    kind_min: Any
    """Which limit sets power_min_w: 0 power, 1 current, 2 SoC window (int)."""
    kind_max: Any
    """Which limit sets power_max_w: 0 power, 1 current, 2 SoC window, 3 Voc²/4R (int)."""


@dataclass(**_STATE)
class BatteryState:
    """The battery over one step (:meth:`Battery.step`)."""

    soc_next: Any
    """State of charge after the step, – (0–1)."""
    power_w: Any
    """Terminal power, W (positive = discharging)."""
    current_a: Any
    """Current, A (positive = discharging)."""
    voltage_v: Any
    """Terminal voltage, V."""
    power_chem_w: Any
    """Rate of decrease of stored energy, W (positive = discharging)."""
    power_loss_w: Any
    """Internal loss (I²R and coulombic), power_chem_w − power_w, W (≥ 0)."""


@dataclass(**_STATE)
class EngineState:
    """The engine over one step."""

    speed_rad_s: Any
    """Engine (carrier) speed, rad/s."""
    torque_nm: Any
    """Brake torque, Nm."""
    power_w: Any
    """Brake power applied (after projection), W."""
    power_cmd_w: Any
    """Power command as received, W."""
    on: Any
    """Fuelled (bool)."""
    fuel_rate_g_s: Any
    """Fuel mass flow, g/s."""
    fuel_g: Any
    """Fuel burnt during the step, g."""
    power_fuel_w: Any
    """Fuel chemical power, fuel rate × LHV, W."""
    power_loss_w: Any
    """power_fuel_w − power_w, W."""
    eff: Any
    """Brake efficiency, – (0 when off)."""


@dataclass(**_STATE)
class MachineState:
    """A motor-generator (MG1 on the sun, MG2 on the ring) over one step."""

    speed_rad_s: Any
    """Shaft speed, rad/s."""
    torque_nm: Any
    """Torque, Nm (positive along positive speed; MG2: traction)."""
    power_elec_w: Any
    """DC-bus power, W (positive = motoring)."""
    power_loss_w: Any
    """Machine + inverter loss, P_elec − P_mech, W (≥ 0; the loss map at the operating point)."""
    eff: Any
    """Efficiency from its powers, – (P_mech/P_elec motoring, P_elec/P_mech generating, else 0)."""


@dataclass(**_STATE)
class BodyState:
    """Wheel-side power balance of one step."""

    power_wheel_w: Any
    """Wheel power demanded by the cycle, W (positive = traction)."""
    power_inertia_w: Any
    """m·a·v, W."""
    power_road_load_w: Any
    """Rolling + aerodynamic + grade power, W."""
    power_brake_w: Any
    """Friction-brake power, W (≥ 0)."""
    power_unmet_w: Any
    """Traction power demanded but not delivered, W (≥ 0)."""


@dataclass(**_STATE)
class StepResult:
    """One :meth:`Powertrain.step` for N vehicles: the component states and the step's bookkeeping.

    The flat names of :data:`FLAT_FIELDS` (``r.soc_next``, ``r.power_batt_w``, …) read the same
    values as read-only properties.
    """

    engine: EngineState
    mg1: MachineState
    mg2: MachineState
    battery: BatteryState
    body: BodyState
    limit_flags: Any
    """Bits of :class:`~hev_sim.model.operating_point.Limit` that acted (int)."""
    power_bus_demand_w: Any
    """DC-bus power the command asked for before the battery limits, W."""


FLAT_FIELDS = {
    "soc_next": "battery.soc_next", "fuel_rate_g_s": "engine.fuel_rate_g_s",
    "fuel_g": "engine.fuel_g", "power_batt_w": "battery.power_w",
    "current_batt_a": "battery.current_a", "voltage_batt_v": "battery.voltage_v",
    "power_eng_w": "engine.power_w", "speed_eng_rad_s": "engine.speed_rad_s",
    "torque_eng_nm": "engine.torque_nm", "eng_on": "engine.on",
    "speed_mg1_rad_s": "mg1.speed_rad_s", "torque_mg1_nm": "mg1.torque_nm",
    "power_mg1_elec_w": "mg1.power_elec_w", "speed_mg2_rad_s": "mg2.speed_rad_s",
    "torque_mg2_nm": "mg2.torque_nm", "power_mg2_elec_w": "mg2.power_elec_w",
    "eff_eng": "engine.eff", "eff_mg1": "mg1.eff", "eff_mg2": "mg2.eff",
    "power_wheel_w": "body.power_wheel_w", "power_brake_w": "body.power_brake_w",
    "power_unmet_w": "body.power_unmet_w", "limit_flags": "limit_flags",
    "power_eng_cmd_w": "engine.power_cmd_w", "power_fuel_w": "engine.power_fuel_w",
    "power_batt_chem_w": "battery.power_chem_w", "power_loss_eng_w": "engine.power_loss_w",
    "power_loss_mg1_w": "mg1.power_loss_w", "power_loss_mg2_w": "mg2.power_loss_w",
    "power_loss_batt_w": "battery.power_loss_w", "power_road_load_w": "body.power_road_load_w",
    "power_inertia_w": "body.power_inertia_w", "power_bus_demand_w": "power_bus_demand_w",
}
"""Flat name of every StepResult quantity → its path in the result (the env, evaluation and
bag readers use the flat names)."""

for _name, _path in FLAT_FIELDS.items():
    if "." in _path:
        setattr(StepResult, _name, property(attrgetter(_path), doc=f"Same as ``{_path}``."))
del _name, _path


@dataclass(frozen=True, slots=True, kw_only=True)
class BusDemand:
    """SoC-independent part of a step (:meth:`Powertrain.electrical_demand`), no battery limits."""

    power_bus_w: Any
    """DC-bus power, W (positive = battery discharging)."""
    fuel_rate_g_s: Any
    """Fuel mass flow, g/s."""
    power_eng_w: Any
    """Engine brake power applied, W."""
    power_brake_w: Any
    """Friction-brake power, W (≥ 0)."""
    power_unmet_w: Any
    """Traction power demanded but not delivered, W (≥ 0)."""
    limit_flags: Any
    """Bits of :class:`~hev_sim.model.operating_point.Limit` that acted (int)."""
