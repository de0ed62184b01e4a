"""Is a loaded checkpoint safe to act with? Checked before it replaces the running policy.

The checkpoint *file* schema (keys, types, shapes) is :mod:`hev_ems_agent.checkpoint`'s concern;
this module judges the loaded *values*, the way the agent will use them:

1. every tensor is floating point and finite (a NaN weight makes every command NaN);
2. the observation normalisation has finite means and finite, positive scales;
3. ``power_eng_max_w`` (the action scale) is finite and > 0;
4. the actor maps 3 inputs to 1 output, and a forward pass on probe states — the corners and
   centre of the state box the agent will clip its inputs to (SoC 0–1, speed 0–v_max,
   acceleration ±a_max) — gives finite fractions in [0, 1].

:func:`check_policy` raises :class:`PolicyCheckError` naming the first failure; the caller (the
agent core, in infer and train mode) calls it before touching its current policy.
"""
from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from hev_ems_agent.errors import HevEmsAgentError

__all__ = ["PolicyCheckError", "check_policy", "probe_states"]


class PolicyCheckError(HevEmsAgentError):
    """A loaded checkpoint is unusable; the message names the tensor / field and the value."""


def probe_states(bounds: Any) -> np.ndarray:
    """(9, 3) physical probe states: the 8 corners and the centre of the clipped state box."""
    box = ((0.0, 1.0), (0.0, bounds.speed_max_mps), (-bounds.accel_max_mps2, bounds.accel_max_mps2))
    corners = [list(c) for c in itertools.product(*box)]
    return np.array(corners + [[0.5 * (lo + hi) for lo, hi in box]], dtype=np.float64)


def _check_tensors(weights: dict, where: str) -> None:
    import torch
    for name, tensor in weights.items():
        if not isinstance(tensor, torch.Tensor) or not tensor.is_floating_point():
            raise PolicyCheckError(f"{where}: weight {name!r} is not a floating-point tensor")
        if not bool(torch.isfinite(tensor).all()):
            bad = int((~torch.isfinite(tensor)).sum())
            raise PolicyCheckError(f"{where}: weight {name!r} has {bad} NaN/inf value(s)")


def check_policy(weights: dict, meta: dict, where: str, bounds: Any = None):
    """Validate a loaded checkpoint; returns its :class:`hev_sim.envs.config.ObsNorm`.

    Args:
        weights: the state dict (``actor.*`` and ``critic.*`` tensors).
        meta: the checkpoint metadata (``architecture``, ``obs_norm``, ``power_eng_max_w``).
        where: what to name in errors (the path).
        bounds: :class:`hev_msgs_py.bounds.Bounds` of the probe box (default: the Prius's).

    Raises:
        PolicyCheckError: the first failed check, with the value.
    """
    from hev_ems_agent.checkpoint import actor_forward_fn
    from hev_sim.envs.config import ObsNorm
    from hev_sim.nodes.message_bounds import message_bounds
    _check_tensors(weights, where)
    try:
        norm = ObsNorm.from_dict(meta["obs_norm"])
    except (KeyError, TypeError, ValueError) as exc:
        raise PolicyCheckError(f"{where}: obs_norm unusable ({exc}); scales must be finite "
                               "and > 0") from None
    power = meta.get("power_eng_max_w")
    if isinstance(power, bool) or not isinstance(power, (int, float)) \
            or not math.isfinite(power) or power <= 0:
        raise PolicyCheckError(f"{where}: power_eng_max_w = {power!r}; the action scale must be "
                               "a finite power > 0 W")
    arch = meta.get("architecture", {})
    dims = (arch.get("state_dim", 3), arch.get("action_dim", 1))
    if dims != (3, 1):
        raise PolicyCheckError(f"{where}: actor maps {dims[0]} inputs to {dims[1]} outputs; this "
                               "agent needs 3 (SoC, v, a) → 1 (engine power fraction)")
    probes = probe_states(bounds or message_bounds())
    obs = norm.normalise(probes[:, 0], probes[:, 1], probes[:, 2])
    actor = actor_forward_fn(weights, tuple(arch["hidden_sizes"]),
                             bool(arch.get("actor_layer_norm", False)))
    frac = np.asarray(actor(obs), dtype=np.float64)
    if frac.shape != (len(probes),) or not np.all(np.isfinite(frac)) \
            or frac.min() < 0.0 or frac.max() > 1.0:
        raise PolicyCheckError(f"{where}: the actor's probe pass gave {np.round(frac, 4)}; "
                               "expected finite fractions in [0, 1]")
    return norm
