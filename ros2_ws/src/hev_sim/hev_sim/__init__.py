"""hev_sim: the Toyota Prius power-split model, driving cycles and baselines (ROS-free core).

Subpackages, lowest layer first (a module imports only from its own layer or lower ones):

* :mod:`hev_sim.units` — shared physical constants (a leaf);
* :mod:`hev_sim.model` — the components, the powertrain, maps and fuel accounting;
* :mod:`hev_sim.cycles` — the :class:`Cycle` container, loaders and the built-in library;
* :mod:`hev_sim.envs` — reward, env config / observation normalisation, ``HevEnv``, ``VecHevEnv``;
* :mod:`hev_sim.control` — the ``Policy`` interface, ``evaluate`` and the baselines (DP, ECMS, rule);
* :mod:`hev_sim.nodes` — the ROS-side node core (rclpy-free) and the rclpy nodes.

The short public names below (``from hev_sim import Powertrain, get_cycle, HevEnv``) resolve
lazily on first use, so importing one subpackage never imports the others.
"""
from __future__ import annotations

import importlib

__version__ = "0.1.0"

_PUBLIC = {
    "Powertrain": "hev_sim.model.powertrain", "StepResult": "hev_sim.model.states",
    "Limit": "hev_sim.model.operating_point",
    "PriusParams": "hev_sim.model.params", "prius": "hev_sim.model.params",
    "Cycle": "hev_sim.cycles.cycle", "CycleError": "hev_sim.cycles.cycle",
    "load_cycle_csv": "hev_sim.cycles.files",
    "get_cycle": "hev_sim.cycles.library", "cycle_set": "hev_sim.cycles.library",
    "available_cycles": "hev_sim.cycles.library", "load_cycle": "hev_sim.cycles.library",
    "RewardConfig": "hev_sim.envs.reward", "paper_reward": "hev_sim.envs.reward",
    "EnvConfig": "hev_sim.envs.config", "ObsNorm": "hev_sim.envs.config",
    "EpisodeSummary": "hev_sim.envs.config",
    "HevEnv": "hev_sim.envs.hev_env", "VecHevEnv": "hev_sim.envs.vec_env",
    "Policy": "hev_sim.control.policy", "PolicyInput": "hev_sim.control.policy",
    "evaluate": "hev_sim.control.evaluate", "evaluate_many": "hev_sim.control.evaluate",
    "EvalResult": "hev_sim.control.evaluate",
}
"""Public name → the module that defines it."""

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    """Resolve a public name from its home module on first access (PEP 562)."""
    try:
        module = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'hev_sim' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
