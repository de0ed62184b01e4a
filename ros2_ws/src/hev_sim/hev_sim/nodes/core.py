"""Pure (rclpy-free) logic behind the ``cycle_player`` and ``vehicle_sim`` nodes.

The nodes only map messages to these objects and back; everything that can be tested without a
ROS graph lives here: the node configs, command sanitising (NaN/inf → fallback, out of range →
clamp) and the lock-step bookkeeping of the simulator; loading a reference (named cycle, CSV or
MCAP bag) lives in :mod:`hev_sim.nodes.reference`.

Lock-step protocol (one cross-process round trip per step)::

    cycle_player --(cycle/speed_ref, step k, streamed up to `window` steps ahead)--> vehicle_sim
    vehicle_sim  --(vehicle/speed|accel|battery for step k)--> ems_agent
    ems_agent    --(ems/engine_cmd for step k)--> vehicle_sim --(vehicle/energy step k, state k+1)

The simulator advances step k when the command stamped k arrives, or after ``cmd_timeout_s`` with
the fallback command (logged and counted). Step 0 is a handshake: the episode's lock-step clock
starts only once the agent has answered it (the state is re-sent every ``cmd_timeout_s`` for up to
``agent_wait_s``), so a late endpoint match or a warming-up agent costs no fallback.
Episode boundaries travel on ``episode/events`` as JSON.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

from hev_sim.envs.step import drive_step
from hev_sim.model.powertrain import Powertrain


@dataclass(frozen=True)
class CyclePlayerConfig:
    """Parameters of the cycle_player node (also its CLI flags and YAML)."""

    cycle: str = "NEDC"
    """Built-in cycle name (NEDC, UDDS, ...), a cycle file (.csv, .mat, ... with ?options), or an MCAP bag."""
    bag_topic: str = "cycle/speed_ref"
    """Speed topic (geometry_msgs/TwistStamped, linear.x m/s) read when `cycle` is a bag."""
    bag_accel_topic: str = "cycle/accel_ref"
    """Acceleration topic (AccelStamped) read from a bag; missing → differentiate the speeds."""
    mode: Literal["lockstep", "realtime"] = "lockstep"
    """lockstep: stream references ahead, the sim paces itself; realtime: one reference per dt/rate."""
    rate: float = field(default=1.0, metadata={"range": (1e-3, 1e4)})
    """Real-time factor (cycle seconds per wall second); realtime mode only."""
    loops: int = field(default=1, metadata={"range": (0, 1_000_000)})
    """Number of episodes to play the cycle; 0 plays forever."""
    window: int = field(default=200, metadata={"range": (1, 4096)})
    """Lock-step flow control: steps published ahead of the sim (≤ the reference queue depth)."""
    min_subscribers: int = field(default=1, metadata={"range": (1, 1000)})
    """Matched subscribers speed_ref and accel_ref need before playing (sim; +1 with a recorder)."""
    start_timeout_s: float = field(default=30.0, metadata={"range": (0.0, 3600.0)})
    """Wait this long for min_subscribers before playing; then play anyway."""


REF_LOOKAHEAD_MAX = 4096
"""Furthest a reference may be ahead of the sim's step (= ``hev_msgs_py.qos.REF_STREAM_DEPTH``,
the player's largest window); one further ahead is refused, which bounds the references kept."""
STATE_TOPICS_EVERY_MAX = 100
"""Largest ``state_topics_every``: cycle_player's flow control reads ``vehicle/speed`` and keeps
``window`` (default 200) steps ahead of the last one it saw, so N must stay below the window."""


def publishes_state_topics(step: int, every: int, done: bool = False) -> bool:
    """True when step ``step``'s standard-typed topics go out (every ``every`` steps, and the
    episode's last energy report, which the agent needs as its ``done`` signal)."""
    return done or step % every == 0


