"""Checkpoints: ``<name>.pt`` (tensors only, ``torch.load(weights_only=True)``) + ``<name>.json``.

The ``.pt`` file holds one agent's nn.Linear-convention weights (``actor.fc1.weight`` …,
``critic.*``, ``target_actor.*``, ``target_critic.*``). The JSON metadata holds everything needed
to use or continue them: ``format_version``, architecture (hidden sizes, actor layer norm),
observation normalisation (``obs_norm = {"mean": [3], "scale": [3]}``, obs = (x − mean)/scale),
action scale (``power_eng_max_w``), reward weights, noise config, cycles, seed, library versions,
episode and the last metrics. Both files are written atomically (temp file, fsync, rename), the
JSON last, so a ``.json`` always describes a complete ``.pt``.
"""
from __future__ import annotations

import io
import json
import os
import platform
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from hev_ems_agent.errors import HevEmsAgentError
from hev_ems_agent.networks import actor_spec, critic_spec, expected_shapes, layer_norm
from hev_sim.configtools import atomic_write_text

FORMAT_VERSION = 1
"""Version of the checkpoint layout written here."""


class CheckpointError(HevEmsAgentError):
    """A checkpoint is missing, unreadable, or does not match the agent; the message says which."""


def paths(path: str | os.PathLike) -> tuple[Path, Path]:
    """(``.pt``, ``.json``) paths for a checkpoint given with or without a suffix."""
    p = Path(path)
    stem = p.with_suffix("") if p.suffix in (".pt", ".json") else p
    return stem.with_suffix(".pt"), stem.with_suffix(".json")


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> None:
    """``torch.save`` to a temp file in the same folder, fsync, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    torch.save(obj, buf)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(buf.getvalue())
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def versions() -> dict[str, str]:
    """Library versions recorded in every checkpoint."""
    import hev_ems_agent
    return {"torch": torch.__version__, "numpy": np.__version__,
            "python": platform.python_version(),
            "hev_ems_agent": getattr(hev_ems_agent, "__version__", "0.1.0")}


def save_checkpoint(path: str | os.PathLike, weights: dict[str, torch.Tensor],
                    metadata: dict[str, Any]) -> Path:
    """Write weights and metadata (``format_version`` and ``versions`` added); returns the .pt path."""
    pt, js = paths(path)
    meta = {"format_version": FORMAT_VERSION, "versions": versions(), **metadata}
    atomic_torch_save({k: v.detach().cpu().contiguous() for k, v in weights.items()}, pt)
    atomic_write_text(js, json.dumps(meta, indent=2, default=_json_default))
    return pt


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def load_checkpoint(path: str | os.PathLike) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Read (weights, metadata); raises :class:`CheckpointError` naming the problem."""
    pt, js = paths(path)
    for f in (pt, js):
        if not f.exists():
            raise CheckpointError(f"checkpoint file {f} does not exist; give the path of a .pt "
                                  "written by hev-ems (its .json must sit beside it)")
    try:
        weights = torch.load(pt, map_location="cpu", weights_only=True)
        meta = json.loads(js.read_text())
    except Exception as exc:  # noqa: BLE001 - any decode error means a bad file
        raise CheckpointError(f"checkpoint {pt} could not be read ({exc}); it may be truncated "
                              "or not an hev-ems checkpoint") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"checkpoint {js}: format_version {meta.get('format_version')!r} "
                              f"is not {FORMAT_VERSION}; re-export it with this version")
    check_shapes(weights, meta, str(pt))
    return weights, meta


def check_shapes(weights: dict[str, torch.Tensor], meta: dict[str, Any], where: str,
                 prefixes: tuple = ("actor", "critic")) -> None:
    """Raise :class:`CheckpointError` naming the first tensor whose shape disagrees with meta."""
    hidden = tuple(meta["architecture"]["hidden_sizes"])
    expect = {**expected_shapes(actor_spec(hidden), "actor"),
              **expected_shapes(critic_spec(hidden), "critic")}
    for name, shape in expect.items():
        if name.split(".")[0] not in prefixes:
            continue
        if name not in weights:
            raise CheckpointError(f"{where}: layer tensor '{name}' is missing")
        if tuple(weights[name].shape) != shape:
            raise CheckpointError(f"{where}: layer '{name}' has shape {tuple(weights[name].shape)},"
                                  f" expected {shape} for hidden sizes {list(hidden)}")


def actor_forward_fn(weights: dict[str, torch.Tensor], hidden: tuple,
                     use_layer_norm: bool) -> Callable[[np.ndarray], np.ndarray]:
    """A numpy callable ``obs_norm (N, 3) → action fraction (N,)`` for one actor's weights."""
    names = actor_spec(hidden).layer_names
    layers = [(weights[f"actor.{n}.weight"].float(), weights[f"actor.{n}.bias"].float())
              for n in names]

    def actor_fn(obs_norm: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(np.asarray(obs_norm, dtype=np.float32).reshape(-1, 3))
        with torch.no_grad():
            for i, (w, b) in enumerate(layers):
                x = torch.nn.functional.linear(x, w, b)
                if i < len(layers) - 1:
                    x = torch.relu(layer_norm(x) if use_layer_norm else x)
            return torch.sigmoid(x).reshape(-1).numpy().astype(np.float64)
    return actor_fn


def load_actor(path: str | os.PathLike) -> tuple[Callable[[np.ndarray], np.ndarray], dict]:
    """Load a checkpoint's actor as ``(actor_fn, metadata)``.

    ``actor_fn`` maps normalised observations (N, 3) (``metadata["obs_norm"]``) to the engine
    power fraction (N,) in [0, 1]; multiply by ``metadata["power_eng_max_w"]`` for watts.
    """
    weights, meta = load_checkpoint(path)
    arch = meta["architecture"]
    return actor_forward_fn(weights, tuple(arch["hidden_sizes"]), bool(arch["actor_layer_norm"])), meta
