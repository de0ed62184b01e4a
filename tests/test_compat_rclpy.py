"""compat_rclpy: rclpy's private wait set, take and RCLError, and their public fallbacks.

Each test runs on the private path and, with the private names monkeypatched away, on the public
one: a node still receives and takes every message, in order.
"""
import time
import types

import pytest
from std_msgs.msg import String

from hev_msgs_py import compat_rclpy, qos
from ros_helpers import ros_domain  # noqa: F401  (fixture)

pytestmark = pytest.mark.ros
N_MESSAGES = 5


def _clear() -> None:
    for fn in (compat_rclpy._rcl_error_type, compat_rclpy.has_wait_set,
               compat_rclpy.has_take_message):
        fn.cache_clear()


@pytest.fixture(params=["private", "public"])
def path(request, monkeypatch):
    """Which rclpy path the wrappers take; "public" hides the private names."""
    _clear()
    if request.param == "public":
        monkeypatch.setattr(compat_rclpy, "_implementation", lambda: types.SimpleNamespace())
    yield request.param
    _clear()


def test_paths_and_rcl_error(path):
    from rclpy._rclpy_pybind11 import RCLError
    assert compat_rclpy.paths() == dict.fromkeys(("wait_set", "take", "rcl_error"), path)

    class Moved(RuntimeError):
        pass
    Moved.__name__ = "RCLError"                  # the same error from a module that moved
    assert compat_rclpy.is_rcl_error(RCLError("rcl_shutdown already called"))
    assert compat_rclpy.is_rcl_error(Moved("x")) is (path == "public")
    assert not compat_rclpy.is_rcl_error(RuntimeError("not rcl"))


def _deliver(ros_domain, pub, done, spin) -> None:
    for i in range(N_MESSAGES):
        pub.publish(String(data=f"m{i}"))
    deadline = time.monotonic() + 10.0
    while not done():
        assert time.monotonic() < deadline, "messages did not arrive"
        spin()


def test_take_all_delivers_every_message(path, ros_domain):
    from rclpy.node import Node
    pub = ros_domain.node("src").create_publisher(String, "taken", qos.REF_QOS)
    taken = Node("taken_reader", context=ros_domain.context, start_parameter_services=False)
    try:
        sub = compat_rclpy.take_subscription(taken, String, "taken", qos.REF_QOS)
        ros_domain.wait_for_match(pub)
        got: list[str] = []
        _deliver(ros_domain, pub, lambda: len(got) >= N_MESSAGES,
                 lambda: (got.extend(m.data for m in compat_rclpy.take_all(sub)),
                          time.sleep(0.01)))
        assert got == [f"m{i}" for i in range(N_MESSAGES)]
        assert compat_rclpy.take_one(sub) is None
    finally:
        taken.destroy_node()


def test_subscription_waiter_runs_callbacks(path, ros_domain):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    pub = ros_domain.node("src").create_publisher(String, "waited", qos.REF_QOS)
    io = Node("waited_io", context=ros_domain.context, start_parameter_services=False)
    got: list[str] = []
    io.create_subscription(String, "waited", lambda m: got.append(m.data), qos.REF_QOS)
    waiter = compat_rclpy.subscription_waiter(io)
    try:
        expected = compat_rclpy.SubscriptionWaiter if path == "private" else SingleThreadedExecutor
        assert isinstance(waiter, expected) and waiter.context is ros_domain.context
        ros_domain.wait_for_match(pub)
        _deliver(ros_domain, pub, lambda: len(got) >= N_MESSAGES,
                 lambda: waiter.spin_once(timeout_sec=0.05))
        assert got == [f"m{i}" for i in range(N_MESSAGES)]
    finally:
        waiter.shutdown(timeout_sec=1.0)
        io.destroy_node()


def test_public_take_needs_a_take_subscription(monkeypatch, ros_domain):
    _clear()
    monkeypatch.setattr(compat_rclpy, "_implementation", lambda: types.SimpleNamespace())
    try:
        sub = ros_domain.node("plain").create_subscription(String, "plain", lambda m: None,
                                                           qos.REF_QOS)
        with pytest.raises(TypeError, match="take_subscription"):
            compat_rclpy.take_one(sub)
    finally:
        _clear()


def test_forget_parameter_frees_read_only_ones_too(ros_domain, monkeypatch):
    """A managed node's cleanup frees its read-only parameters, so configure can declare them
    again; without rclpy's private maps the read-only one stays (and False says so)."""
    from rcl_interfaces.msg import ParameterDescriptor
    node = ros_domain.node("forget")
    node.declare_parameter("plain", 1)
    node.declare_parameter("fixed", 2, ParameterDescriptor(read_only=True))
    assert compat_rclpy.forget_parameter(node, "plain") and not node.has_parameter("plain")
    assert compat_rclpy.forget_parameter(node, "fixed") and not node.has_parameter("fixed")
    node.declare_parameter("fixed", 3, ParameterDescriptor(read_only=True))   # declarable again
    assert node.get_parameter("fixed").value == 3
    assert compat_rclpy.forget_parameter(node, "absent")
    monkeypatch.delattr(node, "_descriptors")
    monkeypatch.setattr(node, "describe_parameter",
                        lambda name: ParameterDescriptor(read_only=True))
    assert not compat_rclpy.forget_parameter(node, "fixed") and node.has_parameter("fixed")
