"""The input boundary (hev_msgs_py.validation): every checker, the guard's counts and log limit."""
from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped

from hev_msgs_py import conversions as cv
from hev_msgs_py import validation as va
from hev_msgs_py.bounds import Bounds, check_step_text, clip_state
from hev_msgs_py.errors import ConversionError
from hev_msgs_py.step_record import step_record_to_msg
from helpers.bad_inputs import BAD_EVENTS, BAD_FRAME_IDS, event_msg
from hev_sim.nodes.message_bounds import message_bounds


def _twist(frame_id: str, value: float) -> TwistStamped:
    msg = TwistStamped()
    msg.header.frame_id = frame_id
    msg.twist.linear.x = value
    return msg


def test_message_bounds_come_from_the_vehicle():
    b = message_bounds()
    assert b.speed_max_mps == pytest.approx(6000 * 2 * math.pi / 60 / 3.93 * 0.287)   # 45.9 m/s
    assert b.accel_max_mps2 == pytest.approx(9.81)
    assert b.power_eng_max_w == 56e3


@pytest.mark.parametrize("text", BAD_FRAME_IDS)
def test_bad_step_texts_are_refused_with_the_reason(text):
    with pytest.raises(ConversionError, match="frame_id|digits"):
        check_step_text(text)
    header = TwistStamped().header
    header.frame_id = text
    with pytest.raises(ConversionError):
        cv.step_of(header)


def test_good_step_texts_parse():
    assert check_step_text("0") == 0 and check_step_text("1179") == 1179
    assert check_step_text("9" * 15) == 10 ** 15 - 1


@pytest.mark.parametrize("name", sorted(BAD_EVENTS))
def test_every_malformed_event_is_rejected_never_raised(name):
    guard = va.InputGuard("n", lambda line: None)
    res = guard.check("episode/events", va.episode_event_checked, BAD_EVENTS[name])
    assert res.value is None and res.status == "rejected" and res.reason
    assert guard.counts["episode/events"] == {"accepted": 0, "clamped": 0, "rejected": 1}


def test_a_good_event_passes():
    event = va.episode_event_checked(event_msg(), Bounds())
    assert event.kind == "start" and event.n_steps == 5
    assert va.start_dt_s(event, Bounds()) == 1.0


def test_reference_checker_holds_nan_clamps_out_of_bounds_and_drops_bad_steps():
    b = message_bounds()
    assert va.reference_checked(_twist("3", 10.0), b, "speed") == va.Checked(10.0, step=3)
    nan = va.reference_checked(_twist("4", math.nan), b, "speed")
    assert nan.value is None and nan.step == 4 and nan.status == "rejected"
    fast = va.reference_checked(_twist("5", 1e9), b, "speed")
    assert fast.status == "clamped" and fast.value == b.speed_max_mps
    neg = va.reference_checked(_twist("5", -3.0), b, "speed")
    assert neg.status == "clamped" and neg.value == 0.0
    acc = AccelStamped()
    acc.header.frame_id, acc.accel.linear.x = "2", -1e6
    assert va.reference_checked(acc, b, "accel").value == -b.accel_max_mps2
    with pytest.raises(ConversionError):
        va.reference_checked(_twist("195", 1.0), b, "speed", 195)    # beyond the episode


def _cmd(frame_id: str, value: str, name: str = cv.COMMAND_STATUS_NAME) -> DiagnosticArray:
    msg = DiagnosticArray(status=[DiagnosticStatus(
        name=name, values=[KeyValue(key="power_eng_w", value=value)])])
    msg.header.frame_id = frame_id
    return msg


def test_engine_command_checker():
    b = message_bounds()
    assert va.engine_command_checked(_cmd("7", "1000.0"), b).value == 1000.0
    for text in ("abc", "nan", "inf", "1" * 5000):
        res = va.engine_command_checked(_cmd("7", text), b)
        assert res.value is None and res.step == 7 and res.status == "rejected"
    assert va.engine_command_checked(_cmd("7", "-5"), b).status == "clamped"
    assert va.engine_command_checked(_cmd("7", "1e9"), b).value == 56e3
    assert va.engine_command_checked(_cmd("7", "1", name="other"), b).value is None
    with pytest.raises(ConversionError):
        va.engine_command_checked(_cmd("²", "1000"), b)


def _record(step=1, speed=10.0, soc=0.6, energy=None):
    state = cv.VehicleState.__new__(cv.VehicleState)        # bypass the dataclass's own checks
    for k, v in dict(step=step, t_s=float(step), speed_mps=speed, accel_mps2=0.1, soc=soc,
                     voltage_v=200.0, current_a=5.0).items():
        object.__setattr__(state, k, v)
    return step_record_to_msg(state, energy)


