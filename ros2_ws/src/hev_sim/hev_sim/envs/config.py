"""Shared pieces of the HEV environments: :class:`EnvConfig`, :class:`ObsNorm`, episode summaries.

``hev_sim.envs.hev_env`` (the single-vehicle ``gymnasium.Env``) and ``hev_sim.envs.vec_env`` (N vehicles as
arrays) both build on these (also importable as ``from hev_sim import EnvConfig, ObsNorm``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

import numpy as np

from hev_sim.configtools import ConfigError
from hev_sim.cycles.cycle import Cycle, CycleError
from hev_sim.cycles.library import cycle_set
from hev_sim.envs.action import ActionConfig
from hev_sim.envs.reward import RewardConfig, check_ranges
from hev_sim.model.accounting import fuel_l_per_100km, soc_corrected_fuel_g

SOC_NORM_MEAN = 0.6
"""SoC normalisation centre: the reward's default SoC_ref (paper: 0.6)."""
SOC_NORM_SCALE = 0.2
"""SoC normalisation scale: half of a 0.4–0.8 operating window, so that window maps to ±1."""
DEFAULT_NORM_CYCLES: tuple[str, ...] = ("source",)
"""Cycles (or sets) whose speed/acceleration statistics fix the project-wide default observation
normalisation — the one definition: :meth:`ObsNorm.default`, the trainer's ``norm_cycles`` and
the online learner all use it (the paper's source cycles; source and target agents share it)."""
OBS_NAMES = ("soc", "speed_mps", "accel_mps2")
"""Observation components, in order."""


