"""On-disk cache of DP solutions: the study solves DP for NEDC and every source cycle; solutions
are reused across runs (keyed by problem, written atomically)."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from hev_sim.configtools import atomic_write_text
from hev_sim.control.baselines.dp.solver import DPConfig, DPSolution, solve
from hev_sim.model.powertrain import Powertrain


CACHE_FORMAT_VERSION = 2
"""Bumped whenever the solver or the cached layout changes (old entries are then ignored)."""
DEFAULT_CACHE_DIR = Path("runs") / "dp_cache"
"""Default cache folder, relative to the working directory."""


def _fingerprint(obj, h) -> None:
    """Feed a stable description of ``obj`` (dataclasses, arrays, scalars) into hash ``h``."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(type(obj).__name__.encode())
        for f in dataclasses.fields(obj):
            h.update(f.name.encode())
            _fingerprint(getattr(obj, f.name), h)
    elif isinstance(obj, np.ndarray):
        h.update(str(obj.dtype).encode() + str(obj.shape).encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, (list, tuple)):
        for x in obj:
            _fingerprint(x, h)
    elif isinstance(obj, dict):
        for k in sorted(obj):
            h.update(str(k).encode())
            _fingerprint(obj[k], h)
    else:
        h.update(repr(obj).encode())


def cache_key(cycle, vehicle, soc0: float, config: DPConfig, reward_config=None,
              soc_end: float | None = None) -> str:
    """Hex digest identifying a DP problem (cycle trace, vehicle params, SoC_0/end, configs)."""
    h = hashlib.sha256(f"dp-v{CACHE_FORMAT_VERSION}".encode())
    _fingerprint([cycle.name, float(cycle.dt_s), np.asarray(cycle.trace_speed_mps), float(soc0),
                  float(soc0 if soc_end is None else soc_end), config, reward_config,
                  vehicle.params], h)
    return h.hexdigest()[:20]


def _save(sol: DPSolution, stem: Path) -> None:
    meta = {f.name: getattr(sol, f.name) for f in dataclasses.fields(sol)
            if f.name not in ("commands_w", "soc", "config")}
    meta["config"] = dataclasses.asdict(sol.config)
    fd, tmp = tempfile.mkstemp(dir=stem.parent, prefix=f".{stem.name}.", suffix=".npz")
    os.close(fd)
    try:
        np.savez(tmp, commands_w=sol.commands_w, soc=sol.soc)
        os.replace(tmp, stem.with_suffix(".npz"))
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    atomic_write_text(stem.with_suffix(".json"), json.dumps(meta, indent=2))


def _load(stem: Path) -> DPSolution | None:
    try:
        meta = json.loads(stem.with_suffix(".json").read_text())
        with np.load(stem.with_suffix(".npz")) as z:
            arrays = {"commands_w": z["commands_w"], "soc": z["soc"]}
    except (OSError, ValueError, KeyError):
        return None
    try:
        meta["config"] = DPConfig(**meta["config"])
        return DPSolution(**meta, **arrays)
    except (TypeError, KeyError):   # written by another layout: ignore it, the caller re-solves
        return None


def solve_cached(cycle, vehicle=None, soc0: float = 0.6, config: DPConfig | None = None,
                 cache_dir: str | os.PathLike | None = None, reward_config=None,
                 soc_end: float | None = None) -> DPSolution:
    """:func:`solve`, memoised on disk under ``cache_dir`` (default ``runs/dp_cache``).

    The entry is keyed by :func:`cache_key` (cycle trace, vehicle parameters, SoC_0, configs,
    format version), written atomically (``<key>.npz`` then ``<key>.json``; an entry counts only
    once its JSON exists), so concurrent or interrupted runs never read a half-written solution.
    """
    if vehicle is None:
        vehicle = Powertrain()
    config = config or DPConfig()
    folder = Path(cache_dir) if cache_dir is not None else DEFAULT_CACHE_DIR
    folder.mkdir(parents=True, exist_ok=True)
    key = cache_key(cycle, vehicle, soc0, config, reward_config, soc_end)
    stem = folder / f"{cycle.name}-{key}"
    cached = _load(stem)
    if cached is not None:
        return cached
    sol = solve(cycle, vehicle, soc0, config, reward_config, soc_end)
    _save(sol, stem)
    return sol
