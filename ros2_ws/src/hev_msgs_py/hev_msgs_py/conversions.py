"""Pure dataclasses of the topic contract and their conversions to and from ROS messages.

The dataclasses are what nodes hand to the core; the ``*_to_msg(s)`` / ``*_from_msg(s)``
functions are the only place message fields are read or written. Every value is checked:
NaN/inf, a negative step or time, or a missing key raises :class:`ConversionError` naming the
field, so a node can log it and keep running. Conventions (stamp = sim time, frame_id = step
index, battery sign) are documented in :mod:`hev_msgs_py.topics`.

Example::

    cmd = EngineCommand(step=3, t_s=3.0, power_eng_w=12_000.0)
    assert engine_command_from_msg(engine_command_to_msg(cmd)) == cmd
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState
from std_msgs.msg import String

from .errors import ConversionError
from .stamps import check_finite, check_step, set_header, step_of, t_s_of
from .stamps import ns_from_t_s, t_s_from_ns  # noqa: F401  (re-exported)

__all__ = ["CycleRef", "VehicleState", "EnergyReport", "EngineCommand", "EpisodeEvent",
           "cycle_ref_to_msgs", "cycle_ref_from_msgs", "vehicle_state_to_msgs",
           "vehicle_state_from_msgs", "energy_to_msg", "energy_from_msg",
           "engine_command_to_msg", "engine_command_from_msg",
           "episode_event_to_msg", "episode_event_from_msg", "clock_msg", "step_of", "t_s_of",
           "ns_from_t_s", "t_s_from_ns", "ENERGY_STATUS_NAME",
           "COMMAND_STATUS_NAME", "EVENT_KINDS"]

ENERGY_STATUS_NAME = "hev/energy"
"""``DiagnosticStatus.name`` of the ``vehicle/energy`` record."""
COMMAND_STATUS_NAME = "hev/engine_cmd"
"""``DiagnosticStatus.name`` of the ``ems/engine_cmd`` record."""
EVENT_KINDS = ("start", "end")
"""Allowed ``EpisodeEvent.kind`` values."""
_NIMH = BatteryState.POWER_SUPPLY_TECHNOLOGY_NIMH
_DISCHARGING = BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
_CHARGING = BatteryState.POWER_SUPPLY_STATUS_CHARGING
_IDLE = BatteryState.POWER_SUPPLY_STATUS_NOT_CHARGING


@dataclass(frozen=True)
class CycleRef:
    """Drive-cycle reference for one step (published by cycle_player)."""

    step: int
    """Step index within the episode (≥ 0)."""
    t_s: float
    """Sim time of the step [s] (header.stamp)."""
    speed_mps: float
    """Reference speed [m/s]."""
    accel_mps2: float
    """Acceleration the cycle defines for this step [m/s²]."""

    def __post_init__(self) -> None:
        check_step(self.step)
        check_finite(self, ("t_s", "speed_mps", "accel_mps2"))


@dataclass(frozen=True)
class VehicleState:
    """Vehicle state at the start of one step (published by vehicle_sim)."""

    step: int
    """Step index within the episode (≥ 0)."""
    t_s: float
    """Sim time of the step [s] (header.stamp)."""
    speed_mps: float
    """Vehicle speed [m/s]."""
    accel_mps2: float
    """Acceleration during the step [m/s²]."""
    soc: float
    """Battery state of charge [0–1]."""
    voltage_v: float
    """Battery terminal voltage [V]."""
    current_a: float
    """Battery current [A], positive when discharging (project sign, not the ROS one)."""

    def __post_init__(self) -> None:
        check_step(self.step)
        check_finite(self, ("t_s", "speed_mps", "accel_mps2", "soc", "voltage_v", "current_a"))
        if not 0.0 <= self.soc <= 1.0:
            raise ConversionError(f"VehicleState.soc = {self.soc!r} is outside [0, 1]; "
                                  "SoC is a fraction, not a percentage")

    @property
    def power_batt_w(self) -> float:
        """Battery terminal power [W] = voltage_v · current_a, positive when discharging."""
        return self.voltage_v * self.current_a


@dataclass(frozen=True)
class EnergyReport:
    """Outcome of one step (published by vehicle_sim on ``vehicle/energy``)."""

    step: int
    """Index of the step this reports on (≥ 0)."""
    t_s: float
    """Sim time of that step [s]."""
    fuel_rate_g_s: float
    """Engine fuel rate during the step [g/s]."""
    fuel_g: float
    """Fuel burnt in the step [g]."""
    power_batt_w: float
    """Battery terminal power [W], positive when discharging."""
    power_eng_w: float
    """Engine power applied (after projection onto limits) [W]."""
    soc: float
    """SoC after the step [0–1]."""
    limit_flags: int = 0
    """Bits of ``hev_sim.model.powertrain.Limit`` that bound the step (0 = none)."""
    episode: int = 0
    """Episode counter (≥ 0)."""
    done: bool = False
    """True on the last step of the episode."""
    extras: Mapping[str, float] = field(default_factory=dict)
    """Further finite scalars by name with unit suffix (e.g. ``power_unmet_w``)."""

    def __post_init__(self) -> None:
        check_step(self.step)
        check_finite(self, ("t_s", "fuel_rate_g_s", "fuel_g", "power_batt_w", "power_eng_w",
                            "soc"))
        for key, value in self.extras.items():
            if not math.isfinite(value):
                raise ConversionError(f"EnergyReport.extras[{key!r}] = {value!r} is not finite")


@dataclass(frozen=True)
class EngineCommand:
    """Engine power command for one step (published by ems_agent)."""

    step: int
    """Index of the step the command is for (echoes the state's step)."""
    t_s: float
    """Sim time of that step [s] (echoes the state's stamp)."""
    power_eng_w: float
    """Commanded engine power [W] (≥ 0 by the node's validation, finite here)."""

    def __post_init__(self) -> None:
        check_step(self.step)
        check_finite(self, ("t_s", "power_eng_w"))


@dataclass(frozen=True)
class EpisodeEvent:
    """Episode start or end (JSON in a std_msgs/String on ``episode/events``)."""

    kind: str
    """``"start"`` or ``"end"``."""
    episode: int
    """Episode counter (≥ 0)."""
    cycle: str
    """Cycle name (e.g. ``"NEDC"``)."""
    n_steps: int
    """Number of steps of the episode (≥ 0)."""
    t_s: float = 0.0
    """Sim time of the event [s]."""
    info: Mapping[str, Any] = field(default_factory=dict)
    """Further JSON-serialisable facts (e.g. summary figures at ``end``)."""

    def __post_init__(self) -> None:
        if self.kind not in EVENT_KINDS:
            raise ConversionError(f"EpisodeEvent.kind = {self.kind!r}; use one of {EVENT_KINDS}")
        for name in ("episode", "n_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConversionError(f"EpisodeEvent.{name} = {value!r}; give an int ≥ 0")
        check_finite(self, ("t_s",))


def cycle_ref_to_msgs(ref: CycleRef) -> tuple[TwistStamped, AccelStamped]:
    """Return ``(cycle/speed_ref, cycle/accel_ref)`` messages for ``ref``."""
    twist, accel = TwistStamped(), AccelStamped()
    set_header(twist.header, ref.step, ref.t_s)
    set_header(accel.header, ref.step, ref.t_s)
    twist.twist.linear.x = float(ref.speed_mps)
    accel.accel.linear.x = float(ref.accel_mps2)
    return twist, accel


def cycle_ref_from_msgs(speed: TwistStamped, accel: AccelStamped) -> CycleRef:
    """Build a :class:`CycleRef`; the two headers must name the same step."""
    step = _same_step(speed.header, accel.header, "cycle/speed_ref", "cycle/accel_ref")
    return CycleRef(step, t_s_of(speed.header), speed.twist.linear.x, accel.accel.linear.x)


def vehicle_state_to_msgs(state: VehicleState) -> tuple[TwistStamped, AccelStamped, BatteryState]:
    """Return the ``vehicle/speed``, ``vehicle/accel`` and ``vehicle/battery`` messages."""
    twist, accel, batt = TwistStamped(), AccelStamped(), BatteryState()
    for msg in (twist, accel, batt):
        set_header(msg.header, state.step, state.t_s)
    twist.twist.linear.x = float(state.speed_mps)
    accel.accel.linear.x = float(state.accel_mps2)
    batt.percentage = float(state.soc)
    batt.voltage = float(state.voltage_v)
    batt.current = -float(state.current_a)          # ROS sign: negative when discharging
    batt.charge = batt.capacity = batt.design_capacity = batt.temperature = math.nan
    batt.power_supply_status = (_DISCHARGING if state.current_a > 0
                                else _CHARGING if state.current_a < 0 else _IDLE)
    batt.power_supply_technology = _NIMH
    batt.present = True
    return twist, accel, batt


def vehicle_state_from_msgs(speed: TwistStamped, accel: AccelStamped,
                            battery: BatteryState) -> VehicleState:
    """Build a :class:`VehicleState` from the three state messages of one step."""
    step = _same_step(speed.header, accel.header, "vehicle/speed", "vehicle/accel")
    _same_step(speed.header, battery.header, "vehicle/speed", "vehicle/battery")
    return VehicleState(step, t_s_of(speed.header), speed.twist.linear.x, accel.accel.linear.x,
                        battery.percentage, battery.voltage, -battery.current)


def _same_step(a: Any, b: Any, name_a: str, name_b: str) -> int:
    step_a, step_b = step_of(a), step_of(b)
    if step_a != step_b:
        raise ConversionError(f"{name_a} is step {step_a} but {name_b} is step {step_b}; "
                              "pass messages of the same step")
    return step_a


def _f(value: float) -> str:
    return repr(float(value))


def _energy_status(report: EnergyReport) -> DiagnosticStatus:
    values = [KeyValue(key="fuel_rate_g_s", value=_f(report.fuel_rate_g_s)),
              KeyValue(key="fuel_g", value=_f(report.fuel_g)),
              KeyValue(key="power_batt_w", value=_f(report.power_batt_w)),
              KeyValue(key="power_eng_w", value=_f(report.power_eng_w)),
              KeyValue(key="soc", value=_f(report.soc)),
              KeyValue(key="limit_flags", value=str(int(report.limit_flags))),
              KeyValue(key="episode", value=str(int(report.episode))),
              KeyValue(key="done", value="true" if report.done else "false"),
              KeyValue(key="step", value=str(report.step)),
              KeyValue(key="t_s", value=_f(report.t_s))]
    values += [KeyValue(key=k, value=_f(v)) for k, v in report.extras.items()]
    level = DiagnosticStatus.WARN if report.limit_flags else DiagnosticStatus.OK
    return DiagnosticStatus(level=level, name=ENERGY_STATUS_NAME, values=values)


def energy_to_msg(report: EnergyReport) -> DiagnosticArray:
    """Return the ``vehicle/energy`` DiagnosticArray (level WARN when a limit bound)."""
    msg = DiagnosticArray(status=[_energy_status(report)])
    set_header(msg.header, report.step, report.t_s)
    return msg


_ENERGY_FLOATS = ("fuel_rate_g_s", "fuel_g", "power_batt_w", "power_eng_w", "soc", "t_s")
_ENERGY_KNOWN = frozenset(_ENERGY_FLOATS + ("limit_flags", "episode", "done", "step"))


def _energy_from_values(kv: dict[str, str]) -> EnergyReport:
    try:
        floats = {k: float(kv[k]) for k in _ENERGY_FLOATS}
        ints = (int(kv["step"]), int(kv["limit_flags"]), int(kv["episode"]))
        extras = {k: float(v) for k, v in kv.items() if k not in _ENERGY_KNOWN}
    except KeyError as exc:
        raise ConversionError(f"{ENERGY_STATUS_NAME} lacks key {exc.args[0]!r}; the publisher "
                              "must write every EnergyReport field") from None
    except ValueError as exc:
        raise ConversionError(f"{ENERGY_STATUS_NAME} has a non-numeric value: {exc}") from None
    return EnergyReport(ints[0], limit_flags=ints[1], episode=ints[2],
                        done=kv.get("done") == "true", extras=extras, **floats)


def energy_from_msg(msg: DiagnosticArray) -> EnergyReport:
    """Parse a ``vehicle/energy`` DiagnosticArray into an :class:`EnergyReport`."""
    return _energy_from_values(_values(msg, ENERGY_STATUS_NAME))


def engine_command_to_msg(cmd: EngineCommand) -> DiagnosticArray:
    """Return the ``ems/engine_cmd`` DiagnosticArray for ``cmd``."""
    msg = DiagnosticArray(status=[DiagnosticStatus(
        name=COMMAND_STATUS_NAME, values=[KeyValue(key="power_eng_w", value=_f(cmd.power_eng_w))])])
    set_header(msg.header, cmd.step, cmd.t_s)
    return msg


def engine_command_from_msg(msg: DiagnosticArray) -> EngineCommand:
    """Parse an ``ems/engine_cmd`` DiagnosticArray into an :class:`EngineCommand`."""
    kv = _values(msg, COMMAND_STATUS_NAME)
    try:
        power = float(kv["power_eng_w"])
    except KeyError:
        raise ConversionError("ems/engine_cmd lacks key 'power_eng_w'") from None
    except ValueError:
        raise ConversionError(f"ems/engine_cmd power_eng_w = {kv['power_eng_w']!r} "
                              "is not a number") from None
    return EngineCommand(step_of(msg.header), t_s_of(msg.header), power)


def _values(msg: DiagnosticArray, status_name: str) -> dict[str, str]:
    for status in msg.status:
        if status.name == status_name:
            return {kv.key: kv.value for kv in status.values}
    raise ConversionError(f"DiagnosticArray has no status named {status_name!r}; "
                          f"found {[s.name for s in msg.status]}")


def episode_event_to_msg(event: EpisodeEvent) -> String:
    """Return the ``episode/events`` String (one JSON object)."""
    return String(data=json.dumps({"kind": event.kind, "episode": event.episode,
                                   "cycle": event.cycle, "n_steps": event.n_steps,
                                   "t_s": event.t_s, "info": dict(event.info)}))


def episode_event_from_msg(msg: String, bounds: Any = None) -> EpisodeEvent:
    """Parse an ``episode/events`` String into an :class:`EpisodeEvent` (every field checked).

    Args:
        msg: the String holding one JSON object.
        bounds: a :class:`hev_msgs_py.bounds.Bounds` (default: the loose defaults).

    Raises:
        ConversionError: not a JSON object, a missing key, a field of the wrong type or out of
            its bounds (``t_s`` a string, ``info`` not an object, ``n_steps`` beyond the bound...).
    """
    from .bounds import Bounds, check_int, check_range, safe_json, safe_text
    b = bounds or Bounds()
    if len(msg.data) > b.event_max_bytes:
        raise ConversionError(f"episode/events data has {len(msg.data)} chars; the bound is "
                              f"{b.event_max_bytes}")
    try:
        data = json.loads(msg.data)
    except (ValueError, RecursionError) as exc:
        raise ConversionError(f"episode/events data is not JSON: {str(exc)[:80]}") from None
    if not isinstance(data, dict):
        raise ConversionError(f"episode/events data is a JSON {type(data).__name__}, not an object")
    try:
        kind, cycle, info = data["kind"], data["cycle"], data.get("info", {})
        episode, n_steps = data["episode"], data["n_steps"]
    except KeyError as exc:
        raise ConversionError(f"episode/events JSON lacks key {exc.args[0]!r}") from None
    for name, value in (("kind", kind), ("cycle", cycle)):
        if not isinstance(value, str) or len(value) > b.text_max_chars:
            raise ConversionError(f"episode/events {name} = {str(value)[:40]!r}; give a string "
                                  f"of at most {b.text_max_chars} chars")
    if not isinstance(info, dict) or not all(isinstance(k, str) for k in info):
        raise ConversionError(f"episode/events info = {str(info)[:40]!r}; give a JSON object")
    source = info.get("source", "")
    if not isinstance(source, str) or len(source) > b.text_max_chars:
        raise ConversionError(f"episode/events info.source = {str(source)[:40]!r}; give a string")
    check_int("episode/events episode", episode, 0, b.n_steps_max)
    check_int("episode/events n_steps", n_steps, 0, b.n_steps_max)
    t_s = check_range("episode/events t_s", data.get("t_s", 0.0), 0.0, b.t_s_max)
    info = safe_json(info, "episode/events info", b.text_max_chars)   # every string made safe
    return EpisodeEvent(kind=kind, episode=episode, cycle=safe_text(cycle, b.text_max_chars),
                        n_steps=n_steps, t_s=t_s, info=info)


def clock_msg(t_s: float) -> Clock:
    """Return a ``/clock`` message for sim time ``t_s`` [s] (≥ 0, finite)."""
    msg = Clock()
    sec, nsec = divmod(ns_from_t_s(t_s, "clock.t_s"), 1_000_000_000)
    msg.clock.sec, msg.clock.nanosec = sec, nsec
    return msg
