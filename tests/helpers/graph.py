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
"""Graph (infer) vs in-process ``evaluate``: the same cores, so they agree to rounding (the node's
numpy actor and evaluate's torch actor round float32 differently: 2.5e-9 relative measured on
NEDC fuel); anything looser would hide a real divergence."""


def start_infer_graph(dom, ckpt: Path, cycle: str) -> tuple:
    """Start ems_agent (infer on ``ckpt``), vehicle_sim and a cycle_player of ``cycle`` that waits
    (up to 600 s) for a second subscriber of its references: ``(agent, sim, player)``."""
    agent = dom.start(["-m", "hev_ems_agent.nodes.ems_agent", "--policy-path", str(ckpt)],
                      name="ems_agent")
    sim = dom.start(SIM, name="vehicle_sim")
    player = dom.start(["-m", "hev_sim.nodes.cycle_player", "--cycle", cycle,
                        "--min-subscribers", "2", "--start-timeout-s", "600"], name="player")
    return agent, sim, player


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


def sim_events(got, kind: str) -> list:
    """vehicle_sim's episode events of ``kind`` among the messages a probe collected."""
    from hev_msgs_py import conversions as cv
    return [e for e in map(cv.episode_event_from_msg, got.msgs)
            if e.kind == kind and e.info.get("source") == "vehicle_sim"]


def start_swap_graph(dom, probe, agent_cmd: list, player_cmd: list):
    """ems_agent (``agent_cmd``), vehicle_sim and the player started, the agent's parameter
    client ready; returns ``(agent process, set_path)``, ``set_path(p)`` setting policy_path
    on the running agent and returning its SetParametersResult."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    agent = dom.start(agent_cmd, name="ems_agent")
    dom.start(SIM, name="vehicle_sim")
    wait_graph_up(dom, probe)
    dom.start(player_cmd, name="player")
    client = AsyncParameterClient(probe, "ems_agent")
    assert client.wait_for_services(timeout_sec=30.0)

    def set_path(path):
        fut = client.set_parameters([Parameter("policy_path", value=str(path))])
        dom.spin_until(fut.done, 10.0, "set_parameters reply")
        return fut.result().results[0]
    return agent, set_path