@dataclass(frozen=True)
class VehicleSimConfig:
    """Parameters of the vehicle_sim node (also its CLI flags and YAML)."""

    mode: Literal["lockstep", "realtime"] = "lockstep"
    """lockstep: advance when the command for step k arrives; realtime: timer at dt/rate, ZOH."""
    rate: float = field(default=1.0, metadata={"range": (1e-3, 1e4)})
    """Real-time factor (cycle seconds per wall second); realtime mode only."""
    soc_init: float = field(default=0.6, metadata={"range": (0.0, 1.0)})
    """State of charge at the start of every episode (0-1; paper: SoC_ref 0.6)."""
    cmd_timeout_s: float = field(default=0.25, metadata={"range": (1e-4, 60.0)})
    """Lock-step: wait this long (wall s) for the command of step k, then apply the fallback."""
    agent_wait_s: float = field(default=10.0, metadata={"range": (0.0, 3600.0)})
    """Step-0 handshake of every episode (wall s): wait this long for the agent to be matched and
    to answer step 0 (re-sent every cmd_timeout_s); then run on the fallback."""
    fallback: Literal["constant", "hold"] = "constant"
    """Fallback when no valid command: constant (fallback_power_eng_w) or hold the last valid one."""
    fallback_power_eng_w: float = field(default=0.0, metadata={"range": (0.0, 1e6)})
    """Engine power (W) of the constant fallback; 0 = electric drive, the battery limits still hold."""
    publish_clock: bool = True
    """Publish /clock (cycle time) so use_sim_time nodes follow the simulation."""
    cmd_max_age_steps: int = field(default=2, metadata={"range": (0, 1_000_000)})
    """Real-time: a command more than this many steps old (or none this episode) is stale; the
    step runs on the fallback, counted and logged as such. Both modes: fallback hold repeats the
    last valid command only while it is at most this many steps old, then applies
    fallback_power_eng_w (a dead agent's last command is not held forever)."""
    ref_timeout_s: float = field(default=30.0, metadata={"range": (0.1, 86400.0)})
    """An episode whose next reference has not arrived for this long (wall s; real-time: at
    least 3 reference periods) is ended as aborted (end event info.aborted), so a forged or
    truncated episode cannot stall the graph."""
    state_topics_every: int = field(default=1, metadata={"range": (1, STATE_TOPICS_EVERY_MAX)})
    """Lock-step speed: publish vehicle/speed|accel|battery|energy every N steps (1 = every step;
    episode ends always); vehicle/step, /clock and the command path are unaffected."""


def sanitize_command(power_w: float, power_max_w: float) -> tuple[float | None, str]:
    """Check an engine power command.

    Args:
        power_w: commanded engine power (W, ≥ 0 is mechanical output).
        power_max_w: the engine's maximum power (W).

    Returns:
        ``(value_w, status)``: status ``"ok"``; ``"clamped"`` (value moved into [0, power_max_w]);
        or ``"rejected"`` with value None (NaN/inf: the caller applies its fallback).
    """
    if not math.isfinite(power_w):
        return None, "rejected"
    if power_w < 0.0 or power_w > power_max_w:
        return min(max(power_w, 0.0), power_max_w), "clamped"
    return float(power_w), "ok"


def sanitize_speed(speed_mps: float, last_mps: float) -> tuple[float, str]:
    """Check a reference speed (m/s): NaN/inf → hold ``last_mps``; negative → 0."""
    if not math.isfinite(speed_mps):
        return last_mps, "rejected"
    if speed_mps < 0.0:
        return 0.0, "clamped"
    return float(speed_mps), "ok"


@dataclass(frozen=True)
class SimState:
    """The vehicle state published at the start of a step."""

    step: int
    """Step index k within the episode."""
    t_s: float
    """Sim time of the step's start (monotone over episodes), s."""
    speed_mps: float
    """Speed during step k, m/s."""
    accel_mps2: float
    """Acceleration during step k, m/s²."""
    soc: float
    """State of charge at the start of step k, 0-1."""


@dataclass(frozen=True, slots=True, kw_only=True)
class EnergyRecord:
    """The outcome of one simulated step (:meth:`SimCore.apply`)."""

    step: int
    """Step index k within the episode."""
    t_s: float
    """Sim time of the step's start, s."""
    fuel_rate_g_s: float
    """Engine fuel rate during the step, g/s."""
    fuel_g: float
    """Fuel burnt in the step, g."""
    power_batt_w: float
    """Battery terminal power, W (positive = discharging)."""
    current_batt_a: float
    """Battery current, A (positive = discharging)."""
    voltage_batt_v: float
    """Battery terminal voltage, V."""
    power_eng_w: float
    """Engine power applied (after projection onto the limits), W."""
    power_eng_cmd_w: float
    """Engine power command after sanitising / fallback, W."""
    soc: float
    """State of charge after the step, 0-1."""
    limit_flags: int
    """Bits of ``hev_sim.model.operating_point.Limit`` that bound the step."""
    cmd_status: str
    """ok | clamped | rejected | fallback."""
    episode: int
    """Episode counter."""
    done: bool
    """True on the episode's last step."""


