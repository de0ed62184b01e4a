"""hev_msgs_py contract: topic table, QoS, conversions round trips and their validation."""
import math
import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sensor_msgs.msg import BatteryState
from std_msgs.msg import String

from hev_msgs_py import conversions as cv
from hev_msgs_py import qos, topics
from hev_msgs_py import step_record as sr
from hev_msgs_py.errors import ConversionError

REPO = Path(__file__).resolve().parents[1]


def _state(step=3, **kw):
    base = dict(step=step, t_s=float(step), speed_mps=12.5, accel_mps2=-0.25, soc=0.61,
                voltage_v=201.6, current_a=12.0)
    base.update(kw)
    return cv.VehicleState(**base)


def _energy(step=2, **kw):
    base = dict(step=step, t_s=float(step), fuel_rate_g_s=1.25, fuel_g=1.25, power_batt_w=-3e3,
                power_eng_w=2.1e4, soc=0.6012345678901234, limit_flags=5, episode=4, done=True,
                extras={"power_unmet_w": 0.0, "power_brake_w": 12.5})
    base.update(kw)
    return cv.EnergyReport(**base)


def test_topic_names_relative_and_types_importable():
    for spec in topics.TOPICS:
        assert spec.name.startswith("/") == (spec.name == topics.CLOCK), spec.name
        assert spec.qos in qos.PROFILES
        assert spec.msg_type.__name__ == spec.type_name.split("/")[-1]
    assert len({t.name for t in topics.TOPICS}) == len(topics.TOPICS)
    with pytest.raises(KeyError, match="known"):
        topics.topic("vehicle/nope")


def test_docs_table_matches_module():
    text = (REPO / "docs" / "topics.md").read_text()
    table = text.split("<!-- topic-table:begin -->\n")[1].split("<!-- topic-table:end -->")[0]
    assert table == topics.topic_contract_table()


def test_qos_profiles():
    assert qos.STATE_QOS.reliability == ReliabilityPolicy.RELIABLE
    assert qos.STATE_QOS.durability == DurabilityPolicy.VOLATILE
    assert qos.EVENTS_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.profile("command") is qos.COMMAND_QOS
    with pytest.raises(KeyError, match="known"):
        qos.profile("fast")


def test_vehicle_state_roundtrip_and_battery_sign():
    state = _state()
    speed, accel, batt = cv.vehicle_state_to_msgs(state)
    assert batt.current == pytest.approx(-12.0)      # ROS sign: negative when discharging
    assert batt.percentage == pytest.approx(0.61)
    assert batt.power_supply_status == BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    assert math.isnan(batt.charge)
    assert speed.header.frame_id == "3" and speed.header.stamp.sec == 3
    back = cv.vehicle_state_from_msgs(speed, accel, batt)
    assert back.step == 3 and back.current_a == pytest.approx(12.0)
    assert back.soc == pytest.approx(0.61, abs=1e-7)  # BatteryState.percentage is float32
    assert state.power_batt_w == pytest.approx(201.6 * 12.0)
    charging = cv.vehicle_state_to_msgs(_state(current_a=-4.0))[2]
    assert charging.power_supply_status == BatteryState.POWER_SUPPLY_STATUS_CHARGING


def test_mismatched_steps_rejected():
    speed, accel, batt = cv.vehicle_state_to_msgs(_state(step=3))
    accel.header.frame_id = "4"
    with pytest.raises(ConversionError, match="step 3 .* step 4"):
        cv.vehicle_state_from_msgs(speed, accel, batt)


def test_energy_command_event_step_roundtrips_exact():
    energy, cmd = _energy(), cv.EngineCommand(step=7, t_s=7.5, power_eng_w=12345.678)
    assert cv.energy_from_msg(cv.energy_to_msg(energy)) == energy
    assert cv.energy_to_msg(energy).status[0].level == b"\x01"        # WARN: a limit bound
    assert cv.engine_command_from_msg(cv.engine_command_to_msg(cmd)) == cmd
    event = cv.EpisodeEvent("end", 2, "NEDC", 1181, 1180.0, {"fuel_g": 301.5})
    assert cv.episode_event_from_msg(cv.episode_event_to_msg(event)) == event
    state = _state(step=3)
    assert sr.step_record_from_msg(sr.step_record_to_msg(state, energy)) == (state, energy)
    assert sr.step_record_from_msg(sr.step_record_to_msg(state)) == (state, None)
    clock = cv.clock_msg(2.25)
    assert (clock.clock.sec, clock.clock.nanosec) == (2, 250_000_000)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_values_rejected_with_field_name(bad):
    with pytest.raises(ConversionError, match="power_eng_w"):
        cv.EngineCommand(step=1, t_s=1.0, power_eng_w=bad)
    with pytest.raises(ConversionError, match="speed_mps"):
        _state(speed_mps=bad)
    with pytest.raises(ConversionError, match="power_brake_w"):
        _energy(extras={"power_brake_w": bad})


