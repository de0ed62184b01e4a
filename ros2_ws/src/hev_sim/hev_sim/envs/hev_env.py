"""Gymnasium environment: energy management of a Toyota Prius power-split HEV over driving cycles.

## Description

A backward-facing (quasi-static) Prius model (:class:`hev_sim.model.powertrain.Powertrain`) follows a
driving cycle exactly; the agent chooses, every ``dt_s``, how much power the engine delivers; the
battery supplies or absorbs the rest of the wheel demand. The goal of Xu et al. ("A Comparative
Study of Deep Reinforcement Learning-based Transferable Energy Management Strategies for HEVs")
is to burn little fuel while holding the state of charge near SoC_ref.

## Action Space

``Box(0, 1, (1,), float32)``:

| Num | Action | Min | Max | Unit |
|-----|--------|-----|-----|------|
| 0 | engine power command fraction (``config.action``, :mod:`hev_sim.envs.action`) | 0 | 1 | – |

By default (``ActionConfig(kind="engine_off")``) a < 0.1 switches the engine off and [0.1, 1]
spans [500 W, 56 kW]; ``kind="linear"`` is the paper's a · 56 kW. Values outside [0, 1] are
clipped. The simulator projects the command onto what the engine, the machines and the battery
allow; ``info["action_applied"]`` is the fraction standing for the power actually applied
(``env.action_map.to_frac``) — store that, not the raw action, in a replay buffer.

## Observation Space

``Box(low, high, (3,), float32)``, normalised as ``(x − mean) / scale`` by :class:`ObsNorm`
(``env.obs_norm``; saved with checkpoints via ``to_dict``):

| Num | Observation | physical range | default mean | default scale |
|-----|-------------|----------------|--------------|---------------|
| 0 | SoC at the start of step k | 0 – 1 | 0.6 | 0.2 |
| 1 | mean speed of step k, ``speed_mps[k]`` | 0 – max, m/s | 12.86 (source cycles) | 9.43 (std) |
| 2 | acceleration of step k, ``accel_mps2[k]`` | min – max, m/s² | ≈ 0 | 0.616 (std) |

The default normalisation (:meth:`ObsNorm.default`) comes from the paper's source cycles
(``DEFAULT_NORM_CYCLES``, the trainer's default too), so source
and target agents share it; ``low``/``high`` are the normalised physical ranges of this env's
cycles. After the last step the observation is (final SoC, last trace speed, 0).

## Rewards

:func:`hev_sim.envs.reward.paper_reward` in ``config.reward.basis``. The default, ``"aligned"``:
``r = −{fuel_g + E_pack·(SoC₋ − SoC₊)/(η·LHV) + μ·[(SoC₊ − 0.6)² − (SoC₋ − 0.6)²] + w·d(SoC₊)²}``
— fuel plus the stored-energy change valued in fuel, a charge-sustaining potential and a wall
outside [0.40, 0.80]; the episode's return is minus the SoC-corrected fuel (g) minus
μ·(SoC_N − 0.6)². Per 1 s step roughly [−10, +5]. The paper's text (``"project"``):
``r = −{α·[fuel_g + elec_equiv_g] + β·|SoC_ref − SoC|ⁿ}`` with the battery's terminal energy in
fuel-equivalent grams, α = 1, β = 350, n = 2, SoC_ref = 0.6, per step in [−130, +2]; and the
paper's code (``"paper_code"``). See the reward module.

## Starting State

SoC = ``config.soc_init`` (0.6) plus a uniform offset in ±``soc_init_spread`` (0 by default),
at step 0 of the next cycle: cycles of the set are driven in order (``cycle_order="sequential"``;
``reset(seed=...)`` restarts at the first) or drawn uniformly (``"random"``).
``reset(options={"cycle": name, "soc": x})`` forces both.

## Episode End

An episode is one cycle. After its last step ``truncated`` is True (the default,
``end_of_cycle="truncate"``: the observation holds no time, so the end is a time limit and
learners should bootstrap through it) or ``terminated`` is True (``end_of_cycle="terminate"``).
The simulator enforces the SoC window itself, so nothing else ends an episode.

## Version History

* v0: first version (this project).
"""
from __future__ import annotations

import os
from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from hev_sim.cycles.cycle import Cycle, CycleError
from hev_sim.cycles.library import get_cycle
from hev_sim.envs.config import EnvConfig, ObsNorm
from hev_sim.envs.vec_env import VecHevEnv

OBS_BOUND_MARGIN = 1e-3
"""Slack added to the observation bounds so float32 rounding never leaves the Box."""

__all__ = ["HevEnv", "ENV_ID"]


CycleSpec = Cycle | str | os.PathLike | Sequence[Cycle | str | os.PathLike] | None
"""A cycle, a cycle name or file path, a sequence of them, or None (the config's set)."""