class SimCore:
    """Lock-step bookkeeping of one simulated vehicle, one episode at a time (no ROS).

    Args:
        cfg: the node's config (SoC at reset, fallback policy).
        powertrain: a :class:`hev_sim.model.powertrain.Powertrain` (default: the paper's Prius).
    """

    def __init__(self, cfg: VehicleSimConfig, powertrain: Any = None) -> None:
        if powertrain is None:
            powertrain = Powertrain()
        self.cfg, self.pt = cfg, powertrain
        self.power_max_w = float(powertrain.params.engine.power_max_w)
        self.episode, self.cycle_name, self.n_steps, self.dt_s = -1, "", 0, 1.0
        self.k, self.soc, self.t0_s, self.active = 0, cfg.soc_init, 0.0, False
        self.speeds: dict[int, float] = {}
        self.accels: dict[int, float] = {}
        self.last_cmd_w = cfg.fallback_power_eng_w
        self.last_cmd_step: int | None = None     # step of the last valid command (hold's age)
        self.used: dict[int, tuple[float, float]] = {}   # references consumed this episode
        self.counts = {"ok": 0, "clamped": 0, "rejected": 0, "fallback": 0}
        self.fuel_g = 0.0

    def begin(self, episode: int, cycle_name: str, n_steps: int, dt_s: float) -> None:
        """Reset for a new episode: SoC back to ``soc_init``; sim time continues."""
        if n_steps < 1 or not dt_s > 0:
            raise ValueError(f"episode {episode}: n_steps={n_steps}, dt_s={dt_s}; need ≥ 1 and > 0")
        if self.episode >= 0:
            self.t0_s += self.k * self.dt_s
        self.episode, self.cycle_name, self.n_steps, self.dt_s = episode, cycle_name, n_steps, dt_s
        self.k, self.soc, self.active, self.fuel_g = 0, self.cfg.soc_init, True, 0.0
        # references beyond n_steps are kept (bounded by the reader's lookahead): a forged
        # short start must not discard the real stream's
        self.counts = dict.fromkeys(self.counts, 0)
        self.last_cmd_w, self.last_cmd_step = self.cfg.fallback_power_eng_w, None
        self.used = {}

    def add_ref(self, step: int, speed_mps: float | None = None,
                accel_mps2: float | None = None) -> str:
        """Store a reference sample for ``step``; returns its sanitising status."""
        status = "ok"
        if speed_mps is not None:
            value, status = sanitize_speed(speed_mps, self.speeds.get(step - 1, 0.0))
            self.speeds[step] = value
        if accel_mps2 is not None:
            ok = math.isfinite(accel_mps2)
            self.accels[step] = float(accel_mps2) if ok else 0.0
            status = status if ok else "rejected"
        return status

    @property
    def ready(self) -> bool:
        """True when the episode runs and step k's reference is complete."""
        return self.active and self.k in self.speeds and self.k in self.accels

    @property
    def t_s(self) -> float:
        """Sim time at the start of the current step, s."""
        return self.t0_s + self.k * self.dt_s

    def state(self) -> SimState:
        """The state of the current step k (call when :attr:`ready`)."""
        return SimState(self.k, self.t_s, self.speeds[self.k], self.accels[self.k], self.soc)

    def fallback_w(self) -> float:
        """The command applied when none (valid) arrived in time, W.

        ``hold`` repeats the last valid command of this episode only while it is at most
        ``cmd_max_age_steps`` steps old; then (or with none yet) the constant
        ``fallback_power_eng_w``: a dead agent's 28.8 kW was held for 150+ steps.
        """
        fresh = (self.last_cmd_step is not None
                 and self.k - self.last_cmd_step <= self.cfg.cmd_max_age_steps)
        if self.cfg.fallback == "hold" and fresh:
            return self.last_cmd_w
        return self.cfg.fallback_power_eng_w

    def apply(self, power_cmd_w: float | None, cmd_step: int | None = None) -> EnergyRecord:
        """Advance step k with a command (None = fallback); returns the step's energy record.

        ``cmd_step``: the step the command was sent for (real-time ZOH re-applies an older one;
        default k), from which ``hold`` counts its age.
        """
        if power_cmd_w is None:
            cmd_w, status = self.fallback_w(), "fallback"
        else:
            value, status = sanitize_command(power_cmd_w, self.power_max_w)
            cmd_w = self.fallback_w() if value is None else value
            if value is not None:
                self.last_cmd_w = value
                self.last_cmd_step = self.k if cmd_step is None else cmd_step
        self.counts[status] += 1
        st = self.state()
        r, _, _ = drive_step(self.pt, st.speed_mps, st.accel_mps2, cmd_w, st.soc, self.dt_s)
        self.soc = float(r.soc_next)
        self.fuel_g += float(r.fuel_g)
        self.used[st.step] = (self.speeds.pop(st.step), self.accels.pop(st.step))
        self.k += 1
        done = self.k >= self.n_steps
        self.active = not done
        return EnergyRecord(step=st.step, t_s=st.t_s, fuel_rate_g_s=float(r.fuel_rate_g_s),
                            fuel_g=float(r.fuel_g), power_batt_w=float(r.power_batt_w),
                            current_batt_a=float(r.current_batt_a),
                            voltage_batt_v=float(r.voltage_batt_v), power_eng_w=float(r.power_eng_w),
                            power_eng_cmd_w=float(cmd_w), soc=self.soc,
                            limit_flags=int(r.limit_flags), cmd_status=status,
                            episode=self.episode, done=done)

    def abort(self) -> None:
        """End the running episode early (its remaining steps are never simulated)."""
        self.active = False
        self.speeds.clear()
        self.accels.clear()

    def restore_refs(self) -> None:
        """Put the references this episode consumed back (the next start, of the same episode
        number, is another stream's: a forged start must not eat the real one's references)."""
        for step, (speed, accel) in self.used.items():
            self.speeds.setdefault(step, speed)
            self.accels.setdefault(step, accel)
        self.used = {}

    def summary(self) -> dict[str, Any]:
        """Episode summary for the ``episode_end`` event."""
        return {"episode": self.episode, "cycle": self.cycle_name, "n_steps": self.n_steps,
                "steps_done": self.k, "fuel_g": self.fuel_g, "soc_final": self.soc,
                "soc_init": self.cfg.soc_init, "commands": dict(self.counts)}


