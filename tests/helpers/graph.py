"""Helpers of the graph tests: the sim's command line, seeded checkpoints, the actor's command,
waiting for a graph to come up, the launcher's argv."""
from __future__ import annotations

import functools
import sys
from pathlib import Path


REPO = Path(__file__).resolve().parents[2]
"""Repository root."""


LAUNCHER = REPO / "scripts" / "launch_graph.py"
"""The one-command graph launcher."""


CMD_TIMEOUT_S = 5.0
"""vehicle_sim ``cmd_timeout_s`` in the graph tests: a loaded 2-core CI machine can stall a
process for longer than the 0.25 s default, and a genuinely missed command still shows up as a
fallback (counted in the episode summary, which the tests assert to be zero)."""


SIM = ["-m", "hev_sim.nodes.vehicle_sim", "--cmd-timeout-s", str(CMD_TIMEOUT_S)]
"""vehicle_sim command line of the graph tests."""


EXACT_REL = 1e-8
"""Graph (infer) vs in-process ``evaluate``: the same cores, so they agree to rounding; anything
looser would hide a real divergence. Derivation: the node's numpy actor and evaluate's torch
actor both compute in float32 but sum in different orders, so a command differs by at most about
one float32 ulp (1.2e-7 relative; rounding errors ~uniform, σ ≈ 1.2e-7/√12 = 3.4e-8), and fuel
follows its command about proportionally. Over N engine-on steps with independent errors the
cycle's fuel then differs by ≈ σ/√N: 3.0e-9 on ECE15 (N ≈ 127, the shortest cycle these tests
run), 1.3e-9 on NEDC (N ≈ 725). Measured in process (numpy_actor vs ActorPolicy, write_checkpoint
seeds 6-8, 2026-12-22): ECE15 0.7-2.7e-9, NEDC 0.03-2.9e-9 fuel, final SoC identical. 1e-8 is
3.3σ of the ECE15 estimate and 3.5× the largest value measured."""


def write_checkpoint(path: Path, seed: int, hidden: tuple = (200, 100, 50)) -> Path:
    """A randomly initialised (seeded) DDPG agent saved in the project's checkpoint format."""
    import torch
    from hev_ems_agent.checkpoint import save_checkpoint
    from hev_ems_agent.config import DDPGConfig
    from hev_ems_agent.ddpg import StackedDDPG
    from hev_sim.envs.config import ObsNorm
    from hev_sim.model.params import prius
    ddpg = StackedDDPG(DDPGConfig(hidden_sizes=hidden), [torch.Generator().manual_seed(seed)],
                       [False])
    meta = {"architecture": {"hidden_sizes": list(hidden), "actor_layer_norm": False,
                             "state_dim": 3, "action_dim": 1},
            "obs_norm": ObsNorm.default().to_dict(),
            "power_eng_max_w": float(prius().engine.power_max_w), "seed": seed}
    return save_checkpoint(path, ddpg.agent_weights(0), meta)


@functools.lru_cache(maxsize=16)
def _actor(ckpt: str):
    from hev_ems_agent.checkpoint import load_actor
    from hev_sim.envs.config import ObsNorm
    actor, meta = load_actor(ckpt)
    return actor, meta, ObsNorm.from_dict(meta["obs_norm"])


def actor_command_w(ckpt: Path, soc: float, speed_mps: float, accel_mps2: float) -> float:
    """The engine power (W) the checkpoint's actor commands for one state."""
    actor, meta, norm = _actor(str(ckpt))
    obs = norm.normalise(soc, speed_mps, accel_mps2)
    return float(actor(obs[None, :])[0]) * float(meta["power_eng_max_w"])


def wait_graph_up(dom, probe, timeout_s: float = 60.0) -> None:
    """Wait until the sim's and agent's topics are visible to ``probe`` (start the player next)."""
    from hev_msgs_py import topics
    dom.wait_for_publishers(probe, topics.VEHICLE_ENERGY, 1, timeout_s=timeout_s)
    dom.wait_for_publishers(probe, topics.EMS_ENGINE_CMD, 1, timeout_s=timeout_s)
    dom.spin_for(0.3)                 # let endpoint matching finish after graph discovery


def launcher_cmd(*args: str) -> list[str]:
    """argv running the launcher with this interpreter."""
    return [sys.executable, str(LAUNCHER), *args]