def _as_cycles(cycles: CycleSpec, config: EnvConfig) -> tuple[Cycle, ...]:
    if cycles is None:
        return config.resolve_cycles()
    items = [cycles] if isinstance(cycles, (Cycle, str, os.PathLike)) else list(cycles)
    out = tuple(get_cycle(str(c), config.dt_s) if isinstance(c, (str, os.PathLike)) else c
                for c in items)
    if not out:
        raise CycleError("HevEnv needs at least one cycle")
    return out


class HevEnv(gym.Env):
    """One Prius over a cycle or a set of cycles (see the module docstring for the full spec)."""

    metadata = {"render_modes": []}

    def __init__(self, cycles: CycleSpec = None,
                 config: EnvConfig | None = None, *, powertrain: Any = None,
                 obs_norm: ObsNorm | None = None, render_mode: str | None = None) -> None:
        """Create the env.

        Args:
            cycles: a Cycle, a cycle name or file path, or a sequence of them (default:
                ``config.cycles``).
            config: :class:`EnvConfig` (default values = the paper's).
            powertrain: a ``hev_sim.model.powertrain.Powertrain``-like model (default ``Powertrain()``).
            obs_norm: normalisation (default :meth:`ObsNorm.default`).
            render_mode: must be None (no rendering).
        """
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported; use None")
        self.config = config if config is not None else EnvConfig()
        self.cycles = _as_cycles(cycles, self.config)
        self._vec = VecHevEnv(1, [self.cycles], self.config, powertrain=powertrain,
                              obs_norm=obs_norm, autoreset=False)
        self.obs_norm = self._vec.obs_norm
        self.powertrain = self._vec.powertrain
        self.power_max_w = self._vec.power_max_w
        low, high = self.obs_norm.bounds(self.cycles)
        self.observation_space = gym.spaces.Box(low - OBS_BOUND_MARGIN, high + OBS_BOUND_MARGIN,
                                                shape=(3,), dtype=np.float32)
        self.action_space = gym.spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        self.render_mode = None
        self._pos = 0
        self._done = True

    @property
    def cycle(self) -> Cycle:
        """The cycle of the current episode."""
        return self._vec.current_cycle(0)

    def _pick_cycle(self, options: dict[str, Any]) -> int:
        ids = [self._vec.cycle_id(c) for c in self.cycles]
        if "cycle" in options:
            want = options["cycle"]
            for c, cid in zip(self.cycles, ids):
                if c is want or (isinstance(want, str) and c.name.lower() == want.lower()):
                    return cid
            raise CycleError(f"options['cycle'] = {want!r} is not one of this env's cycles "
                             f"{[c.name for c in self.cycles]}")
        if self.config.cycle_order == "random":
            return ids[int(self.np_random.integers(len(ids)))]
        cid = ids[self._pos % len(ids)]
        self._pos += 1
        return cid

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; returns ``(obs, info)`` with ``info["cycle"]`` the cycle name."""
        super().reset(seed=seed)
        options = dict(options or {})
        if seed is not None:
            self._pos = 0
        cid = self._pick_cycle(options)
        if "soc" in options:
            soc = float(options["soc"])
        else:
            spread = self.config.soc_init_spread
            offset = float(self.np_random.uniform(-spread, spread)) if spread > 0 else 0.0
            soc = float(np.clip(self.config.soc_init + offset, 0.0, 1.0))
        self._vec.reset_env(0, cycle_id=cid, soc=soc)
        self._done = False
        return self._vec.observe()[0], {"cycle": self.cycle.name, "soc": soc}

    def step(self, action):
        """Apply one engine-power fraction; returns ``(obs, reward, terminated, truncated, info)``.

        ``info`` holds scalars: ``action_applied, fuel_g, soc, power_batt_w, power_eng_w,
        elec_equiv_g, limit_flags, power_unmet_w, step, cycle``, and at the episode's end
        ``episode`` (an :class:`EpisodeSummary`).
        """
        if self._done:
            raise RuntimeError("episode is over (or never started); call reset() first")
        obs, reward, term, trunc, vinfo = self._vec.step(np.asarray(action, dtype=np.float64).reshape(1))
        info: dict[str, Any] = {k: v[0].item() for k, v in vinfo.items()
                                if isinstance(v, np.ndarray) and k not in ("final_obs", "cycle_id")}
        info["cycle"] = self.cycle.name
        if vinfo["episodes"]:
            info["episode"] = vinfo["episodes"][0]
            self._done = True
        return obs[0], float(reward[0]), bool(term[0]), bool(trunc[0]), info


ENV_ID = "hev_sim/HevEnv-v0"
"""Gymnasium registry id: ``gymnasium.make("hev_sim/HevEnv-v0", cycles="UDDS")``."""
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="hev_sim.envs.hev_env:HevEnv")
