"""Property tests of the topic contract's input boundary (issue 24, "a fuzz harness").

Every conversion in :mod:`hev_msgs_py.conversions`, the step record and the event parser take
arbitrary input (text with lone surrogates, NUL, huge and nested JSON; NaN/inf/huge numbers)
and give a value or the project's own :class:`ConversionError`, never another exception, within
the hypothesis deadline. A value that comes out is safe downstream: every string in it encodes
to UTF-8 (the rclpy logger and the CDR serialiser refuse a lone surrogate).
"""
from __future__ import annotations

import json
import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from hev_msgs_py import conversions as cv
from hev_msgs_py import validation as va
from hev_msgs_py.errors import ConversionError
from hev_msgs_py.step_record import step_record_from_msg

PROPS = settings(max_examples=150, deadline=1000, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow])
"""Seeded (derandomized) runs; 1 s per example bounds the time of every conversion."""
NASTY = st.sampled_from(["\ud800", "\udfff", "\x00", "²", "٣", "\u202e"])
"""Single characters that broke a consumer: lone surrogates, NUL, digits int() refuses, bidi."""
TEXT = st.text(st.one_of(st.characters(), NASTY), max_size=40) | st.sampled_from(
    ["0", "7", "-1", "1e3", "9" * 20, "x" * 5000, "1" * 5000])
NUMBER = (st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=False)
          | st.sampled_from([1e308, -1e308, 1e-300]))
"""allow_subnormal=False: a library loaded here sets flush-to-zero, which hypothesis refuses."""
JSON = st.recursive(st.none() | st.booleans() | st.integers() | NUMBER | TEXT,
                    lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(TEXT, inner, max_size=4), max_leaves=20)


def _utf8_safe(value) -> bool:
    """True when every string in ``value`` (nested) encodes to UTF-8."""
    if isinstance(value, str):
        value.encode("utf-8")
        return True
    if isinstance(value, dict):
        return all(_utf8_safe(k) and _utf8_safe(v) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return all(_utf8_safe(v) for v in value)
    return True


def _value_or_own_error(fn, *args):
    try:
        return fn(*args)
    except ConversionError as exc:
        str(exc).encode("utf-8", "backslashreplace")
        return None


def _header(msg, frame_id: str, sec: int, nanosec: int):
    msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec = frame_id, sec, nanosec
    return msg


SEC = st.integers(0, 2**31 - 1)
NSEC = st.integers(0, 10**9 - 1)


@PROPS
@given(TEXT, TEXT, SEC, NSEC, NUMBER, NUMBER)
def test_cycle_ref_from_msgs(frame_a, frame_b, sec, nsec, speed, accel):
    twist = _header(TwistStamped(), frame_a, sec, nsec)
    acc = _header(AccelStamped(), frame_b, sec, nsec)
    twist.twist.linear.x, acc.accel.linear.x = speed, accel
    ref = _value_or_own_error(cv.cycle_ref_from_msgs, twist, acc)
    if ref is not None:
        assert math.isfinite(ref.speed_mps) and ref.step >= 0
        assert cv.cycle_ref_from_msgs(*cv.cycle_ref_to_msgs(ref)) == ref


@PROPS
@given(TEXT, SEC, NSEC, NUMBER, NUMBER, NUMBER, NUMBER, NUMBER)
def test_vehicle_state_from_msgs(frame, sec, nsec, speed, accel, soc, volt, amp):
    msgs = [_header(m, frame, sec, nsec) for m in (TwistStamped(), AccelStamped(), BatteryState())]
    msgs[0].twist.linear.x, msgs[1].accel.linear.x = speed, accel
    msgs[2].percentage, msgs[2].voltage, msgs[2].current = soc, volt, amp
    state = _value_or_own_error(cv.vehicle_state_from_msgs, *msgs)
    if state is not None:
        assert 0.0 <= state.soc <= 1.0
        assert cv.vehicle_state_from_msgs(*cv.vehicle_state_to_msgs(state)).step == state.step


def _diag(name: str, frame: str, pairs) -> DiagnosticArray:
    msg = DiagnosticArray(status=[DiagnosticStatus(
        name=name, values=[KeyValue(key=k, value=v) for k, v in pairs])])
    msg.header.frame_id = frame
    return msg


@PROPS
@given(st.lists(st.tuples(TEXT | st.sampled_from(["step", "soc", "fuel_g", "episode"]), TEXT),
                max_size=12), st.booleans())
def test_energy_from_msg(pairs, right_name):
    good = dict(fuel_rate_g_s="1.0", fuel_g="1.0", power_batt_w="0.0", power_eng_w="0.0",
                soc="0.6", limit_flags="0", episode="0", done="false", step="3", t_s="3.0")
    good.update(dict(pairs))
    name = cv.ENERGY_STATUS_NAME if right_name else "other"
    msg = _diag(name, "", list(good.items()))
    _value_or_own_error(cv.energy_from_msg, msg)
    guard = va.InputGuard("t", lambda line: line.encode("utf-8"))
    guard.check("vehicle/energy", va.energy_checked, msg)
    assert not guard.checker_errors, guard.last_reason


@PROPS
@given(TEXT, TEXT | NUMBER.map(repr), st.booleans())
def test_engine_command_from_msg(frame, value, right_name):
    msg = _diag(cv.COMMAND_STATUS_NAME if right_name else "x", frame, [("power_eng_w", value)])
    cmd = _value_or_own_error(cv.engine_command_from_msg, msg)
    if cmd is not None:
        assert math.isfinite(cmd.power_eng_w)
    guard = va.InputGuard("t", lambda line: line.encode("utf-8"))
    out = guard.check("ems/engine_cmd", va.engine_command_checked, msg)
    assert not guard.checker_errors, guard.last_reason
    assert out.value is None or 0.0 <= out.value <= guard.bounds.power_eng_max_w


EVENT_KEYS = st.fixed_dictionaries(
    {"kind": st.sampled_from(["start", "end"]) | JSON, "episode": st.integers(-2, 10**7) | JSON,
     "cycle": TEXT | JSON, "n_steps": st.integers(-2, 10**8) | JSON},
    optional={"t_s": NUMBER | JSON, "info": st.dictionaries(TEXT, JSON, max_size=5) | JSON})


@PROPS
@given(EVENT_KEYS | JSON)
def test_episode_event_parser_gives_a_safe_event_or_its_error(doc):
    try:
        text = json.dumps(doc)            # ensure_ascii: surrogates travel as \\udXXX escapes
    except ValueError:                    # NaN keys etc. json cannot write: not a message
        return
    msg = String(data=text)
    event = _value_or_own_error(cv.episode_event_from_msg, msg)
    if event is not None:
        assert _utf8_safe(event.cycle) and _utf8_safe(dict(event.info)) and _utf8_safe(event.kind)
        serialize_message(cv.episode_event_to_msg(event))      # re-publishable
    guard = va.InputGuard("t", lambda line: line.encode("utf-8"))
    guard.check("episode/events", va.episode_event_checked, msg)
    assert not guard.checker_errors, guard.last_reason
    serialize_message(guard.to_msg())                          # the diagnostics publish


@PROPS
@given(st.sampled_from(["start", "end"]), st.integers(0, 10**7), TEXT, st.integers(1, 10**7),
       st.dictionaries(TEXT, JSON, max_size=4))
@example("end", 0, "\ud800", 5, {"\udc00": ["\ud800", {"x": "\x00"}]})   # issue 24 item 1
def test_well_formed_events_with_any_strings_come_out_safe(kind, episode, cycle, n_steps, info):
    doc = {"kind": kind, "episode": episode, "cycle": cycle, "n_steps": n_steps,
           "info": {**info, "source": "vehicle_sim"}}
    try:
        text = json.dumps(doc)
    except ValueError:
        return
    event = _value_or_own_error(cv.episode_event_from_msg, String(data=text))
    if event is not None:
        assert _utf8_safe(event.cycle) and _utf8_safe(dict(event.info))
        f"episode {event.episode} ({event.cycle})".encode("utf-8")   # the agent's log line
        serialize_message(cv.episode_event_to_msg(event))


@PROPS
@given(TEXT | st.sampled_from(["{", "[" * 10_000, '{"kind": "\\ud800"}', "\x00"]))
def test_episode_event_parser_on_raw_text(text):
    _value_or_own_error(cv.episode_event_from_msg, String(data=text))


@PROPS
@given(st.lists(NUMBER, max_size=30), TEXT | st.sampled_from(
    ["hev/step:step,t_s,speed_mps,accel_mps2,soc,voltage_v,current_a"]), st.integers(0, 3))
def test_step_record_from_msg(data, label, n_dims):
    msg = Float64MultiArray(data=data)
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(data))] * n_dims
    _value_or_own_error(step_record_from_msg, msg)
    guard = va.InputGuard("t", lambda line: line.encode("utf-8"))
    guard.check("vehicle/step", va.step_record_checked, msg)
    assert not guard.checker_errors, guard.last_reason


