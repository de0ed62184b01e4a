"""Managed (rclpy lifecycle) variants of the graph nodes, for stacks run by an orchestrator.

:func:`managed` turns a graph node class whose ``__init__(overrides)`` declares its parameters,
loads what it needs and creates its entities (``VehicleSim``, ``EmsAgent``) into an
``rclpy.lifecycle`` node with the standard ``lifecycle_msgs`` services under the node's own name
(``<node>/change_state``, ``<node>/get_state``, …):

==============  ==========================================================================
transition      what happens
==============  ==========================================================================
(start)         only the node and its lifecycle services exist (state ``unconfigured``)
configure       the class's ``__init__``: parameters declared (``--ros-args -p`` overrides and
                the ``--flags`` apply), cycle / policy loaded, topics and services created.
                Any error (a policy that cannot be used, a bad parameter) fails the
                transition: the reason is logged, everything made so far is freed, the node
                stays ``unconfigured`` and can be configured again
activate        the node starts publishing commands / stepping (:attr:`ManagedMixin.lc_active`)
deactivate      it stops (the agent sends no command, so vehicle_sim falls back after its
                ``cmd_timeout_s``; vehicle_sim pauses its episode); entities stay
cleanup         every entity, helper node, parameter and parameter callback made by configure
                is destroyed
shutdown        from any state: freed as by cleanup, then the process exits 0
==============  ==========================================================================

The subclasses (``hev_sim.nodes.vehicle_sim_managed``, ``hev_ems_agent.nodes.ems_agent_managed``)
say which callbacks :attr:`lc_active` gates. Unmanaged nodes (``vehicle_sim``, ``ems_agent``)
stay the default; the managed ones are second entry points (``vehicle_sim_managed``,
``ems_agent_managed``). Everything runs in the node's one spin thread, so a transition always
falls between two steps.
"""
from __future__ import annotations

import sys
from typing import Any, Callable

from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn
from rclpy.node import Node

from hev_msgs_py.nodes import runtime
from hev_sim import configtools

OK, FAIL = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
HELPER_NODES = ("io", "refs", "taken")
"""Attributes under which the graph nodes keep their per-step helper nodes."""
_ENTITY_KINDS = (("publishers", "destroy_publisher"), ("subscriptions", "destroy_subscription"),
                 ("services", "destroy_service"), ("clients", "destroy_client"),
                 ("timers", "destroy_timer"))


class DeferredNode(Node):
    """A Node whose ``__init__`` runs once: the managed class builds the bare node at start,
    and the wrapped class's own ``super().__init__(name)`` (run again at configure) is a no-op."""

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        if getattr(self, "_deferred_ready", False):
            return
        self._deferred_ready = True
        super().__init__(node_name, **kwargs)


