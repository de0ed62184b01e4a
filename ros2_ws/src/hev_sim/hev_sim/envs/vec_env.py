"""``VecHevEnv``: N HEVs stepped as arrays, one powertrain call per step, per-env autoreset.

This is the hot path of the batched DDPG trainer, so per step it does a fixed number of numpy
operations on (N,) arrays: the cycles are precomputed into one concatenated table (each cycle's
N_c steps plus one terminal entry: the trace's last speed with zero acceleration), an env's
position is an index into it, and the only Python loop runs over envs whose episode just ended.

Semantics are those of :class:`hev_sim.envs.hev_env.HevEnv` (see its docstring for the observation,
action, reward and episode end), with arrays:

* ``reset(seed=None) -> (obs (N, 3) float32, info)``
* ``step(actions (N,) or (N, 1) in [0, 1]) -> (obs, reward (N,), terminated (N,), truncated (N,), info)``

``info`` always holds per-env arrays ``action_applied`` (the fraction standing for the applied engine
power, ``env.action_map.to_frac``),
``fuel_g``, ``soc`` (after the step), ``power_batt_w`` (+ discharging), ``power_eng_w``,
``elec_equiv_g``, ``limit_flags``, ``power_unmet_w``, ``step`` (index of the step just taken),
``cycle_id`` (index into :attr:`VecHevEnv.cycle_names`), ``final_obs`` — the observation reached
by this step *before* any autoreset (for envs that did not finish it equals the returned obs, so
``info["final_obs"]`` is always the right next-state for a replay buffer) — and ``episodes``,
a tuple of :class:`hev_sim.envs.config.EpisodeSummary` for the envs that finished (often empty).
"""
from __future__ import annotations

import os
from typing import Any, Callable, Sequence

import numpy as np

from hev_sim.cycles.cycle import Cycle, CycleError
from hev_sim.cycles.library import cycle_set, get_cycle
from hev_sim.envs.config import EnvConfig, ObsNorm, summarise
from hev_sim.envs.step import drive_step
from hev_sim.model.powertrain import Powertrain

_INFO_FIELDS = ("fuel_g", "power_batt_w", "power_eng_w", "limit_flags", "power_unmet_w")
"""StepResult fields passed through to ``info`` unchanged."""
_STEP_FIELDS = ("soc_next",) + _INFO_FIELDS
"""StepResult fields the env reads."""
CycleSampler = Callable[[np.random.Generator, int], Cycle]
"""``sampler(rng, env_index) -> Cycle`` picks the next cycle of an env."""


