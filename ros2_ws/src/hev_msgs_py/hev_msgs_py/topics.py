"""The topic contract of the hev-ems graph: names, message types, QoS, frames and units.

Every name is relative (no leading ``/``) so ``--ros-args -r __ns:=/car2`` moves a whole
vehicle; only ``/clock`` is global. Message types come from common_interfaces only.

Conventions shared by every per-step message (``STEP_TOPICS``):

* ``header.stamp`` = the graph's sim time of the step, in seconds (``t_s`` in the dataclasses of
  :mod:`hev_msgs_py.conversions`); all messages of one step carry the same stamp.
* ``header.frame_id`` = the step index in decimal (``"0"``, ``"1"``, …). ROS 2 dropped
  ``Header.seq`` and these 1-D longitudinal quantities have no spatial frame, so the frame id is
  the lock-step join key; :func:`hev_msgs_py.conversions.step_of` parses it.
* Battery current and power follow the project convention (positive when discharging) in the
  dataclasses; on ``sensor_msgs/BatteryState`` the current has the ROS sign (negative when
  discharging), converted in one place.

Why ``ems/engine_cmd`` is a ``diagnostic_msgs/DiagnosticArray``: no common_interfaces type is a
stamped scalar power; the alternatives (``Vector3Stamped.x``, ``JointState.effort``,
``Float64MultiArray``) either mislabel the quantity or drop the header. A DiagnosticArray is
stamped, names its value (``power_eng_w``) so ``ros2 topic echo`` is self-explanatory, and uses
the same code path as ``vehicle/energy``; its cost fits the 2000 steps/s budget (docs/topics.md).

Why ``vehicle/step`` exists next to the standard-typed state topics: an agent in lock-step needs
SoC, speed, acceleration and the previous step's energy together. Four messages per step cost
four executor wake-ups (the Python executor, not DDS, is the ceiling), so the
sim also publishes them as one record; generic consumers keep the standard types. It is a flat
``std_msgs/Float64MultiArray`` whose layout label names the values (:mod:`hev_msgs_py.step_record`)
rather than a key/value DiagnosticArray: rclpy spends several times longer building, serialising
and parsing nested key/values than a flat array, and this record is on the lock-step critical
path (the measurements: docs/topics.md). It has no header; its
first two values are the step and the sim time.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from .errors import ParamError

__all__ = ["TopicSpec", "CYCLE_SPEED_REF", "CYCLE_ACCEL_REF", "VEHICLE_SPEED", "VEHICLE_ACCEL",
           "VEHICLE_BATTERY", "VEHICLE_ENERGY", "VEHICLE_STEP", "EMS_ENGINE_CMD", "EPISODE_EVENTS",
           "DIAGNOSTICS", "CLOCK",
           "TOPICS", "STEP_TOPICS", "topic", "topic_contract_table", "check_namespace",
           "NAMESPACE_MAX_CHARS", "FULL_TOPIC_MAX_CHARS"]

CYCLE_SPEED_REF = "cycle/speed_ref"
"""Reference speed of the drive cycle at a step (TwistStamped, twist.linear.x in m/s)."""
CYCLE_ACCEL_REF = "cycle/accel_ref"
"""Acceleration the cycle defines for a step (AccelStamped, accel.linear.x in m/s²)."""
VEHICLE_SPEED = "vehicle/speed"
"""Vehicle speed at the start of a step (TwistStamped, twist.linear.x in m/s)."""
VEHICLE_ACCEL = "vehicle/accel"
"""Vehicle acceleration during a step (AccelStamped, accel.linear.x in m/s²)."""
VEHICLE_BATTERY = "vehicle/battery"
"""Battery at the start of a step (BatteryState: percentage = SoC 0–1, voltage V, current A)."""
VEHICLE_ENERGY = "vehicle/energy"
"""Outcome of a step (DiagnosticArray key/values: fuel, powers, SoC after the step, limits)."""
VEHICLE_STEP = "vehicle/step"
"""Lock-step record: state of step k + outcome of step k−1 in one DiagnosticArray."""
EMS_ENGINE_CMD = "ems/engine_cmd"
"""Engine power command for a step (DiagnosticArray, key ``power_eng_w`` in W)."""
EPISODE_EVENTS = "episode/events"
"""Episode start/end events (std_msgs/String holding one JSON object)."""
DIAGNOSTICS = "diagnostics"
"""Each node's input counts: messages accepted, clamped, rejected per topic (hev_msgs_py.validation)."""
CLOCK = "/clock"
"""Sim time (rosgraph_msgs/Clock), global, published by vehicle_sim or bag_player."""