def event_source(event: Any) -> str:
    """The node that published an episode event (``info["source"]``), or ''."""
    return str(getattr(event, "info", {}).get("source", ""))


UNKNOWN_NODE_PREFIX = "_NODE_NAME_UNKNOWN_"
"""Node name the ROS graph reports for an endpoint whose participant info has not arrived yet."""


def publisher_verdict(source: str, namespace: str,
                      publishers: list[tuple[str, str]]) -> tuple[str, str]:
    """Whether an event naming ``source`` can come from that node: ``("ok" | "wait" | "reject",
    reason)``, from the ``(node name, namespace)`` of every publisher on ``episode/events``.

    ``ok``: a node of that name in ``namespace`` publishes the topic; ``wait``: not yet, but a
    publisher's node is still unknown (discovery in progress); ``reject``: no such node. A name
    is no proof (any process may take it): docs/topics.md says how SROS2 locks that down.
    """
    if (source, namespace) in publishers:
        return "ok", ""
    if any(name.startswith(UNKNOWN_NODE_PREFIX) for name, _ in publishers):
        return "wait", f"no publisher of episode/events is known yet as {source!r}"
    return "reject", (f"no node named {source!r} in {namespace!r} publishes episode/events "
                      f"(publishers: {sorted({n for n, _ in publishers})[:8]})")


def start_problem(event: Any, begun: Any, queued: list, queue_max: int) -> str | None:
    """Why a well-formed start event is inconsistent with the sim's episodes (None: accept).

    Episode numbers rise; 0 may follow any (a restarted player). A start equal to the running or
    a queued one is a duplicate (latched events are re-read); a different start for an episode
    number already queued conflicts.
    """
    if event == begun or event in queued:
        return f"start of episode {event.episode} is a duplicate"
    if len(queued) >= queue_max:
        return f"start of episode {event.episode} is beyond the {queue_max} queued"
    last = queued[-1] if queued else begun
    if any(e.episode == event.episode for e in queued):
        return f"a different start of episode {event.episode} is already queued"
    if last is not None and event.episode != 0 and event.episode <= last.episode:
        return (f"start of episode {event.episode} does not follow episode {last.episode} "
                "(episode numbers rise; 0 restarts)")
    return None


def end_problem(event: Any, episode: int, cycle: str, n_steps: int) -> str | None:
    """Why a vehicle_sim end event is not the end of the player's own running episode."""
    if event.episode != episode:
        return f"end of episode {event.episode}, but episode {episode} is playing"
    if event.cycle != cycle or event.n_steps != n_steps:
        return (f"end of episode {event.episode} is of {event.cycle!r} with {event.n_steps} steps,"
                f" but the player plays {cycle!r} with {n_steps}: not the episode it started")
    return None
