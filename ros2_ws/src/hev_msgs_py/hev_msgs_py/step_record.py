"""The ``vehicle/step`` record: one compact, self-describing message per lock-step step.

The lock-step agent needs, at step k, the vehicle state of step k and the energy outcome of step
k−1 (its reward). The standard-typed topics carry the same values for generic consumers; this
record exists so the agent wakes once per step on one cheap message. It is a
``std_msgs/Float64MultiArray``:

* ``data`` — the values, in the order named by the label;
* ``layout.dim[0]`` — ``label = "hev/step:" + ",".join(names)``, ``size = stride = len(data)``.

Names: the :class:`~hev_msgs_py.conversions.VehicleState` fields of step k (``step``, ``t_s``,
``speed_mps``, ``accel_mps2``, ``soc``, ``voltage_v``, ``current_a``), then, from step 1 on, the
:class:`~hev_msgs_py.conversions.EnergyReport` of step k−1 as ``energy.<field>`` (``energy.step``,
``energy.t_s``, ``energy.fuel_rate_g_s``, …, ``energy.limit_flags``, ``energy.episode``,
``energy.done`` as 0/1, then its extras by name). Integers are exact in float64 up to 2⁵³. Units
are in the names; battery current and power are positive when discharging.

Why not a DiagnosticArray like ``vehicle/energy``: nested key/value messages cost several times
more per step in rclpy (build, serialise, deserialise, parse) than a flat float array (measured
in a two-process ping-pong: docs/topics.md). The
record has no header: the step and sim time are its first two values.
"""
from __future__ import annotations

import functools
import math

from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from .conversions import EnergyReport, VehicleState
from .errors import ConversionError

__all__ = ["STEP_RECORD_SCHEMA", "STATE_FIELDS", "ENERGY_FIELDS", "step_record_to_msg",
           "step_record_from_msg", "record_step"]

STEP_RECORD_SCHEMA = "hev/step"
"""Prefix of ``layout.dim[0].label`` that identifies a step record."""
STATE_FIELDS = ("step", "t_s", "speed_mps", "accel_mps2", "soc", "voltage_v", "current_a")
"""VehicleState fields, in record order."""
ENERGY_FIELDS = ("step", "t_s", "fuel_rate_g_s", "fuel_g", "power_batt_w", "power_eng_w", "soc",
                 "limit_flags", "episode", "done")
"""EnergyReport fields (before its extras), in record order, each named ``energy.<field>``."""
_ENERGY_PREFIX = "energy."
_ENERGY_FLOATS = ("t_s", "fuel_rate_g_s", "fuel_g", "power_batt_w", "power_eng_w", "soc")


@functools.lru_cache(maxsize=64)
def _label(extras: tuple) -> str:
    names = list(STATE_FIELDS)
    if extras is not None:
        names += [_ENERGY_PREFIX + n for n in ENERGY_FIELDS + extras]
    return STEP_RECORD_SCHEMA + ":" + ",".join(names)


def step_record_to_msg(state: VehicleState,
                       energy: EnergyReport | None = None) -> Float64MultiArray:
    """Return the ``vehicle/step`` record of ``state`` (step k) and the outcome of k−1."""
    values = [float(state.step), state.t_s, state.speed_mps, state.accel_mps2, state.soc,
              state.voltage_v, state.current_a]
    extras = None
    if energy is not None:
        extras = tuple(energy.extras)
        values += [float(energy.step), energy.t_s, energy.fuel_rate_g_s, energy.fuel_g,
                   energy.power_batt_w, energy.power_eng_w, energy.soc,
                   float(energy.limit_flags), float(energy.episode), float(energy.done)]
        values += [float(v) for v in energy.extras.values()]
    n = len(values)
    dim = MultiArrayDimension(label=_label(extras), size=n, stride=n)
    msg = Float64MultiArray(data=values)
    msg.layout.dim = [dim]
    return msg


@functools.lru_cache(maxsize=64)
def _names(label: str) -> tuple:
    schema, sep, body = label.partition(":")
    if schema != STEP_RECORD_SCHEMA or not sep:
        raise ConversionError(f"vehicle/step layout.dim[0].label = {label[:60]!r} does not start "
                              f"with {STEP_RECORD_SCHEMA + ':'!r}; publish it with "
                              "hev_msgs_py.step_record.step_record_to_msg")
    names = tuple(body.split(","))
    missing = [n for n in STATE_FIELDS if n not in names]
    has_energy = any(n.startswith(_ENERGY_PREFIX) for n in names)
    if has_energy:
        missing += [_ENERGY_PREFIX + n for n in ENERGY_FIELDS if _ENERGY_PREFIX + n not in names]
    if missing:
        raise ConversionError(f"vehicle/step record lacks {missing}; the publisher must write "
                              "every VehicleState (and EnergyReport) field")
    return names


def _integral(name: str, value: float) -> int:
    if not (math.isfinite(value) and value == int(value)):
        raise ConversionError(f"vehicle/step {name} = {value!r} is not an integer")
    return int(value)


def step_record_from_msg(msg: Float64MultiArray) -> tuple[VehicleState, EnergyReport | None]:
    """Parse a ``vehicle/step`` record into ``(state, energy or None)``.

    Raises:
        ConversionError: a foreign label, a missing field, a length mismatch, a non-integer step
            or count, or a value the dataclasses reject (NaN/inf, SoC outside [0, 1], …).
    """
    if len(msg.layout.dim) != 1:
        raise ConversionError(f"vehicle/step has {len(msg.layout.dim)} layout dims; expected 1 "
                              "whose label names the values")
    names = _names(msg.layout.dim[0].label)
    data = msg.data
    if len(data) != len(names):
        raise ConversionError(f"vehicle/step has {len(data)} values for {len(names)} names")
    kv = dict(zip(names, data))
    state = VehicleState(_integral("step", kv["step"]),
                         *(kv[n] for n in STATE_FIELDS[1:]))
    if _ENERGY_PREFIX + "step" not in kv:
        return state, None
    e = {n[len(_ENERGY_PREFIX):]: v for n, v in kv.items() if n.startswith(_ENERGY_PREFIX)}
    ints = {n: _integral(_ENERGY_PREFIX + n, e.pop(n)) for n in ("step", "limit_flags",
                                                                 "episode", "done")}
    if ints["done"] not in (0, 1):
        raise ConversionError(f"vehicle/step energy.done = {ints['done']}; write 0 or 1")
    floats = {n: e.pop(n) for n in _ENERGY_FLOATS}
    return state, EnergyReport(ints["step"], limit_flags=ints["limit_flags"],
                               episode=ints["episode"], done=bool(ints["done"]), extras=e,
                               **floats)


def record_step(msg: Float64MultiArray) -> int:
    """The step index k of a ``vehicle/step`` record (what ``step_of(header)`` is elsewhere)."""
    return step_record_from_msg(msg)[0].step