@dataclass(frozen=True)
class TopicSpec:
    """One row of the topic contract."""

    name: str
    """Topic name (relative unless global)."""
    type_name: str
    """ROS interface name, ``pkg/msg/Type``."""
    qos: str
    """Short name of the shared QoS profile in :mod:`hev_msgs_py.qos`."""
    publisher: str
    """Node that publishes it."""
    content: str
    """Fields used, with units."""

    @property
    def msg_type(self) -> type:
        """The rclpy message class (imported on first use)."""
        import importlib
        pkg, _, cls = self.type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.msg"), cls)


_ENERGY_KEYS = ("fuel_rate_g_s, fuel_g, power_batt_w (+ discharging), power_eng_w (applied), "
                "soc (after the step), limit_flags (hev_sim Limit bits), episode, done, extras")

TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(CYCLE_SPEED_REF, "geometry_msgs/msg/TwistStamped", "state",
              "cycle_player / live_speed_source",
              "twist.linear.x = reference speed [m/s]"),
    TopicSpec(CYCLE_ACCEL_REF, "geometry_msgs/msg/AccelStamped", "state",
              "cycle_player / live_speed_source",
              "accel.linear.x = cycle acceleration of the step [m/s²]"),
    TopicSpec(VEHICLE_SPEED, "geometry_msgs/msg/TwistStamped", "state", "vehicle_sim",
              "twist.linear.x = vehicle speed [m/s]"),
    TopicSpec(VEHICLE_ACCEL, "geometry_msgs/msg/AccelStamped", "state", "vehicle_sim",
              "accel.linear.x = acceleration [m/s²]"),
    TopicSpec(VEHICLE_BATTERY, "sensor_msgs/msg/BatteryState", "state", "vehicle_sim",
              "percentage = SoC [0–1], voltage [V], current [A, ROS sign: − discharging], "
              "power_supply_status CHARGING/DISCHARGING"),
    TopicSpec(VEHICLE_ENERGY, "diagnostic_msgs/msg/DiagnosticArray", "state", "vehicle_sim",
              "status[0] key/values: " + _ENERGY_KEYS + "; level WARN when a limit bound"),
    TopicSpec(VEHICLE_STEP, "std_msgs/msg/Float64MultiArray", "state", "vehicle_sim",
              "data = VehicleState of step k, then (from k = 1) the EnergyReport of step k-1 "
              "as energy.*; layout.dim[0].label = 'hev/step:' + the comma-separated names "
              "(hev_msgs_py.step_record); no header (step, t_s are data[0:2])"),
    TopicSpec(EMS_ENGINE_CMD, "diagnostic_msgs/msg/DiagnosticArray", "command", "ems_agent",
              "status[0] key/values: power_eng_w = engine power command [W]"),
    TopicSpec(EPISODE_EVENTS, "std_msgs/msg/String", "events",
              "cycle_player / live_speed_source / vehicle_sim",
              'data = JSON {"kind": "start" or "end", "episode", "cycle", "n_steps", "t_s", '
              '"info"}'),
    TopicSpec(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "diagnostics",
              "cycle_player / live_speed_source / vehicle_sim / ems_agent",
              "status[0] name hev/inputs/<node>, key/values <topic>.accepted|clamped|rejected "
              "(counts) and <topic>.last (last reason); level WARN once one was not accepted; "
              "latched, sent when the counts change (at most every 0.5 s) and at episode ends; "
              "live_speed_source also sends hev/live/<node> (stale: true|false, input_age_s, "
              "messages, episode; WARN while stale)"),
    TopicSpec(CLOCK, "rosgraph_msgs/msg/Clock", "clock", "vehicle_sim / bag_player",
              "clock = sim time (use_sim_time:=true on the other nodes)"),
)
"""The authoritative topic table (also rendered into docs/topics.md)."""