def test_step_record_checker_clamps_absurd_speeds_and_rejects_the_rest():
    b = message_bounds()
    (state, _), = [va.step_record_checked(_record(), b).value]
    assert state.speed_mps == 10.0
    res = va.step_record_checked(_record(speed=1e9), b)
    assert res.status == "clamped" and res.value[0].speed_mps == b.speed_max_mps
    for bad in (_record(soc=3.0), _record(speed=math.nan), _record(step=10 ** 9)):
        with pytest.raises(ConversionError):
            va.step_record_checked(bad, b)
    long = _record()
    long.data = list(long.data) * 100
    with pytest.raises(ConversionError):
        va.step_record_checked(long, b)


def test_energy_checker_rejects_out_of_bounds_outcomes():
    b = message_bounds()
    good = cv.EnergyReport(3, 3.0, 1.0, 1.0, 1000.0, 20e3, 0.6)
    assert va.energy_checked(cv.energy_to_msg(good), b) == good
    for bad in (dict(fuel_g=-1.0), dict(soc=2.0), dict(power_batt_w=1e12),
                dict(fuel_rate_g_s=1e9)):
        rep = cv.EnergyReport(**{**dict(step=3, t_s=3.0, fuel_rate_g_s=1.0, fuel_g=1.0,
                                        power_batt_w=1000.0, power_eng_w=20e3, soc=0.6), **bad})
        with pytest.raises(ConversionError):
            va.energy_checked(cv.energy_to_msg(rep), b)
    msg = cv.energy_to_msg(good)
    msg.status[0].values[-2].value = "²"                       # the step key
    with pytest.raises(ConversionError):
        va.energy_checked(msg, b)


def test_guard_counts_logs_rate_limited_and_publishes_counts():
    lines, now = [], [0.0]
    guard = va.InputGuard("sim", lines.append, message_bounds(), log_period_s=1.0,
                          clock=lambda: now[0])
    for _ in range(5):
        guard.check("cycle/speed_ref", va.reference_checked, _twist("x", 1.0), "speed")
    guard.check("cycle/speed_ref", va.reference_checked, _twist("1", 1e9), "speed")
    guard.check("cycle/speed_ref", va.reference_checked, _twist("1", 1.0), "speed")
    assert len(lines) == 1, "one line per topic per period"
    now[0] = 2.0
    guard.check("cycle/speed_ref", va.reference_checked, _twist("y", 1.0), "speed")
    assert len(lines) == 2 and "5 more" in lines[1]
    counts = va.inputs_from_msg(guard.to_msg())
    assert counts == {"sim": {"cycle/speed_ref": {"accepted": 1, "clamped": 1, "rejected": 6}}}


def test_guard_turns_a_checker_bug_into_a_rejection():
    guard = va.InputGuard("n", lambda line: None)

    def broken(msg, bounds):
        raise ZeroDivisionError("bug")
    assert guard.check("t", broken, None).status == "rejected"


def test_clip_state_keeps_the_actor_in_the_vehicle_box():
    b = message_bounds()
    assert clip_state(b, 0.5, 10.0, 0.3) == (0.5, 10.0, 0.3, False)
    assert clip_state(b, 1.5, 1e9, -1e9) == (1.0, b.speed_max_mps, -b.accel_max_mps2, True)


def test_rejection_reasons_name_the_topic_the_bound_and_cut_a_checker_bug_at_200():
    b = message_bounds()
    for kind, topic in (("speed", "cycle/speed_ref"), ("accel", "cycle/accel_ref")):
        msg = _twist("4", math.nan) if kind == "speed" else AccelStamped()
        if kind == "accel":
            msg.header.frame_id, msg.accel.linear.x = "4", math.nan
        assert va.reference_checked(msg, b, kind).reason == \
            f"{topic} step 4: value nan is not finite"
    rep = cv.EnergyReport(b.n_steps_max, 3.0, 1.0, 1.0, 1000.0, 20e3, 0.6)
    with pytest.raises(ConversionError, match=f"step {b.n_steps_max} is beyond the bound "
                                              f"{b.n_steps_max - 1}$"):
        va._check_energy(rep, b, "vehicle/energy")
    guard = va.InputGuard("n", lambda line: None)

    def buggy(msg, bounds):
        raise ValueError("x" * 500)
    assert guard.check("t", buggy, None).reason == "checker error ValueError: " + "x" * 200