class ManagedMixin(LifecycleNodeMixin):
    """Lifecycle transitions around a graph node class (module docstring); first base."""

    node_cls: type = Node
    """The wrapped graph node class (set by :func:`managed`)."""
    node_name_default: str = ""
    """The node's name (set by :func:`managed`)."""

    def __init__(self, overrides: dict | None = None) -> None:
        DeferredNode.__init__(self, self.node_name_default)
        LifecycleNodeMixin.__init__(self)
        srv = self._service_change_state
        srv.callback = self._guarded_change_state(srv.callback)
        self.overrides = overrides or {}
        self.lc_active = False
        """True between activate and deactivate: the gated callbacks run."""
        self.lc_generation = 0
        """Bumped by each configure and cleanup (the run loop rebuilds its fast executor)."""
        self.lc_stop = False
        """Set by shutdown: the run loop ends."""
        self.lc_trash: list[Node] = []
        """Helper nodes freed by cleanup, destroyed by the run loop once it stopped spinning them."""
        self._lc_before: dict | None = None
        self.io = None

    def _guarded_change_state(self, change_state: Callable) -> Callable:
        """rclpy's change_state handler, answering ``success: false`` for a transition that
        the current state does not have (rclpy raises RCLError there, which ends the node)."""
        from hev_msgs_py.compat_rclpy import is_rcl_error

        def handler(request, response):
            try:
                return change_state(request, response)
            except Exception as exc:  # noqa: BLE001 — only rclpy's RCLError is answered
                if not is_rcl_error(exc):
                    raise
                self.get_logger().warn(f"transition {request.transition.id} "
                                       f"{request.transition.label!r} refused in state "
                                       f"{self._state_machine.current_state[1]}: {exc}")
                response.success = False
                return response
        return handler

    # -- what configure made, and freeing it -------------------------------------------
    def _snapshot(self) -> dict:
        return {"entities": {kind: set(map(id, getattr(self, kind))) for kind, _ in _ENTITY_KINDS},
                "params": set(self._parameters), "callbacks": list(self._on_set_parameters_callbacks),
                "attrs": set(vars(self))}

    def _free(self) -> None:
        """Destroy what configure made (entities, helper nodes, parameters, callbacks)."""
        before = self._lc_before
        if before is None:
            return
        for kind, destroy in _ENTITY_KINDS:
            for entity in [e for e in getattr(self, kind) if id(e) not in before["entities"][kind]]:
                getattr(self, destroy)(entity)
        for cb in [c for c in self._on_set_parameters_callbacks if c not in before["callbacks"]]:
            self.remove_on_set_parameters_callback(cb)
        from hev_msgs_py.compat_rclpy import forget_parameter
        for name in set(self._parameters) - before["params"]:
            forget_parameter(self, name)          # read-only ones too (vehicle_sim's are)
        self.lc_trash += [getattr(self, a) for a in HELPER_NODES
                          if isinstance(getattr(self, a, None), Node)]
        for attr in set(vars(self)) - before["attrs"]:
            if not attr.startswith("_"):         # the node's own state, not rclpy's
                delattr(self, attr)
        self.io, self._lc_before, self.lc_active = None, None, False
        self.lc_generation += 1

    # -- transitions ------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        self._lc_before = self._snapshot()
        try:
            self.node_cls.__init__(self, self.overrides)
        except Exception as exc:  # noqa: BLE001 - a load error, a bad parameter: all refused
            self.get_logger().error(f"configure failed: {exc}")
            self._free()
            return FAIL
        self.lc_generation += 1
        self.get_logger().info("configured (inactive: activate to start)")
        return OK

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.lc_active = True
        self.on_activated()
        self.get_logger().info("active")
        return OK

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.lc_active = False
        self.get_logger().info("inactive")
        return OK

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._free()
        self.get_logger().info("cleaned up (unconfigured)")
        return OK

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._free()
        self.lc_stop = True
        self.get_logger().info(f"shut down from {state.label}")
        return OK

    def on_error(self, state) -> TransitionCallbackReturn:
        self._free()
        return OK

    def on_activated(self) -> None:
        """Hook: resume work that waited for activation (default: nothing)."""

    def poll(self) -> None:
        """The wrapped node's poll while active (nothing before configure or while inactive)."""
        if self.lc_active:
            self.node_cls.poll(self)


def managed(node_cls: type, name: str) -> type:
    """The managed class of ``node_cls`` (bases: mixin, the class, :class:`DeferredNode`)."""
    return type(f"{node_cls.__name__}Lifecycle", (ManagedMixin, node_cls, DeferredNode),
                {"node_cls": node_cls, "node_name_default": name,
                 "__doc__": f"{node_cls.__name__} as a lifecycle node (hev_sim.nodes.lifecycle)."})


def run_managed(node: ManagedMixin, run_kwargs: Callable, should_stop: Callable) -> None:
    """Spin a managed node until shutdown: its lifecycle services always, its per-step helper
    node (fast executor, rebuilt after each configure) once configured."""
    from rclpy.executors import SingleThreadedExecutor
    slow = SingleThreadedExecutor()
    slow.add_node(node)
    stop = lambda: should_stop() or node.lc_stop  # noqa: E731
    try:
        while not stop():
            gen = node.lc_generation
            if node.io is None:
                if not runtime.spin_once_safe(slow, node.context, runtime.SLOW_PERIOD_S, stop):
                    break
            else:
                fast = runtime.fast_executor(node.io)
                try:
                    runtime.spin_loop(fast, slow, node.poll, run_kwargs(node)["fast_timeout_s"],
                                      runtime.SLOW_PERIOD_S,
                                      should_stop=lambda: stop() or node.lc_generation != gen)
                finally:
                    fast.shutdown(timeout_sec=1.0)
            while node.lc_trash:
                node.lc_trash.pop().destroy_node()
    finally:
        slow.shutdown(timeout_sec=1.0)


def managed_main(argv, cfg_cls: type, name: str, doc: str | None, managed_cls: type,
                 run_kwargs: Callable = lambda node: {"fast_timeout_s": 0.01}) -> int:
    """Console entry point of a managed node: flags as the unmanaged node's (validated now,
    applied at configure), then spin until a shutdown transition, SIGINT or SIGTERM."""
    from rclpy.executors import ExternalShutdownException
    argv = list(sys.argv if argv is None else argv)
    overrides, ros_argv = runtime.parse_node_flags(argv, cfg_cls, name, doc, configtools.from_dict)
    stop = runtime.start_ros(ros_argv)
    node = None
    try:
        node = managed_cls(overrides)
        node.get_logger().info(f"{name} (managed) up: unconfigured; configure, then activate")
        run_managed(node, run_kwargs, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if node.io is not None:
                runtime.destroy_node_pair(node)
            else:
                node.destroy_node()
        runtime.try_shutdown()
    return 0
