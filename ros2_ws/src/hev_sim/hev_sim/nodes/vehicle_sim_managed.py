"""vehicle_sim_managed: vehicle_sim as an rclpy lifecycle node (:mod:`hev_sim.nodes.lifecycle`).

Configure declares the parameters and builds the model and the topics; while not active the
node queues episode starts but neither begins an episode nor steps: no state goes out, a
command that arrives is held (the latest one) and applied on activate. Deactivate pauses a
running episode where it is; activate resumes it. Run ``vehicle_sim_managed --help`` for the
parameters (vehicle_sim's).
"""
from __future__ import annotations

import sys

from hev_sim.nodes.core import VehicleSimConfig
from hev_sim.nodes.lifecycle import managed, managed_main
from hev_sim.nodes.vehicle_sim import NODE_NAME, VehicleSim


class ManagedVehicleSim(managed(VehicleSim, NODE_NAME)):
    """VehicleSim whose stepping waits for the ``active`` state."""

    lc_held = None
    """The latest command received while not active (applied on activate)."""

    def _maybe_begin(self) -> None:
        if self.lc_active:
            super()._maybe_begin()

    def _maybe_publish_state(self) -> None:
        if self.lc_active:
            super()._maybe_publish_state()

    def _on_cmd(self, msg) -> None:
        if self.lc_active:
            super()._on_cmd(msg)
        else:
            self.lc_held = msg

    def _on_tick(self) -> None:
        if self.lc_active:
            super()._on_tick()

    def on_activated(self) -> None:
        """Begin a queued episode, or resume the paused one (its held command first)."""
        held, self.lc_held = self.lc_held, None
        if held is not None:
            self._on_cmd(held)
        self._maybe_begin()
        self._maybe_publish_state()


def main(argv: list[str] | None = None) -> int:
    """Console entry point: ``vehicle_sim_managed [--flags] [--ros-args ...]``."""
    return managed_main(argv, VehicleSimConfig, NODE_NAME, __doc__, ManagedVehicleSim,
                        lambda node: {"fast_timeout_s": min(0.005, node.cfg.cmd_timeout_s / 4)})


if __name__ == "__main__":
    sys.exit(main())
