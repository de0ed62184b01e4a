"""tests/ros_helpers.py itself: domain reservation, child stop escalation, bounded waits."""
import signal

import pytest

import ros_helpers as rh

IGNORE_INT = ("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
              "print('up', flush=True)\ntime.sleep(60)")
IGNORE_INT_TERM = ("import signal, time\nfor s in (signal.SIGINT, signal.SIGTERM): "
                   "signal.signal(s, signal.SIG_IGN)\nprint('up', flush=True)\ntime.sleep(60)")


def test_domain_ids_unique_in_range_and_released():
    first, h1 = rh.reserve_domain_id()
    second, h2 = rh.reserve_domain_id()
    try:
        assert first != second
        assert all(rh.DOMAIN_MIN <= d <= rh.DOMAIN_MAX for d in (first, second))
    finally:
        h1.close()
        h2.close()
    env = rh.ros_env(first, rh.LOCK_DIR)
    assert env["ROS_DOMAIN_ID"] == str(first)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_stop_escalates_sigint_sigterm_sigkill(tmp_path):
    env = rh.ros_env(1, tmp_path)
    polite = rh.RosProcess(["-c", "import time\nprint('up', flush=True)\ntime.sleep(60)"], env,
                           tmp_path / "a.out")
    polite.wait_for_output("up", timeout_s=20)
    assert polite.stop() == -signal.SIGINT          # KeyboardInterrupt exits via SIGINT
    stubborn = rh.RosProcess(["-c", IGNORE_INT], env, tmp_path / "b.out")
    stubborn.wait_for_output("up", timeout_s=20)
    assert stubborn.stop(sigint_timeout_s=0.5) == -signal.SIGTERM
    deaf = rh.RosProcess(["-c", IGNORE_INT_TERM], env, tmp_path / "c.out")
    deaf.wait_for_output("up", timeout_s=20)
    assert deaf.stop(sigint_timeout_s=0.3, sigterm_timeout_s=0.3) == -signal.SIGKILL


def test_waits_time_out_with_a_reason(tmp_path):
    proc = rh.RosProcess(["-c", "print('hello')"], rh.ros_env(1, tmp_path), tmp_path / "d.out")
    with pytest.raises(AssertionError, match="no output matching 'never'"):
        proc.wait_for_output("never", timeout_s=5)
    assert proc.wait(timeout_s=10) == 0 and "hello" in proc.output()
    with rh.RosDomain(tmp_path) as dom:
        with pytest.raises(AssertionError, match="waiting for the impossible"):
            dom.spin_until(lambda: False, timeout_s=0.2, what="the impossible")
        node = dom.node("lonely")
        with pytest.raises(AssertionError, match="publisher"):
            dom.wait_for_publishers(node, "nobody_here", 1, timeout_s=0.3)