@dataclass(frozen=True)
class EnvConfig:
    """Configuration of HevEnv / VecHevEnv (the cycles, start state, reward and episode end)."""

    cycles: str = "target"
    """Cycle set name (source, target, all) or comma-separated cycle names / files the env drives."""
    dt_s: float = field(default=1.0, metadata={"range": (0.01, 10.0)})
    """Simulation step, s (cycles are resampled to it)."""
    soc_init: float = field(default=0.6, metadata={"range": (0.0, 1.0)})
    """State of charge at the start of each episode (paper: 0.6)."""
    soc_init_spread: float = field(default=0.0, metadata={"range": (0.0, 0.5)})
    """Half-width of a uniform random offset added to soc_init at reset (0 = deterministic)."""
    cycle_order: Literal["sequential", "random"] = "sequential"
    """How the next episode's cycle is chosen from the set: in order, or uniformly at random."""
    end_of_cycle: Literal["truncate", "terminate"] = "truncate"
    """Cycle end sets truncated (time limit: obs has no time, so bootstrap) or terminated."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """Reward basis and weights (hev_sim.envs.reward; default: the fuel-aligned basis)."""
    action: ActionConfig = field(default_factory=ActionConfig)
    """How the action fraction maps to engine power (hev_sim.envs.action; default: engine_off)."""

    def __post_init__(self) -> None:
        check_ranges(self)
        for name, allowed in (("cycle_order", ("sequential", "random")),
                              ("end_of_cycle", ("truncate", "terminate"))):
            if getattr(self, name) not in allowed:
                raise ConfigError(f"config field '{name}': {getattr(self, name)!r} is not one of "
                                  f"{list(allowed)}")

    def resolve_cycles(self) -> tuple[Cycle, ...]:
        """The ordered cycles named by :attr:`cycles`, at :attr:`dt_s`."""
        return cycle_set(self.cycles, self.dt_s)


def norm_cycles(names: Sequence[str], dt_s: float = 1.0) -> list[Cycle]:
    """The cycles of ``names`` in order: each a set name (source, target, all) or a cycle name."""
    out: list[Cycle] = []
    for n in names:
        out += list(cycle_set(n, dt_s))
    return out


def stack_state(soc, speed_mps, accel_mps2) -> np.ndarray:
    """(…, 3) float64 array of (soc, speed_mps, accel_mps2), broadcast together."""
    return np.stack(np.broadcast_arrays(np.asarray(soc, np.float64), np.asarray(speed_mps, np.float64),
                                        np.asarray(accel_mps2, np.float64)), axis=-1)


def normalise_rows(x: np.ndarray, mean: np.ndarray, inv_scale: np.ndarray) -> np.ndarray:
    """THE observation normalisation ``(x − mean) · (1 / scale)`` as float32, for (…, 3) states.

    ``mean`` and ``inv_scale`` broadcast against ``x``: (3,) for one normalisation, (K, 3) for one
    per row (the trainer's agents). :class:`ObsNorm` and every other user call this.
    """
    return ((x - mean) * inv_scale).astype(np.float32)


@dataclass(frozen=True)
class ObsNorm:
    """Affine observation normalisation ``obs = (x − mean) / scale`` for x = (SoC, v m/s, a m/s²)."""

    mean: tuple[float, float, float]
    """Centre of (soc, speed_mps, accel_mps2)."""
    scale: tuple[float, float, float]
    """Scale (> 0) of (soc, speed_mps, accel_mps2)."""

    def __post_init__(self) -> None:
        mean = tuple(float(x) for x in self.mean)
        scale = tuple(float(x) for x in self.scale)
        if len(mean) != 3 or len(scale) != 3:
            raise ValueError(f"ObsNorm needs 3 means and 3 scales for {OBS_NAMES}, got {mean}, {scale}")
        if not all(s > 0 and np.isfinite(s) for s in scale) or not all(np.isfinite(mean)):
            raise ValueError(f"ObsNorm scale must be finite and > 0, got {scale}")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "_mean", np.asarray(mean))
        object.__setattr__(self, "_inv", 1.0 / np.asarray(scale))

    def normalise(self, soc, speed_mps, accel_mps2) -> np.ndarray:
        """Normalised observation, float32 array of shape (..., 3)."""
        return normalise_rows(stack_state(soc, speed_mps, accel_mps2), self._mean, self._inv)

    def normalise_scalar(self, soc: float, speed_mps: float, accel_mps2: float) -> np.ndarray:
        """Fast path of :meth:`normalise` for one state of Python floats: (3,) float32.

        The same float64 arithmetic then one cast, so bit-identical to :meth:`normalise`, without
        numpy's per-call overhead (the ROS agent node calls it once per step).
        """
        m, inv = self.mean, self._inv
        return np.array(((soc - m[0]) * inv[0], (speed_mps - m[1]) * inv[1],
                         (accel_mps2 - m[2]) * inv[2]), dtype=np.float32)

    def normalise_1d(self, soc: np.ndarray, speed_mps: np.ndarray, accel_mps2: np.ndarray) -> np.ndarray:
        """Fast path of :meth:`normalise` for three (N,) float arrays: (N, 3) float32."""
        out = np.empty((soc.shape[0], 3), dtype=np.float32)
        m, inv = self.mean, self._inv
        out[:, 0] = (soc - m[0]) * inv[0]
        out[:, 1] = (speed_mps - m[1]) * inv[1]
        out[:, 2] = (accel_mps2 - m[2]) * inv[2]
        return out

    def denormalise(self, obs) -> np.ndarray:
        """Physical (soc, speed_mps, accel_mps2), shape (..., 3), from normalised obs."""
        return np.asarray(obs, np.float64) / self._inv + self._mean

    @classmethod
    def from_cycles(cls, cycles: Sequence[Cycle], soc_mean: float = SOC_NORM_MEAN,
                    soc_scale: float = SOC_NORM_SCALE) -> "ObsNorm":
        """Speed and acceleration z-scores over all steps of ``cycles``; SoC by centre/scale given."""
        if not cycles:
            raise CycleError("ObsNorm.from_cycles needs at least one cycle")
        v = np.concatenate([c.speed_mps for c in cycles])
        a = np.concatenate([c.accel_mps2 for c in cycles])
        return cls(mean=(soc_mean, float(v.mean()), float(a.mean())),
                   scale=(soc_scale, float(v.std()), float(a.std())))

    @classmethod
    def default(cls) -> "ObsNorm":
        """The project-wide normalisation: :meth:`from_cycles` over :data:`DEFAULT_NORM_CYCLES`.

        Source and target agents share it, so a transferred network sees the same input scale.
        """
        return cls.from_cycles(norm_cycles(DEFAULT_NORM_CYCLES))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for checkpoints/JSON."""
        return {"mean": list(self.mean), "scale": list(self.scale), "names": list(OBS_NAMES)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ObsNorm":
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(mean=tuple(data["mean"]), scale=tuple(data["scale"]))
        except KeyError as exc:
            raise ValueError(f"ObsNorm dict lacks {exc}; expected keys 'mean' and 'scale'") from None

    def bounds(self, cycles: Sequence[Cycle]) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 bounds of the normalised obs for SoC in [0, 1] and these cycles."""
        v = np.concatenate([np.append(c.speed_mps, c.trace_speed_mps[-1]) for c in cycles])
        a = np.concatenate([np.append(c.accel_mps2, 0.0) for c in cycles])
        lo, hi = (0.0, v.min(), a.min()), (1.0, v.max(), a.max())
        a, b = self.normalise(*lo), self.normalise(*hi)
        return np.minimum(a, b), np.maximum(a, b)


@dataclass(frozen=True)
class EpisodeSummary:
    """What one finished episode (one cycle) amounted to."""

    env_index: int
    """Index of the env within its VecHevEnv (0 for HevEnv)."""
    cycle: str
    """Cycle name."""
    steps: int
    """Steps taken."""
    episode_return: float
    """Sum of rewards."""
    mean_reward: float
    """episode_return / steps."""
    fuel_g: float
    """Fuel burnt, g."""
    distance_m: float
    """Distance driven, m."""
    soc_start: float
    """SoC at reset."""
    soc_final: float
    """SoC after the last step."""
    fuel_l_per_100km: float
    """Raw fuel consumption, L/100 km."""
    fuel_l_per_100km_corrected: float
    """SoC-corrected consumption (hev_sim.model.accounting.soc_corrected_fuel_g), L/100 km."""

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for CSV rows / JSON)."""
        return dict(self.__dict__)


def summarise(env_index: int, cycle: Cycle, steps: int, episode_return: float, fuel_g: float,
              soc_start: float, soc_final: float, battery_params: Any) -> EpisodeSummary:
    """Build an :class:`EpisodeSummary`, using :mod:`hev_sim.model.accounting` for all fuel figures."""
    distance_m = float(np.sum(cycle.speed_mps[:steps]) * cycle.dt_s)
    if distance_m > 0:
        raw = float(fuel_l_per_100km(fuel_g, distance_m))
        corr = float(fuel_l_per_100km(soc_corrected_fuel_g(fuel_g, soc_start, soc_final, battery_params),
                                      distance_m))
    else:
        raw = corr = float("nan")
    return EpisodeSummary(env_index=env_index, cycle=cycle.name, steps=steps,
                          episode_return=float(episode_return),
                          mean_reward=float(episode_return) / max(steps, 1), fuel_g=float(fuel_g),
                          distance_m=distance_m, soc_start=float(soc_start), soc_final=float(soc_final),
                          fuel_l_per_100km=raw, fuel_l_per_100km_corrected=corr)