@PROPS
@given(NUMBER)
def test_clock_and_stamps(t_s):
    clock = _value_or_own_error(cv.clock_msg, t_s)
    if clock is not None:
        assert cv.t_s_from_ns(cv.ns_from_t_s(t_s)) == pytest.approx(t_s, rel=1e-9, abs=1e-9)


@PROPS
@given(st.integers(-3, 10**16) | st.booleans(), NUMBER, NUMBER, NUMBER)
def test_dataclasses_refuse_or_round_trip(step, a, b, c):
    for build, to_msg, from_msg in (
            (lambda: cv.EngineCommand(step, a, b), cv.engine_command_to_msg,
             cv.engine_command_from_msg),
            (lambda: cv.EnergyReport(step, a, b, c, 0.0, 0.0, 0.5), cv.energy_to_msg,
             cv.energy_from_msg)):
        value = _value_or_own_error(build)
        msg = None if value is None else _value_or_own_error(to_msg, value)
        if msg is not None:
            back = _value_or_own_error(from_msg, msg)
            assert back is None or back.step == value.step


@PROPS
@given(st.binary(max_size=200) | st.builds(lambda f: serialize_message(_header(
    TwistStamped(), f, 1, 2)), TEXT.filter(lambda t: _utf8_ok(t)) | st.sampled_from(
        ["0", "0001", "42", "9" * 15, "9" * 16])))
def test_reference_step_from_cdr_bytes(data):
    """The sim's raw pre-check reads any bytes to a step or ConversionError; on a real message
    it agrees with the decoded one's frame id."""
    from rclpy.serialization import deserialize_message
    from hev_msgs_py.bounds import Bounds
    step = _value_or_own_error(va.reference_step_of_cdr, data, Bounds(), "speed", None)
    if step is not None:
        assert int(deserialize_message(data, TwistStamped).header.frame_id) == step


def _utf8_ok(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True
