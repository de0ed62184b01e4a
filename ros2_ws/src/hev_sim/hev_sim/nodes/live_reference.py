"""Per-step reference (speed, acceleration) estimated from a live, noisy, irregular speed stream.

No ROS: the ``live_speed_source`` node feeds :meth:`LiveReference.add` with ``(t_s, speed_mps)``
samples (message stamps, seconds since the first one) and publishes what
:meth:`LiveReference.ready` returns.

The filter (documented in docs/topics.md, "A live speed source"):

* **speed at step k**, ``v̂_k``: a least-squares straight line through the samples whose stamps
  lie within ``window_s / 2`` of ``t_k = k·dt_s``, evaluated at ``t_k`` (a local linear fit: no
  lag, noise divided by ~√n over the window's n samples). One sample in the window: its speed;
  none (a gap): the line through the nearest sample on each side. Negative results are 0 (the
  model has no reverse).
* **step k** (``[t_k, t_{k+1}]``) then follows the cycles' mid-step convention
  (``hev_sim.cycles.cycle``): speed ``(v̂_k + v̂_{k+1}) / 2``, acceleration
  ``(v̂_{k+1} − v̂_k) / dt_s``, so a live trace and the same trace from a file give the same
  steps.
* **latency**: step k is ready once a sample at or after ``t_{k+1} + window_s / 2`` arrived, i.e.
  the simulation runs ``dt_s + window_s / 2`` behind the live vehicle.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal


INPUT_TYPES = ("odometry", "twist_stamped")
"""Message types the source reads: nav_msgs/Odometry (twist.twist.linear.x) and
geometry_msgs/TwistStamped (twist.linear.x)."""


@dataclass(frozen=True)
class LiveSourceConfig:
    """Parameters of the live_speed_source node (also its CLI flags and YAML)."""

    input_topic: str = "odom"
    """Topic of the live speed (relative; remap it, e.g. to /localization/kinematic_state)."""
    input_type: Literal["odometry", "twist_stamped"] = "odometry"
    """Its type: nav_msgs/Odometry or geometry_msgs/TwistStamped (forward speed = linear.x)."""
    dt_s: float = field(default=1.0, metadata={"range": (1e-3, 60.0)})
    """Reference step, s (the sim's step; the paper's cycles: 1 s)."""
    window_s: float = field(default=0.5, metadata={"range": (0.0, 60.0)})
    """Width of the local linear fit centred on each step time, s (0: the nearest samples)."""
    stale_periods: int = field(default=3, metadata={"range": (1, 1_000_000)})
    """No input message for this many reference periods (dt_s / rate wall s): stale."""
    rate: float = field(default=1.0, metadata={"range": (1e-3, 1000.0)})
    """How fast the input's time runs against the wall clock (1: live; N: a bag played N×)."""
    max_steps: int = field(default=86_400, metadata={"range": (1, 10_000_000)})
    """Steps of one announced episode (the sim's n_steps); the next one follows seamlessly."""


class LiveReference:
    """Turns a stream of speed samples into per-step (k, speed, accel) references (module doc)."""

    def __init__(self, cfg: LiveSourceConfig) -> None:
        self.cfg = cfg
        self.samples: deque[tuple[float, float]] = deque()
        self.next_k = 0
        """Next step to hand out."""
        self.t_last_s = -math.inf
        """Stamp of the latest sample accepted, s."""
        self.dropped = 0
        """Samples refused (non-finite, or not later than the previous one)."""
        self._v_next: float | None = None      # v̂ of next_k, once computed

    def add(self, t_s: float, speed_mps: float) -> bool:
        """Accept one sample (seconds since the stream's first, m/s); False if refused."""
        if not (math.isfinite(t_s) and math.isfinite(speed_mps)) or t_s <= self.t_last_s:
            self.dropped += 1
            return False
        self.samples.append((float(t_s), float(speed_mps)))
        self.t_last_s = float(t_s)
        return True

    def _needed_s(self, k: int) -> float:
        """Latest stamp that must have arrived before v̂_k is final."""
        return k * self.cfg.dt_s + 0.5 * self.cfg.window_s

    def speed_at(self, k: int) -> float:
        """v̂_k from the samples held (module docstring), m/s, ≥ 0."""
        t_c, half = k * self.cfg.dt_s, 0.5 * self.cfg.window_s
        near = [(t, v) for t, v in self.samples if abs(t - t_c) <= half + 1e-9]
        if len(near) >= 2:
            t_mean = sum(t for t, _ in near) / len(near)
            v_mean = sum(v for _, v in near) / len(near)
            sxx = sum((t - t_mean) ** 2 for t, _ in near)
            slope = sum((t - t_mean) * (v - v_mean) for t, v in near) / sxx if sxx > 0 else 0.0
            return max(v_mean + slope * (t_c - t_mean), 0.0)
        if near:
            return max(near[0][1], 0.0)
        before = [(t, v) for t, v in self.samples if t < t_c]
        after = [(t, v) for t, v in self.samples if t > t_c]
        if not before or not after:
            return max((before or after)[-1 if before else 0][1], 0.0)
        (t0, v0), (t1, v1) = before[-1], after[0]
        return max(v0 + (v1 - v0) * (t_c - t0) / (t1 - t0), 0.0)

    def ready(self) -> list[tuple[int, float, float]]:
        """Every step whose reference is now final: ``[(k, speed m/s, accel m/s²), …]``."""
        out = []
        while self.samples and self.t_last_s >= self._needed_s(self.next_k + 1):
            k = self.next_k
            v_k = self.speed_at(k) if self._v_next is None else self._v_next
            v_k1 = self.speed_at(k + 1)
            out.append((k, 0.5 * (v_k + v_k1), (v_k1 - v_k) / self.cfg.dt_s))
            self.next_k, self._v_next = k + 1, v_k1
            self._prune()
        return out

    def _prune(self) -> None:
        """Drop samples no later step can use (keep one before the next window for gaps)."""
        keep_from = self.next_k * self.cfg.dt_s - 0.5 * self.cfg.window_s - 1e-9
        while len(self.samples) > 1 and self.samples[1][0] < keep_from:
            self.samples.popleft()
