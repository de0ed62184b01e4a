"""The action: an engine-power fraction a ∈ [0, 1] and the engine power command it stands for.

Every place that turns an agent's action into watts (the Gymnasium env, the trainer's batch env,
the ems_agent node core, the actor policy that ``evaluate`` and the study replay) and every
place that turns an applied engine power back into the action stored in a replay buffer goes
through :class:`ActionMapping`, so the two directions agree everywhere.

Two kinds (``ActionMapping.kind``):

``"engine_off"`` (default for new runs) — a real engine-off region::

    a ∈ [0, a_off)  →  0 W (engine off)
    a ∈ [a_off, 1]  →  P_on,min + (a − a_off)/(1 − a_off) · (P_max − P_on,min)

with a_off = :attr:`ActionMapping.off_frac` (0.1) and P_on,min the engine's own switch-off
threshold (``EngineParams.power_on_min_w``, 500 W), so every power the engine can run at is
still reachable. Why: with the linear map the engine is off only for a < 500 W / 56 kW = 0.009,
a target a sigmoid actor cannot hold — clones of ECMS ran the engine where ECMS had it off on
3.9–7.2 % of steps (issue "Learn the fuel objective"); with a_off = 0.1 "off" is a tenth of the
action range.

``"linear"`` — the paper's (and every checkpoint before this mapping): P = a · P_max.
Checkpoints record their mapping (``metadata["action_mapping"]``); one without it is linear.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from hev_sim.configtools import ConfigError
from hev_sim.model.engine import EngineParams

ActionKind = Literal["engine_off", "linear"]
"""How a fraction maps to engine power (module docstring)."""
ACTION_KINDS = ("engine_off", "linear")
"""Every action mapping kind, the default first."""
OFF_FRAC = 0.1
"""Default a_off: the lowest tenth of the action range is engine off (module docstring)."""


@dataclass(frozen=True)
class ActionConfig:
    """The action mapping chosen for a run (the vehicle supplies the power limits)."""

    kind: ActionKind = "engine_off"
    """engine_off: a < off_frac is engine off, the rest spans [P_on,min, P_max]; linear: a·P_max
    (the paper's; checkpoints without a recorded mapping are linear)."""
    off_frac: float = field(default=OFF_FRAC, metadata={"range": (0.01, 0.5)})
    """engine_off kind: fractions below this switch the engine off."""

    def __post_init__(self) -> None:
        if self.kind not in ACTION_KINDS:
            raise ConfigError(f"config field 'kind' of ActionConfig: {self.kind!r} is not one of "
                              f"{list(ACTION_KINDS)}")
        if not 0.01 <= self.off_frac <= 0.5:
            raise ConfigError(f"config field 'off_frac' of ActionConfig: {self.off_frac!r} is "
                              "outside [0.01, 0.5]; choose a value in that range")

    def for_engine(self, power_max_w: float, power_on_min_w: float) -> "ActionMapping":
        """The mapping of this config on an engine of these limits, W."""
        return ActionMapping(self.kind, self.off_frac, float(power_max_w), float(power_on_min_w))

    def for_powertrain(self, powertrain: Any) -> "ActionMapping":
        """The mapping on a ``Powertrain``'s engine (its rated power and switch-off threshold)."""
        eng = powertrain.params.engine
        on_min = getattr(eng, "power_on_min_w", None)     # stand-in engines may lack it
        return self.for_engine(eng.power_max_w, EngineParams().power_on_min_w
                               if on_min is None else on_min)


@dataclass(frozen=True)
class ActionMapping:
    """Engine-power fraction ↔ engine power command, W, for one engine (module docstring)."""

    kind: ActionKind
    """engine_off or linear."""
    off_frac: float
    """a_off (engine_off kind)."""
    power_max_w: float
    """P_max, W: the engine's rated power (a = 1)."""
    power_on_min_w: float
    """P_on,min, W: the lowest engine-on power (a = a_off); the engine's switch-off threshold."""

    def __post_init__(self) -> None:
        ActionConfig(self.kind, self.off_frac)          # the same checks
        if not (np.isfinite(self.power_max_w) and self.power_max_w > 0):
            raise ConfigError(f"ActionMapping.power_max_w = {self.power_max_w!r}: the engine's "
                              "rated power must be a positive number of W")
        if not 0.0 <= self.power_on_min_w < self.power_max_w:
            raise ConfigError(f"ActionMapping.power_on_min_w = {self.power_on_min_w!r}: must lie "
                              f"in [0, power_max_w = {self.power_max_w}) W")

    @property
    def on_span_w(self) -> float:
        """Engine power per unit of fraction in the on region, W (P_max for linear)."""
        if self.kind == "linear":
            return self.power_max_w
        return (self.power_max_w - self.power_on_min_w) / (1.0 - self.off_frac)

    def to_power_w(self, frac):
        """Engine power command, W, for fractions (any shape; clipped to [0, 1] first)."""
        a = np.clip(np.asarray(frac, dtype=np.float64), 0.0, 1.0)
        if self.kind == "linear":
            return a * self.power_max_w
        return np.where(a < self.off_frac, 0.0,
                        self.power_on_min_w + (a - self.off_frac) * self.on_span_w)

    def to_frac(self, power_w, cmd_frac=None):
        """The fraction that stands for an applied engine power (for a replay buffer).

        Args:
            power_w: applied engine power, W (after the simulator's projection).
            cmd_frac: the commanded fraction; where the engine ended up off and the command
                was in the off region, the command itself is returned (it produced exactly
                this outcome). Otherwise an off engine maps to 0.

        Returns:
            Fractions in [0, 1], the shape of ``power_w``.
        """
        p = np.asarray(power_w, dtype=np.float64)
        if self.kind == "linear":
            return np.clip(p / self.power_max_w, 0.0, 1.0)
        on = np.clip(self.off_frac + (p - self.power_on_min_w) / self.on_span_w, self.off_frac, 1.0)
        off = np.zeros_like(p)
        if cmd_frac is not None:
            c = np.broadcast_to(np.clip(np.asarray(cmd_frac, dtype=np.float64), 0.0, 1.0), p.shape)
            off = np.where(c < self.off_frac, c, 0.0)
        return np.where(p >= self.power_on_min_w, on, off)

    def to_dict(self) -> dict[str, Any]:
        """The checkpoint metadata entry ``action_mapping``."""
        return asdict(self)

    @classmethod
    def from_meta(cls, meta: dict[str, Any]) -> "ActionMapping":
        """The mapping a checkpoint's metadata records; linear (the old default) when absent.

        Raises:
            ConfigError: a recorded mapping that is malformed (names the field).
        """
        power_max_w = float(meta["power_eng_max_w"])
        rec = meta.get("action_mapping")
        if rec is None:
            return cls("linear", OFF_FRAC, power_max_w, 0.0)
        if not isinstance(rec, dict):
            raise ConfigError(f"checkpoint metadata 'action_mapping' is {type(rec).__name__}, "
                              "not a mapping; re-save the checkpoint with hev-ems")
        try:
            return cls(str(rec["kind"]), float(rec["off_frac"]), float(rec["power_max_w"]),
                       float(rec["power_on_min_w"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"checkpoint metadata 'action_mapping' {rec!r}: {exc}; it needs "
                              "kind, off_frac, power_max_w and power_on_min_w") from None
