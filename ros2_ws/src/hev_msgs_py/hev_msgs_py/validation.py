"""The input boundary of the hev nodes: every subscribed message checked once, here.

A node never parses a message itself: it asks its :class:`InputGuard` for the checked value of
each message it takes. The guard applies the topic's checker (below), with :class:`Bounds` built
from the vehicle parameters, and never raises: a bad message is *rejected* (dropped, or its
value replaced by the node's fallback / hold) or *clamped* (moved into its bounds), logged at
most once per ``log_period_s`` per topic (with the number suppressed meanwhile), and counted.
The counts go out on the node's ``diagnostics`` topic (:data:`hev_msgs_py.topics.DIAGNOSTICS`):
one ``DiagnosticStatus`` named ``hev/inputs/<node>`` whose key/values are
``<topic>.accepted|clamped|rejected`` and ``<topic>.last`` (the last reason), level WARN once
anything was rejected or clamped. A checker that raised anything but ConversionError (a bug in
the boundary, not a bad message) is also counted as ``<topic>.checker_errors``: the fuzz tests
require it to stay 0. Every reason is made :func:`~hev_msgs_py.bounds.safe_text` before it is
logged or published (a lone surrogate from a JSON escape killed the logger).

Checkers (pure; each raises ConversionError, the guard turns that into a count):

| topic | checker | rejected | clamped |
|---|---|---|---|
| ``cycle/speed_ref``, ``cycle/accel_ref`` | :func:`reference_step_of_cdr` (bytes) → :func:`reference_checked` | bad step → dropped; NaN → hold | beyond ±bounds, speed < 0 |
| ``ems/engine_cmd`` | :func:`engine_command_checked` | bad step → dropped; non-number → fallback | outside [0, P_max] |
| ``episode/events`` | :func:`episode_event_checked` | any bad field (types, bounds, JSON) | – |
| ``vehicle/speed`` (progress) | :func:`progress_step_checked` | bad step | – |
| ``vehicle/step`` | :func:`step_record_checked` | bad layout, bad/out-of-bounds value | speed, accel beyond bounds |
| ``vehicle/energy`` | :func:`energy_checked` | bad key/value, out of bounds | – |
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any, Callable

from .bounds import Bounds, check_range, check_step_text, clamp, clip_state, safe_text
from .errors import ConversionError

__all__ = ["Bounds", "Checked", "InputGuard", "INPUTS_STATUS_PREFIX", "CHECKER_ERRORS",
           "reference_checked", "reference_step_of_cdr",
           "engine_command_checked", "episode_event_checked", "start_dt_s",
           "progress_step_checked", "step_record_checked", "energy_checked", "inputs_from_msg"]

INPUTS_STATUS_PREFIX = "hev/inputs/"
"""``DiagnosticStatus.name`` prefix of a node's input counts (+ the node name)."""
OUTCOMES = ("accepted", "clamped", "rejected")
"""What happened to a message; exactly one per message taken."""
CHECKER_ERRORS = "checker_errors"
"""Key suffix counting messages whose checker raised something other than ConversionError."""
REASON_MAX_CHARS = 300
"""Longest reason logged or published (the rest is cut)."""


@dataclass(frozen=True)
class Checked:
    """A checker's verdict: the usable value (or None), ``status`` and, if not ok, the reason."""

    value: Any
    """What the node may use (None: nothing usable; the node applies its fallback)."""
    status: str = "accepted"
    """``accepted``, ``clamped`` or ``rejected`` (value replaced by the node's fallback/hold)."""
    reason: str = ""
    """Why it was clamped or rejected."""
    step: int | None = None
    """The message's step index when it could be read (a value rejected with a valid step)."""


