"""THE vehicle step: one powertrain call and its paper reward — every loop in the project takes it.

``VecHevEnv`` / ``HevEnv``, ``hev_sim.control.evaluate.rollout``, the trainer's
``PowertrainBatchEnv`` and the vehicle-sim node core (``hev_sim.nodes.core.SimCore``) all advance
their vehicles through :func:`drive_step`; each keeps only its own bookkeeping (which vehicles
are active, episode ends, what it records).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from hev_sim.envs.reward import RewardConfig, paper_reward

_DEFAULT_REWARD = RewardConfig()
"""The paper's reward weights (used when a caller gives none)."""


def drive_step(powertrain: Any, speed_mps, accel_mps2, power_eng_cmd_w, soc, dt_s: float,
               reward_cfg: RewardConfig | None = None):
    """Advance vehicles one step and score it.

    Args:
        powertrain: a ``hev_sim.model.powertrain.Powertrain`` (or anything with its ``step``).
        speed_mps, accel_mps2: the step's speed (m/s) and acceleration (m/s²), scalars or arrays.
        power_eng_cmd_w: engine power command, W (the powertrain projects it onto its limits).
        soc: state of charge at the start of the step, 0–1.
        dt_s: step length, s.
        reward_cfg: reward weights; None = the paper's.

    Returns:
        ``(result, reward, elec_equiv_g)``: the powertrain's ``StepResult``, the reward of the
        step (hev_sim.envs.reward.paper_reward, given the SoC at both ends) and its electric term in fuel-equivalent grams, as arrays of
        the inputs' shape.
    """
    r = powertrain.step(speed_mps, accel_mps2, power_eng_cmd_w, soc, dt_s=dt_s)
    reward, elec = paper_reward(np.asarray(r.fuel_g), np.asarray(r.power_batt_w),
                                np.asarray(r.soc_next), dt_s,
                                _DEFAULT_REWARD if reward_cfg is None else reward_cfg,
                                speed_mps=speed_mps, soc_start=soc)
    return r, reward, elec