STEP_TOPICS = frozenset({CYCLE_SPEED_REF, CYCLE_ACCEL_REF, VEHICLE_SPEED, VEHICLE_ACCEL,
                         VEHICLE_BATTERY, VEHICLE_ENERGY, EMS_ENGINE_CMD})
"""Topics whose header carries sim time and the step index (see module docstring)."""

_BY_NAME = {t.name: t for t in TOPICS}


def topic(name: str) -> TopicSpec:
    """Return the contract row of topic ``name``.

    Raises:
        KeyError: naming the known topics.
    """
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown topic {name!r}; known: {sorted(_BY_NAME)}") from None


def topic_contract_table() -> str:
    """The topic table as Markdown (the body of docs/topics.md and the README section)."""
    rows = ["| topic | type | QoS | publisher | content |", "|---|---|---|---|---|"]
    for t in TOPICS:
        rows.append(f"| `{t.name}` | `{t.type_name}` | `{t.qos.upper()}_QOS` | {t.publisher} "
                    f"| {t.content} |")
    return "\n".join(rows) + "\n"


NAMESPACE_MAX_CHARS = 245
"""Longest ROS namespace: ``RMW_NAMESPACE_MAX_LENGTH`` (rmw/validate_namespace.h: the topic limit − 2)."""
FULL_TOPIC_MAX_CHARS = 247
"""Longest fully qualified topic name: ``RMW_TOPIC_MAX_NAME_LENGTH`` (rmw/validate_full_topic_name.h)."""
_NS_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def check_namespace(namespace: str) -> str:
    """A namespace every node of the graph accepts, checked once before any node starts.

    ``""`` (none) is returned as is; ``car2`` becomes ``/car2`` (launch's reading of a relative
    namespace). The rules are rmw's (``rmw_validate_namespace``): ``/``-separated tokens of
    letters, digits and ``_`` not starting with a digit, no empty token, no trailing ``/``, at
    most :data:`NAMESPACE_MAX_CHARS`, and every contract topic under it at most
    :data:`FULL_TOPIC_MAX_CHARS`.

    Raises:
        ParamError: naming the rule broken and the fix.
    """
    text = str(namespace)
    if text == "":
        return text
    ns = text if text.startswith("/") else "/" + text
    fix = "use / and tokens of letters, digits and _ (e.g. /car2)"
    if ns != "/":
        for token in ns[1:].split("/"):
            if not _NS_TOKEN.fullmatch(token):
                problem = ("an empty token (a repeated or trailing '/')" if not token else
                           f"the token {token!r}" + (", which starts with a digit"
                                                     if token[:1].isdigit() else ""))
                raise ParamError(f"namespace {text!r} is not a ROS namespace: it has {problem}; "
                                 f"{fix}")
    longest = max(len(t.name) for t in TOPICS if not t.name.startswith("/"))   # relative ones
    if len(ns) > NAMESPACE_MAX_CHARS or len(ns.rstrip("/")) + 1 + longest > FULL_TOPIC_MAX_CHARS:
        raise ParamError(f"namespace {text!r} is {len(ns)} characters; with the graph's topics "
                         f"(up to {longest} more) it must stay within "
                         f"{min(NAMESPACE_MAX_CHARS, FULL_TOPIC_MAX_CHARS - 1 - longest)}")
    return ns
