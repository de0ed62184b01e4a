"""rclpy's private pieces behind public-API fallbacks (the only module that touches them).

The graph nodes' hot path uses three things rclpy does not promise to keep:

* ``rclpy_implementation.WaitSet`` — one reusable rcl wait set for a node that only has
  subscriptions (:class:`SubscriptionWaiter`; ``SingleThreadedExecutor.spin_once`` rebuilds its
  wait set in Python on every call, several times slower: docs/architecture.md);
* ``Subscription.handle.take_message`` — taking a waiting message without an executor
  (:func:`take_one` / :func:`take_all`, for topics read once per step);
* ``rclpy._rclpy_pybind11.RCLError`` — the error rclpy raises when a call races a shutdown
  (:func:`is_rcl_error`);
* ``Node._parameters`` / ``Node._descriptors`` — forgetting a *read-only* parameter, which
  ``undeclare_parameter`` refuses (:func:`forget_parameter`; a managed node's cleanup must free
  the read-only parameters its configure declared, or configuring again fails).

Each is looked up once, at first use (nothing happens at import); when one is missing, the public
path takes over: an executor's ``spin_once`` instead of the wait set, a subscription callback
feeding an inbox (spun by a private executor) instead of ``take_message``, and matching the
exception's class name instead of the class. A version bump then costs speed, not correctness.
:func:`paths` says which path is in use.
"""
from __future__ import annotations

import collections
import time
import weakref
from functools import cache
from typing import Any

__all__ = ["is_rcl_error", "take_one", "take_all", "take_subscription", "SubscriptionWaiter",
           "subscription_waiter", "has_wait_set", "has_take_message", "paths", "forget_parameter"]


def _implementation() -> Any:
    """rclpy's C-extension module (``rclpy_implementation``), or None when it moved."""
    try:
        from rclpy.impl.implementation_singleton import rclpy_implementation
    except ImportError:
        return None
    return rclpy_implementation


@cache
def _rcl_error_type() -> type | None:
    impl = _implementation()
    err = getattr(impl, "RCLError", None)
    return err if isinstance(err, type) and issubclass(err, Exception) else None


@cache
def has_wait_set() -> bool:
    """True when rclpy's private ``WaitSet`` class is there."""
    return isinstance(getattr(_implementation(), "WaitSet", None), type)


@cache
def has_take_message() -> bool:
    """True when rclpy's subscription handles have the private ``take_message``."""
    return callable(getattr(getattr(_implementation(), "Subscription", None), "take_message", None))


def paths() -> dict[str, str]:
    """Which path each wrapper takes in this process: ``"private"`` or ``"public"``."""
    return {"wait_set": "private" if has_wait_set() and has_take_message() else "public",
            "take": "private" if has_take_message() else "public",
            "rcl_error": "private" if _rcl_error_type() is not None else "public"}


def is_rcl_error(exc: BaseException) -> bool:
    """True when ``exc`` is rclpy's ``RCLError`` (by class, or by class name if it moved)."""
    err = _rcl_error_type()
    if err is not None:
        return isinstance(exc, err)
    return any(c.__name__ == "RCLError" for c in type(exc).__mro__)


class _Inboxes:
    """Public take path for one node: its subscriptions' callbacks append to inboxes, and a
    private executor (created at the first take) runs those callbacks on demand."""

    def __init__(self, node: Any) -> None:
        self.node, self.inboxes, self.executor = node, [], None

    def pump(self) -> None:
        """Run the node's ready callbacks until no inbox grows."""
        if self.executor is None:
            from rclpy.executors import SingleThreadedExecutor
            self.executor = SingleThreadedExecutor(context=self.node.context)
            self.executor.add_node(self.node)
        while True:
            before = sum(map(len, self.inboxes))
            self.executor.spin_once(timeout_sec=0.0)
            if sum(map(len, self.inboxes)) == before:
                return


_NODES: "weakref.WeakKeyDictionary[Any, _Inboxes]" = weakref.WeakKeyDictionary()
_SUBS: "weakref.WeakKeyDictionary[Any, tuple[_Inboxes, collections.deque]]" = \
    weakref.WeakKeyDictionary()