def test_bad_values_rejected():
    with pytest.raises(ConversionError, match="soc"):
        _state(soc=61.0)
    with pytest.raises(ConversionError, match="step"):
        _state(step=-1)
    with pytest.raises(ConversionError, match="sim time"):
        cv.engine_command_to_msg(cv.EngineCommand(step=1, t_s=-1.0, power_eng_w=0.0))
    with pytest.raises(ConversionError, match="kind"):
        cv.EpisodeEvent("middle", 0, "NEDC", 10)


def test_malformed_messages_rejected():
    msg = cv.engine_command_to_msg(cv.EngineCommand(step=1, t_s=1.0, power_eng_w=5.0))
    msg.status[0].values[0].value = "nan"
    with pytest.raises(ConversionError, match="power_eng_w"):
        cv.engine_command_from_msg(msg)
    msg.status[0].values[0].value = "lots"
    with pytest.raises(ConversionError, match="not a number"):
        cv.engine_command_from_msg(msg)
    msg.header.frame_id = "base_link"
    with pytest.raises(ConversionError, match="frame_id"):
        cv.step_of(msg.header)
    energy = cv.energy_to_msg(_energy())
    del energy.status[0].values[1]                  # fuel_g
    with pytest.raises(ConversionError, match="fuel_g"):
        cv.energy_from_msg(energy)
    with pytest.raises(ConversionError, match="no status named"):
        cv.energy_from_msg(cv.engine_command_to_msg(cv.EngineCommand(1, 1.0, 0.0)))
    with pytest.raises(ConversionError, match="JSON"):
        cv.episode_event_from_msg(String(data="{not json"))


def test_contract_modules_do_not_import_hev_sim_or_need_a_context():
    code = ("import sys, hev_msgs_py.topics, hev_msgs_py.qos, hev_msgs_py.conversions, "
            "hev_msgs_py.params, hev_msgs_py.bag\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('hev_sim', 'hev_ems_agent')]\n"
            "assert not bad, bad\n"
            "import rclpy; assert not rclpy.ok()\n"
            "from hev_msgs_py.conversions import EngineCommand, engine_command_to_msg\n"
            "engine_command_to_msg(EngineCommand(0, 0.0, 1.0))\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_step_record_is_flat_and_self_describing():
    msg = sr.step_record_to_msg(_state(step=3), _energy())
    names = msg.layout.dim[0].label.split(":", 1)[1].split(",")
    assert msg.layout.dim[0].label.startswith(sr.STEP_RECORD_SCHEMA + ":")
    assert len(names) == len(msg.data) == msg.layout.dim[0].size
    values = dict(zip(names, msg.data))
    assert values["speed_mps"] == 12.5 and values["energy.power_brake_w"] == 12.5
    assert values["energy.done"] == 1.0 and values["energy.limit_flags"] == 5.0
    assert topics.topic(topics.VEHICLE_STEP).msg_type is type(msg)


def test_step_record_rejects_foreign_or_broken_records():
    good = sr.step_record_to_msg(_state(step=3), _energy())
    foreign = sr.step_record_to_msg(_state(step=3))
    foreign.layout.dim[0].label = "joint_states:a,b"
    with pytest.raises(ConversionError, match="does not start with 'hev/step:'"):
        sr.step_record_from_msg(foreign)
    short = sr.step_record_to_msg(_state(step=3), _energy())
    short.data = list(good.data)[:-1]
    with pytest.raises(ConversionError, match="values for"):
        sr.step_record_from_msg(short)
    missing = sr.step_record_to_msg(_state(step=3))
    missing.layout.dim[0].label = "hev/step:step,t_s,speed_mps,accel_mps2,soc,voltage_v,x"
    with pytest.raises(ConversionError, match="current_a"):
        sr.step_record_from_msg(missing)
    for index, name in ((0, "step"), (4, "soc")):
        bad = sr.step_record_to_msg(_state(step=3))
        data = list(bad.data)
        data[index] = 3.5 if name == "step" else math.nan
        bad.data = data
        with pytest.raises(ConversionError, match=name):
            sr.step_record_from_msg(bad)
    done = sr.step_record_to_msg(_state(step=3), _energy())
    data = list(done.data)
    data[len(sr.STATE_FIELDS) + sr.ENERGY_FIELDS.index("done")] = 2.0
    done.data = data
    with pytest.raises(ConversionError, match="energy.done"):
        sr.step_record_from_msg(done)