class InputGuard:
    """Checks, counts and rate-limit-logs a node's inputs; never raises.

    Args:
        node_name: the node (names the diagnostics status).
        warn: logger callable for one line (e.g. ``node.get_logger().warn``).
        bounds: the value envelope (from the vehicle parameters).
        log_period_s: at most one log line per topic in this many (monotonic) seconds.
        clock: monotonic time source (tests inject one).
    """

    def __init__(self, node_name: str, warn: Callable[[str], Any], bounds: Bounds | None = None,
                 log_period_s: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.node_name, self.warn, self.bounds = node_name, warn, bounds or Bounds()
        self.log_period_s, self.clock = log_period_s, clock
        self.counts: dict[str, dict[str, int]] = {}
        self.checker_errors: dict[str, int] = {}
        self.last_reason: dict[str, str] = {}
        self._logged_at: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self.changed = False

    def check(self, topic: str, checker: Callable[..., Any], msg: Any, *args: Any) -> Checked:
        """Run ``checker(msg, bounds, *args)``; count and log its verdict; never raises.

        A checker returns a :class:`Checked` or a bare value (accepted); a ConversionError (or
        any other exception: the boundary must not let one through) counts as rejected.
        """
        try:
            out = checker(msg, self.bounds, *args)
        except ConversionError as exc:
            out = Checked(None, "rejected", str(exc))
        except Exception as exc:  # noqa: BLE001 - a checker bug must not kill the node either
            out = Checked(None, "rejected",
                          f"checker error {type(exc).__name__}: {str(exc)[:200]}")
            self.checker_errors[topic] = self.checker_errors.get(topic, 0) + 1
        if not isinstance(out, Checked):
            out = Checked(out)
        self.count(topic, out.status, out.reason)
        return out

    def count(self, topic: str, status: str, reason: str = "") -> None:
        """Count one message of ``topic`` as ``status``; log a non-accepted one (rate-limited)."""
        row = self.counts.setdefault(topic, dict.fromkeys(OUTCOMES, 0))
        row[status] += 1
        if status == "accepted":
            return
        self.changed = True
        reason = safe_text(reason, REASON_MAX_CHARS)
        self.last_reason[topic] = reason
        now = self.clock()
        if now - self._logged_at.get(topic, -math.inf) < self.log_period_s:
            self._suppressed[topic] = self._suppressed.get(topic, 0) + 1
            return
        more = self._suppressed.pop(topic, 0)
        tail = f" ({more} more since the last line)" if more else ""
        self._logged_at[topic] = now
        self.warn(f"{topic}: message {status}: {reason}{tail}")

    def total(self, status: str) -> int:
        """Messages counted as ``status`` over every topic."""
        return sum(row[status] for row in self.counts.values())

    def to_msg(self) -> Any:
        """The ``diagnostics`` DiagnosticArray of the counts (clears :attr:`changed`)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        values = []
        for topic in sorted(self.counts):
            values += [KeyValue(key=f"{topic}.{k}", value=str(v))
                       for k, v in self.counts[topic].items()]
            if topic in self.last_reason:
                values.append(KeyValue(key=f"{topic}.last", value=self.last_reason[topic]))
            if topic in self.checker_errors:
                values.append(KeyValue(key=f"{topic}.{CHECKER_ERRORS}",
                                       value=str(self.checker_errors[topic])))
        bad = self.total("rejected") + self.total("clamped")
        self.changed = False
        return DiagnosticArray(status=[DiagnosticStatus(
            level=DiagnosticStatus.WARN if bad else DiagnosticStatus.OK,
            name=INPUTS_STATUS_PREFIX + self.node_name, hardware_id=self.node_name,
            message=f"{bad} input message(s) rejected or clamped" if bad else "inputs ok",
            values=values)])


def inputs_from_msg(msg: Any) -> dict[str, dict[str, dict[str, int]]]:
    """``{node: {topic: {outcome: count}}}`` from a ``diagnostics`` message (for tests, tools)."""
    out: dict[str, dict[str, dict[str, int]]] = {}
    for status in msg.status:
        if not status.name.startswith(INPUTS_STATUS_PREFIX):
            continue
        node = out.setdefault(status.name[len(INPUTS_STATUS_PREFIX):], {})
        for kv in status.values:
            topic, _, outcome = kv.key.rpartition(".")
            if outcome in OUTCOMES + (CHECKER_ERRORS,):
                node.setdefault(topic, {})[outcome] = int(kv.value)
    return out


# -- checkers ------------------------------------------------------------------------------
def _header_step(header: Any, bounds: Bounds, where: str) -> int:
    return check_step_text(header.frame_id, f"{where} header.frame_id", bounds.n_steps_max)


def reference_checked(msg: Any, bounds: Bounds, kind: str, n_steps: int | None = None) -> Checked:
    """A ``cycle/speed_ref`` (``kind="speed"``) or ``cycle/accel_ref`` (``"accel"``) sample.

    The value is ``speed_mps`` / ``accel_mps2``; NaN/inf gives ``value=None`` with the step
    (the sim holds the last speed / uses 0 so the step is not lost); outside the bounds clamps.
    A step at or beyond ``n_steps`` (the running episode's length) is rejected.
    """
    where = "cycle/speed_ref" if kind == "speed" else "cycle/accel_ref"
    step = check_step_text(msg.header.frame_id, f"{where} header.frame_id",
                           min(n_steps or bounds.n_steps_max, bounds.n_steps_max))
    raw = msg.twist.linear.x if kind == "speed" else msg.accel.linear.x
    if not math.isfinite(raw):
        return Checked(None, "rejected", f"{where} step {step}: value {raw!r} is not finite", step)
    low, high = ((0.0, bounds.speed_max_mps) if kind == "speed"
                 else (-bounds.accel_max_mps2, bounds.accel_max_mps2))
    value, moved = clamp(raw, low, high)
    if moved:
        return Checked(value, "clamped", f"{where} step {step}: {raw!r} outside [{low}, {high}]",
                       step)
    return Checked(value, step=step)


def reference_step_of_cdr(data: bytes, bounds: Bounds, kind: str,
                          n_steps: int | None = None) -> int:
    """The step of a *serialized* ``cycle/speed_ref`` / ``cycle/accel_ref``, read from its bytes
    (:func:`~hev_msgs_py.stamps.cdr_frame_id`) so that junk is refused without deserializing it
    (~3× cheaper, :func:`~hev_msgs_py.stamps.cdr_frame_id`); the deserialized message goes to
    :func:`reference_checked`. Raises ConversionError naming the topic."""
    from .stamps import cdr_frame_id
    where = "cycle/speed_ref" if kind == "speed" else "cycle/accel_ref"
    try:
        text = cdr_frame_id(data)
    except ConversionError as exc:
        raise ConversionError(f"{where}: {exc}") from None
    return check_step_text(text, f"{where} header.frame_id",
                           min(n_steps or bounds.n_steps_max, bounds.n_steps_max))


def _status_values(msg: Any, name: str, bounds: Bounds) -> dict[str, str]:
    for status in msg.status:
        if status.name == name:
            if len(status.values) > bounds.record_max_values:
                raise ConversionError(f"{name} has {len(status.values)} key/values; the bound is "
                                      f"{bounds.record_max_values}")
            return {kv.key: kv.value for kv in status.values}
    raise ConversionError(f"DiagnosticArray has no status named {name!r}")


def engine_command_checked(msg: Any, bounds: Bounds) -> Checked:
    """An ``ems/engine_cmd``: value = the power in W (None → the sim's fallback for ``step``)."""
    from .conversions import COMMAND_STATUS_NAME
    step = _header_step(msg.header, bounds, "ems/engine_cmd")
    try:
        text = _status_values(msg, COMMAND_STATUS_NAME, bounds)["power_eng_w"]
        power_w = float(text)
    except KeyError:
        return Checked(None, "rejected", f"ems/engine_cmd step {step} lacks key 'power_eng_w'",
                       step)
    except (ValueError, ConversionError) as exc:
        return Checked(None, "rejected", f"ems/engine_cmd step {step}: {str(exc)[:120]}", step)
    if not math.isfinite(power_w):
        return Checked(None, "rejected", f"ems/engine_cmd step {step}: power_eng_w {power_w!r}",
                       step)
    value, moved = clamp(power_w, 0.0, bounds.power_eng_max_w)
    if moved:
        return Checked(value, "clamped", f"ems/engine_cmd step {step}: {power_w!r} W outside "
                       f"[0, {bounds.power_eng_max_w}]", step)
    return Checked(value, step=step)


def episode_event_checked(msg: Any, bounds: Bounds) -> Any:
    """An ``episode/events`` message → :class:`~hev_msgs_py.conversions.EpisodeEvent`."""
    from .conversions import episode_event_from_msg
    event = episode_event_from_msg(msg, bounds)
    if event.kind == "start":
        if event.n_steps < 1:
            raise ConversionError(f"episode/events start of episode {event.episode}: n_steps "
                                  f"{event.n_steps}; an episode has ≥ 1 step")
        start_dt_s(event, bounds)
    return event


def start_dt_s(event: Any, bounds: Bounds, default: float = 1.0) -> float:
    """The step length ``info.dt_s`` of a start event (``default`` if absent), checked."""
    return check_range("episode/events info.dt_s", event.info.get("dt_s", default),
                       bounds.dt_s_min, bounds.dt_s_max)


def progress_step_checked(msg: Any, bounds: Bounds, n_steps: int | None = None) -> int:
    """The step index of a ``vehicle/speed`` message (the player's flow control), < n_steps."""
    step = _header_step(msg.header, bounds, "vehicle/speed")
    if n_steps is not None and step >= n_steps:
        raise ConversionError(f"vehicle/speed step {step} is beyond the episode's {n_steps} steps")
    return step


def _check_energy(rep: Any, bounds: Bounds, where: str) -> None:
    b = bounds
    check_range(f"{where} fuel_rate_g_s", rep.fuel_rate_g_s, 0.0, b.fuel_rate_max_g_s)
    check_range(f"{where} fuel_g", rep.fuel_g, 0.0, b.fuel_rate_max_g_s * b.dt_s_max)
    check_range(f"{where} power_batt_w", rep.power_batt_w, -b.power_batt_max_w, b.power_batt_max_w)
    check_range(f"{where} power_eng_w", rep.power_eng_w, 0.0, b.power_eng_max_w)
    check_range(f"{where} soc", rep.soc, 0.0, 1.0)
    check_range(f"{where} t_s", rep.t_s, 0.0, b.t_s_max)
    if rep.step >= b.n_steps_max:
        raise ConversionError(f"{where} step {rep.step} is beyond the bound {b.n_steps_max - 1}")


def step_record_checked(msg: Any, bounds: Bounds) -> Checked:
    """A ``vehicle/step`` record → ``(VehicleState, EnergyReport | None)``; speed and
    acceleration beyond the bounds are clamped (the agent's inputs), anything else rejects."""
    from .step_record import step_record_from_msg
    if len(msg.data) > bounds.record_max_values or len(msg.layout.dim) != 1 \
            or len(msg.layout.dim[0].label) > 64 * bounds.record_max_values:
        raise ConversionError(f"vehicle/step record of {len(msg.data)} values / "
                              f"{len(msg.layout.dim)} dims exceeds the bounds")
    state, energy = step_record_from_msg(msg)
    if state.step >= bounds.n_steps_max:
        raise ConversionError(f"vehicle/step step {state.step} is beyond the bound")
    check_range("vehicle/step t_s", state.t_s, 0.0, bounds.t_s_max)
    check_range("vehicle/step voltage_v", state.voltage_v, 0.0, bounds.voltage_max_v)
    check_range("vehicle/step current_a", state.current_a, -bounds.current_max_a,
                bounds.current_max_a)
    if energy is not None:
        _check_energy(energy, bounds, "vehicle/step energy")
    soc, v, a, moved = clip_state(bounds, state.soc, state.speed_mps, state.accel_mps2)
    if moved:
        reason = (f"vehicle/step step {state.step}: speed {state.speed_mps!r} m/s / accel "
                  f"{state.accel_mps2!r} m/s² outside the vehicle's bounds")
        return Checked((replace(state, soc=soc, speed_mps=v, accel_mps2=a), energy), "clamped",
                       reason, state.step)
    return Checked((state, energy), step=state.step)


def energy_checked(msg: Any, bounds: Bounds) -> Any:
    """A ``vehicle/energy`` DiagnosticArray → :class:`EnergyReport`, every value in bounds."""
    from .conversions import ENERGY_STATUS_NAME, _energy_from_values
    kv = _status_values(msg, ENERGY_STATUS_NAME, bounds)
    for key in ("step", "limit_flags", "episode"):
        check_step_text(kv.get(key, ""), f"vehicle/energy {key}")
    rep = _energy_from_values(kv)
    _check_energy(rep, bounds, "vehicle/energy")
    return rep