class VecHevEnv:
    """N independent HEV episodes on (possibly different) cycles, stepped together."""

    def __init__(self, n_envs: int, cycles_per_env: Sequence[Cycle | Sequence[Cycle]] | None = None,
                 config: EnvConfig | None = None, seed: int | None = None, *,
                 cycle_sampler: CycleSampler | None = None, powertrain: Any = None,
                 obs_norm: ObsNorm | None = None, autoreset: bool = True) -> None:
        """Create the envs.

        Args:
            n_envs: number of vehicles N (≥ 1).
            cycles_per_env: either a sequence of Cycles shared by all envs (env i starts at
                cycle i mod len, then follows ``config.cycle_order``), or a length-N sequence
                whose item i is env i's own Cycle or sequence of Cycles. Default: the
                ``config.cycles`` set, shared.
            config: environment configuration (default :class:`EnvConfig`).
            seed: seed of the env's random generator (cycle choice, SoC spread).
            cycle_sampler: instead of lists, a callable ``(rng, env_index) -> Cycle``.
            powertrain: object with ``step(...)`` and ``params`` as ``hev_sim.model.powertrain.Powertrain``
                (default: ``Powertrain()``).
            obs_norm: observation normalisation (default :meth:`ObsNorm.default`).
            autoreset: reset an env to its next cycle as soon as it finishes.
        """
        if int(n_envs) < 1:
            raise ValueError(f"n_envs must be ≥ 1, got {n_envs}")
        self.n_envs = n = int(n_envs)
        self.config = config if config is not None else EnvConfig()
        if powertrain is None:
            powertrain = Powertrain()
        self.powertrain = powertrain
        self.power_max_w = float(powertrain.params.engine.power_max_w)
        self.action_map = self.config.action.for_powertrain(powertrain)
        self.obs_norm = obs_norm if obs_norm is not None else ObsNorm.default()
        self.autoreset = autoreset
        self._sampler = cycle_sampler
        self._table: list[Cycle] = []
        self._ids: dict[int, int] = {}
        self._playlists = self._playlists_from(cycles_per_env, n)
        self._rng = np.random.default_rng(seed)
        self._cyc = np.zeros(n, dtype=np.int64)
        self._k = np.zeros(n, dtype=np.int64)
        self._soc = np.full(n, self.config.soc_init)
        self._soc_start = self._soc.copy()
        self._ret = np.zeros(n)
        self._fuel = np.zeros(n)
        self._pos = np.zeros(n, dtype=np.int64)
        self._started = False

    # ----------------------------------------------------------------- cycle table
    def cycle_id(self, cycle: Cycle) -> int:
        """Index of ``cycle`` in the table (added if new); validates its ``dt_s``."""
        if isinstance(cycle, (str, os.PathLike)):  # a name or a cycle file path
            cycle = get_cycle(str(cycle), self.config.dt_s)
        if not isinstance(cycle, Cycle):
            raise CycleError(f"expected a hev_sim.cycles.cycle.Cycle, got {type(cycle).__name__}")
        if abs(cycle.dt_s - self.config.dt_s) > 1e-12:
            raise CycleError(f"cycle {cycle.name!r} has dt_s = {cycle.dt_s}, env config dt_s = "
                             f"{self.config.dt_s}; use get_cycle(name, dt_s=...) to resample")
        cid = self._ids.get(id(cycle))
        if cid is None:
            cid = self._ids[id(cycle)] = len(self._table)
            self._table.append(cycle)
            self._rebuild_table()
        return cid

    def _rebuild_table(self) -> None:
        lengths = np.array([c.n_steps for c in self._table], dtype=np.int64)
        self._n_steps = lengths
        self._base = np.concatenate([[0], np.cumsum(lengths + 1)[:-1]]).astype(np.int64)
        self._v = np.concatenate([np.append(c.speed_mps, c.trace_speed_mps[-1]) for c in self._table])
        self._a = np.concatenate([np.append(c.accel_mps2, 0.0) for c in self._table])
        self._vmax = max(c.max_speed_mps for c in self._table)

    def _playlists_from(self, cycles_per_env, n: int) -> list[list[int]] | None:
        if self._sampler is not None:
            if cycles_per_env is not None:
                raise ValueError("give either cycles_per_env or cycle_sampler, not both")
            return None
        if cycles_per_env is None:
            cycles_per_env = self.config.resolve_cycles()
        if isinstance(cycles_per_env, (str, os.PathLike)):  # a set, a name list or a file path
            cycles_per_env = cycle_set(str(cycles_per_env), self.config.dt_s)
        items = [get_cycle(str(c), self.config.dt_s) if isinstance(c, (str, os.PathLike)) else c
                 for c in cycles_per_env]
        if not items:
            raise CycleError("cycles_per_env is empty; give at least one Cycle")
        if all(isinstance(c, Cycle) for c in items):
            shared = [self.cycle_id(c) for c in items]
            self._offsets = [i % len(shared) for i in range(n)]
            return [shared] * n
        if len(items) != n:
            raise ValueError(f"cycles_per_env has {len(items)} items for n_envs = {n}; give one "
                             f"Cycle or list of Cycles per env, or a flat list of Cycles to share")
        self._offsets = [0] * n
        lists = [[it] if isinstance(it, Cycle) else list(it) for it in items]
        if any(not lst for lst in lists):
            raise CycleError("an env in cycles_per_env has no cycles")
        return [[self.cycle_id(c) for c in lst] for lst in lists]

    @property
    def cycle_names(self) -> tuple[str, ...]:
        """Names of the cycles in the table, indexed by ``info["cycle_id"]``."""
        return tuple(c.name for c in self._table)

    def current_cycle(self, env_index: int) -> Cycle:
        """The cycle env ``env_index`` is driving."""
        return self._table[int(self._cyc[env_index])]

    # ----------------------------------------------------------------- reset
    def _next_cycle(self, i: int) -> int:
        if self._playlists is None:
            return self.cycle_id(self._sampler(self._rng, i))
        lst = self._playlists[i]
        if self.config.cycle_order == "random":
            return lst[int(self._rng.integers(len(lst)))]
        cid = lst[(self._offsets[i] + int(self._pos[i])) % len(lst)]
        self._pos[i] += 1
        return cid

    def _initial_soc(self) -> float:
        spread = self.config.soc_init_spread
        soc = self.config.soc_init
        if spread > 0:
            soc += float(self._rng.uniform(-spread, spread))
        return float(np.clip(soc, 0.0, 1.0))

    def reset_env(self, i: int, cycle_id: int | None = None, soc: float | None = None) -> None:
        """Start a new episode in env ``i`` (next cycle of its playlist unless ``cycle_id``)."""
        cid = self._next_cycle(i) if cycle_id is None else int(cycle_id)
        s = self._initial_soc() if soc is None else float(soc)
        if not 0.0 <= s <= 1.0:
            raise ValueError(f"soc must be in [0, 1], got {soc}")
        self._cyc[i], self._k[i], self._soc[i], self._soc_start[i] = cid, 0, s, s
        self._ret[i] = self._fuel[i] = 0.0
        if not self.autoreset:
            self._started = True

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env; with ``seed``, also re-seed and restart the playlists."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._pos[:] = 0
        for i in range(self.n_envs):
            self.reset_env(i)
        self._started = True
        return self.observe(), {"cycle_id": self._cyc.copy()}

    def observe(self) -> np.ndarray:
        """Current normalised observations, (N, 3) float32."""
        idx = self._base[self._cyc] + self._k
        return self.obs_norm.normalise_1d(self._soc, self._v[idx], self._a[idx])

    # ----------------------------------------------------------------- step
    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Apply engine-power fractions ``actions`` (N,) to all envs; see the module docstring."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        act = np.asarray(actions, dtype=np.float64).reshape(-1)
        if act.size != self.n_envs or not np.all(np.isfinite(act)):
            raise ValueError(f"actions must be {self.n_envs} finite engine-power fractions in "
                             f"[0, 1], got shape {np.shape(actions)} (NaN/inf: "
                             f"{not np.all(np.isfinite(act))})")
        if not self.autoreset and np.any(self._k >= self._n_steps[self._cyc]):
            raise RuntimeError("an env's episode has ended; call reset_env()/reset() before step()")
        cfg = self.config
        idx = self._base[self._cyc] + self._k
        r, reward, elec = self._drive(self._v[idx], self._a[idx], self.action_map.to_power_w(act))
        soc = r["soc_next"]
        step_taken = self._k.copy()
        self._soc = soc.copy()
        self._k += 1
        self._ret += reward
        self._fuel += r["fuel_g"]
        done = self._k >= self._n_steps[self._cyc]
        obs = self.obs_norm.normalise_1d(self._soc, self._v[idx + 1], self._a[idx + 1])
        info = {"action_applied": self.action_map.to_frac(r["power_eng_w"], act), "soc": soc,
                "elec_equiv_g": elec, **{k: r[k] for k in _INFO_FIELDS}, "step": step_taken,
                "cycle_id": self._cyc.copy(), "final_obs": obs, "episodes": ()}
        if done.any():
            obs = self._finish(done, obs, info)
        terminal = cfg.end_of_cycle == "terminate"
        no = np.zeros(self.n_envs, dtype=bool)
        return obs, reward, (done if terminal else no), (no if terminal else done), info

    def _drive(self, speed_mps, accel_mps2, power_eng_cmd_w):
        """:func:`hev_sim.envs.step.drive_step` for all envs: ((N,) arrays of the fields the env
        uses, reward (N,), elec_equiv_g (N,)).

        For N = 1 the powertrain's scalar path is used (several times faster than 1-element arrays).
        """
        dt_s, rcfg = self.config.dt_s, self.config.reward
        if self.n_envs == 1:
            r, reward, elec = drive_step(self.powertrain, float(speed_mps[0]), float(accel_mps2[0]),
                                         float(power_eng_cmd_w[0]), float(self._soc[0]), dt_s, rcfg)
            return ({k: np.asarray(getattr(r, k)).reshape(1) for k in _STEP_FIELDS},
                    np.asarray(reward).reshape(1), np.asarray(elec).reshape(1))
        r, reward, elec = drive_step(self.powertrain, speed_mps, accel_mps2, power_eng_cmd_w,
                                     self._soc, dt_s, rcfg)
        return {k: np.asarray(getattr(r, k)) for k in _STEP_FIELDS}, reward, elec

    def _finish(self, done: np.ndarray, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Summarise finished episodes and (with autoreset) start the next ones."""
        battery = getattr(self.powertrain.params, "battery", None)
        summaries, obs = [], obs.copy()
        for i in np.flatnonzero(done):
            summaries.append(summarise(int(i), self._table[int(self._cyc[i])], int(self._k[i]),
                                       float(self._ret[i]), float(self._fuel[i]),
                                       float(self._soc_start[i]), float(self._soc[i]), battery))
            if self.autoreset:
                self.reset_env(int(i))
        if self.autoreset:
            obs[done] = self.observe()[done]
        info["episodes"] = tuple(summaries)
        return obs