def take_subscription(node: Any, msg_type: type, topic: str, qos: Any, raw: bool = False) -> Any:
    """A subscription on ``node`` (which no executor spins) to be read with :func:`take_all`."""
    inbox: collections.deque = collections.deque()
    sub = node.create_subscription(msg_type, topic, lambda msg: inbox.append(msg), qos, raw=raw)
    group = _NODES.setdefault(node, _Inboxes(node))
    group.inboxes.append(inbox)
    _SUBS[sub] = (group, inbox)
    return sub


def take_one(subscription: Any) -> Any:
    """The oldest message waiting on ``subscription``, or None.

    Private path: rclpy's ``take_message`` (what its executor calls internally). Public path:
    the subscription must come from :func:`take_subscription`; its node's callbacks are run and
    the inbox is read.
    """
    if has_take_message():
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        return None if taken is None else taken[0]
    entry = _SUBS.get(subscription)
    if entry is None:
        raise TypeError(f"subscription on {subscription.topic_name!r} was not created with "
                        "compat_rclpy.take_subscription; without rclpy's take_message it "
                        "cannot be taken")
    group, inbox = entry
    if not inbox:
        group.pump()
    return inbox.popleft() if inbox else None


def take_all(subscription: Any) -> list:
    """Messages waiting on a subscription that no executor spins, oldest first.

    One executor wake-up per step instead of one per message (docs/architecture.md).
    """
    out = []
    while (msg := take_one(subscription)) is not None:
        out.append(msg)
    return out


class SubscriptionWaiter:
    """``spin_once`` for a node that only has subscriptions, on one reusable rcl wait set.

    Build it with :func:`subscription_waiter`, which falls back to a public executor when the
    private wait set or take is missing.
    """

    def __init__(self, node: Any) -> None:
        self.subs = list(node.subscriptions)
        self.context = node.context
        self.wait_set = _implementation().WaitSet(len(self.subs), 0, 0, 0, 0, 0,
                                                  node.context.handle)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """Release the wait set (before the node's subscriptions are destroyed)."""
        del timeout_sec
        self.wait_set.clear_entities()
        self.wait_set.destroy_when_not_in_use()
        self.subs = []
        return True

    def spin_once(self, timeout_sec: float) -> None:
        """Wait up to ``timeout_sec`` for messages and run their callbacks."""
        if not self.subs:
            time.sleep(timeout_sec)
            return
        ws = self.wait_set
        ws.clear_entities()
        for sub in self.subs:
            ws.add_subscription(sub.handle)
        ws.wait(int(timeout_sec * 1e9))
        ready = ws.get_ready_entities("subscription")
        for sub in self.subs:
            if sub.handle.pointer in ready:
                msg = take_one(sub)         # the wait set is level-triggered: more waiting
                if msg is not None:         # messages wake the next wait at once, so one
                    sub.callback(msg)       # take per wake-up spares the empty take


def subscription_waiter(node: Any) -> Any:
    """The fastest ``spin_once`` object for a subscriptions-only node: a
    :class:`SubscriptionWaiter` when rclpy's private pieces are there, else a
    ``SingleThreadedExecutor`` holding ``node``. Both have ``spin_once``, ``shutdown``, ``context``.
    """
    if has_wait_set() and has_take_message():
        return SubscriptionWaiter(node)
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    return executor


def forget_parameter(node: Any, name: str) -> bool:
    """Undeclare parameter ``name`` of ``node``, read-only ones too; returns whether it is gone.

    The public ``undeclare_parameter`` serves every parameter it allows; a read-only one (which
    it refuses with ``ParameterImmutableException``) is dropped from rclpy's private
    ``_parameters`` / ``_descriptors`` maps. Where those are missing (a later rclpy), the
    parameter stays declared and False is returned.
    """
    if not node.has_parameter(name):
        return True
    if not node.describe_parameter(name).read_only:
        node.undeclare_parameter(name)
        return True
    params, descriptors = getattr(node, "_parameters", None), getattr(node, "_descriptors", None)
    if not (isinstance(params, dict) and isinstance(descriptors, dict)):
        return False
    params.pop(name, None)
    descriptors.pop(name, None)
    return not node.has_parameter(name)
