"""The nodes' stop path with the signal injected where it matters.

A signal only raises a flag (``hev_msgs_py.nodes.runtime.StopRequest``); the spin loop ends
between two iterations and the node destroys its executors and nodes before rclpy shuts down.
Before that, rclpy's asynchronous shutdown racing the spin thread ended a real-time vehicle_sim
with SIGSEGV and a lock-step one with exit 1. A graph test cannot force that race (the signal
lands wherever the node happens to be); these tests deliver it at each place it can land —
inside the per-step executor's wait, inside the main node's callbacks, inside ``poll``, inside a
real rclpy timer callback of a running ``node_main``, and again during the teardown — and check
that the loop ends after that iteration, nothing raises and the teardown runs in order.
tests/test_graph_sigint.py keeps a whole-graph smoke test.
"""
from __future__ import annotations

import os
import signal
import sys

import pytest

from hev_msgs_py import compat_rclpy
from hev_msgs_py.nodes.runtime import StopRequest, spin_loop, spin_once_safe
from ros_helpers import ros_domain  # noqa: F401  (pytest fixture)

SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""Both signals go through the same flag."""
SIGNAL_AT = 3
"""Loop iteration (1-based) during which the signal is delivered."""
NODE_SCRIPT = os.path.join(os.path.dirname(__file__), "helpers", "stop_path_node.py")
"""A real rclpy node pair run by ``node_main`` that signals itself from a timer callback."""


@pytest.fixture
def handlers_restored():
    """SIGINT / SIGTERM handlers put back after the test (StopRequest.install replaces them)."""
    saved = {s: signal.getsignal(s) for s in SIGNALS}
    yield
    for s, h in saved.items():
        signal.signal(s, h)


class FakeContext:
    """An rclpy context stand-in: ``ok()`` until ``shutdown()``."""

    def __init__(self) -> None:
        self.up = True

    def ok(self) -> bool:
        return self.up

    def shutdown(self) -> None:
        self.up = False


class FakeExecutor:
    """Counts ``spin_once`` calls and runs ``action(call_number)`` inside each one."""

    def __init__(self, context, action=lambda n: None) -> None:
        self.context, self.action, self.calls = context, action, 0

    def spin_once(self, timeout_sec: float) -> None:
        self.calls += 1
        self.action(self.calls)


def _signal_on(n: int, sig: signal.Signals):
    """An action that delivers ``sig`` to this process on call ``n`` (the handler runs before
    ``os.kill`` returns control to the next bytecode, i.e. still inside the call)."""
    def action(call: int) -> None:
        if call == n:
            os.kill(os.getpid(), sig)
    return action


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_stop_request_turns_a_signal_into_a_flag(handlers_restored, sig):
    stop = StopRequest()
    stop.install()
    assert not stop()
    os.kill(os.getpid(), sig)                      # no KeyboardInterrupt, no exit
    assert stop() and stop.signal_name == sig.name
    os.kill(os.getpid(), SIGNALS[1 - SIGNALS.index(sig)])   # a second signal: still just the flag
    assert stop()


@pytest.mark.parametrize("where", ["fast", "slow", "poll"])
@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_spin_loop_ends_after_the_iteration_the_signal_lands_in(handlers_restored, where, sig):
    stop = StopRequest()
    stop.install()
    ctx = FakeContext()
    inject = _signal_on(SIGNAL_AT, sig)
    fast = FakeExecutor(ctx, inject if where == "fast" else lambda n: None)
    slow = FakeExecutor(ctx, inject if where == "slow" else lambda n: None)
    polls = []

    def poll():
        polls.append(len(polls) + 1)
        if where == "poll":
            inject(len(polls))
    spin_loop(fast, slow, poll, 0.0, slow_period_s=0.0, should_stop=stop)
    # the iteration the signal came in completes (slow spin, poll); no further one starts
    assert (fast.calls, slow.calls, len(polls)) == (SIGNAL_AT, SIGNAL_AT, SIGNAL_AT)
    assert ctx.ok()                                # the loop stopped, nothing shut rclpy down


def test_spin_loop_tolerates_an_error_only_once_the_context_is_down():
    ctx = FakeContext()

    def shut_mid_take(n: int) -> None:
        if n == SIGNAL_AT:
            ctx.shutdown()                         # the old handler's asynchronous shutdown ...
            raise RuntimeError("rcl_take failed: context invalid")     # ... inside the take
    fast, slow = FakeExecutor(ctx, shut_mid_take), FakeExecutor(ctx)
    spin_loop(fast, slow, lambda: None, 0.0, slow_period_s=0.0)
    assert fast.calls == SIGNAL_AT and slow.calls == SIGNAL_AT - 1
    # the same error with the context up is a real one: it propagates
    ctx2 = FakeContext()

    def fail(n: int) -> None:
        if n == SIGNAL_AT:
            raise RuntimeError("a callback bug")
    with pytest.raises(RuntimeError, match="a callback bug"):
        spin_loop(FakeExecutor(ctx2, fail), FakeExecutor(ctx2), lambda: None, 0.0,
                  slow_period_s=0.0)


def test_spin_once_safe_on_a_signal_and_on_shutdown_inside_the_wait(handlers_restored):
    rcl_error = compat_rclpy._rcl_error_type()
    assert rcl_error is not None                   # the installed rclpy has it
    ctx = FakeContext()
    stop = StopRequest()
    stop.install()
    ex = FakeExecutor(ctx, _signal_on(1, signal.SIGINT))
    assert spin_once_safe(ex, ctx, 0.0, stop) is False and ex.calls == 1
    assert spin_once_safe(ex, ctx, 0.0, stop) is False and ex.calls == 1   # never spins again

    def shutdown_inside(n: int) -> None:
        ctx2.shutdown()
        raise rcl_error("rcl_wait failed: context is shutdown")
    ctx2 = FakeContext()
    assert spin_once_safe(FakeExecutor(ctx2, shutdown_inside), ctx2, 0.0) is False

    def error_while_up(n: int) -> None:
        raise rcl_error("a real rcl error")
    ctx3 = FakeContext()
    with pytest.raises(rcl_error, match="a real rcl error"):
        spin_once_safe(FakeExecutor(ctx3, error_while_up), ctx3, 0.0)


@pytest.mark.ros
@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_node_main_stops_cleanly_on_a_signal_inside_a_timer_callback(ros_domain, sig):
    """A real ``node_main`` (rclpy, two executors): the signal is raised by the node itself from
    inside its per-step timer callback on tick 3, and a second one from inside the teardown; the
    process exits 0 after destroying io, then the node, then shutting rclpy down."""
    proc = ros_domain.start([sys.executable, NODE_SCRIPT, "--signal", sig.name, "--at-tick", str(SIGNAL_AT)],
                            name=f"stop_path_{sig.name}")
    code = proc.wait(60.0)
    out = proc.output()
    assert code == 0, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    lines = [ln for ln in out.splitlines() if ln.startswith("stop-path:")]
    assert lines == [f"stop-path: tick {n}" for n in range(1, SIGNAL_AT + 1)] + [
        "stop-path: destroy io, context ok True", "stop-path: destroy node, context ok True",
        "stop-path: node_main returned 0",
        "stop-path: context ok False"], out[-3000:]
