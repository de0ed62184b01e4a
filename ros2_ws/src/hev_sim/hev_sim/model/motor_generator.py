"""Permanent-magnet motor-generators MG1 (sun gear) and MG2 (ring gear, traction).

Torque envelope: |T| ≤ min(T_max, P_max/|ω|) for |ω| ≤ ω_max. Each machine is represented by a
**loss map** P_loss(ω, T) ≥ 0 (machine + inverter), and the electrical power drawn from the DC bus
(positive = motoring, the architecture's sign convention) is

    P_elec = T·ω + P_loss(ω, T),

continuous in T through 0 (where P_loss is the no-load loss), so the loss P_elec − P_mech is never
negative and small changes of torque give small changes of bus power. The default loss map is the
loss model of :mod:`hev_sim.model.loss_models` itself; a user/reference efficiency map (CSV η grid) is
converted to a loss grid (:func:`hev_sim.model.loss_models.loss_grid_from_efficiency`). The reported
efficiency is derived from the powers: P_mech/P_elec motoring, P_elec/P_mech generating, 0 when
the loss exceeds the shaft power returned.

``map_mode="efficiency"`` keeps the legacy form P_mech/η (motoring) / P_mech·η (generating) with η
interpolated on the efficiency map — discontinuous at T = 0 whenever η(ω, 0) is small; it exists
only to reproduce models built that way (scripts/validate_reference.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hev_sim.configtools import ConfigError
from hev_sim.model import loss_models
from hev_sim.model.map_csv import load_matrix_csv, load_table_csv, speed_column
from hev_sim.model.maps import NUMPY_OPS as _NP
from hev_sim.model.maps import Map1D, Map2D

MAP_MODES = ("loss", "efficiency")
"""Electrical-power formulations: loss map (default, continuous) or legacy P/η efficiency map."""

_RPM = math.pi / 30.0
_TINY_SPEED = 1e-9
"""Speed floor in the P/|ω| envelope (avoids 0/0), rad/s."""
_TINY_POWER_W = 1e-12
"""Power magnitude below which a derived efficiency's denominator counts as zero, W."""
_INVERSE_ITERATIONS = 6
"""Most secant steps of :meth:`MotorGenerator.torque_for_electrical_power` (exact once in one map cell)."""
_INVERSE_TOL_NM = 1e-9
"""The secant stops once no torque moves by more than this, Nm (converged, or held at the cap)…"""
_INVERSE_TOL_W = 1e-3
"""…or every bus power is within this of its target, W."""


@dataclass(frozen=True)
class MotorGeneratorParams:
    """Ratings, loss-model shape and optional map files of one electric machine."""

    power_max_w: float = field(default=50e3, metadata={"range": (1.0, 1e7)})
    """Maximum mechanical power, W (MG2 default: paper Table I, 50 kW)."""
    torque_max_nm: float = field(default=400.0, metadata={"range": (1.0, 1e5)})
    """Peak torque, Nm (MG2 default: paper Table I, 400 Nm)."""
    speed_max_rad_s: float = field(default=6000 * _RPM, metadata={"range": (1.0, 1e5)})
    """Maximum speed, rad/s (MG2 default: 6000 rpm, paper Table I)."""
    eff_peak: float = field(default=0.94, metadata={"range": (0.05, 0.999)})
    """Calibration target: peak map efficiency, – (MG2 ≈ 0.94; ORNL Prius Gen-2 tests)."""
    eff_floor: float = field(default=0.05, metadata={"range": (1e-3, 1.0)})
    """Lowest efficiency used from an efficiency map (keeps 1/η finite in the loss conversion), –."""
    loss_copper_frac: float = field(default=1.0, metadata={"range": (0.0, 100.0)})
    """Copper-loss weight at peak torque, relative units (typical PMSM split, assumed)."""
    loss_iron_frac: float = field(default=0.12, metadata={"range": (0.0, 100.0)})
    """Iron-loss weight at maximum speed (∝ ω^1.5, Steinmetz), relative units (assumed; lower values
    raise the copper loss through the peak-η calibration, see docs/model.md)."""
    loss_mech_frac: float = field(default=0.05, metadata={"range": (0.0, 100.0)})
    """Friction/windage weight at maximum speed (∝ ω), relative units (assumed)."""
    loss_const_frac: float = field(default=0.002, metadata={"range": (0.0, 100.0)})
    """Inverter switching-loss weight at peak torque, ∝ |T|/T_max (∝ phase current; zero for a machine
    at rest with no torque; name kept for config compatibility), relative units (assumed)."""
    loss_field_weakening_frac: float = field(default=0.3, metadata={"range": (0.0, 100.0)})
    """Field-weakening (d-axis copper) loss weight at maximum speed and rated power,
    ∝ φ²·|T|·max(|ω|, ω_b)/P_max with φ = (|ω|−ω_b)/(ω_max−ω_b) above base speed ω_b = P_max/T_max;
    zero at no load (THS-II's boosted 500 V bus covers the no-load back-EMF, Staunton et al.,
    ORNL/TM-2006/423), relative units (assumed)."""
    map_speed_points: int = field(default=61, metadata={"range": (2, 10000)})
    """Speed grid points of the generated efficiency map, –."""
    map_torque_points: int = field(default=41, metadata={"range": (2, 10000)})
    """Torque grid points of the generated efficiency map, –."""
    eff_map_csv: str = ""
    """Optional CSV efficiency map (matrix format, fraction 0–1), converted to losses; '' = loss model."""
    map_mode: str = field(default="loss", metadata={"choices": MAP_MODES})
    """Electrical power from the loss map (loss, continuous) or legacy P/η (efficiency; validation only)."""
    torque_max_csv: str = ""
    """Optional CSV torque envelope (speed_rad_s|speed_rpm, torque_max_nm); '' = T/P envelope."""

    def __post_init__(self):
        if self.power_max_w > self.torque_max_nm * self.speed_max_rad_s:
            raise ConfigError("MotorGeneratorParams.power_max_w exceeds torque_max_nm × "
                              "speed_max_rad_s; fix the ratings")
        if self.map_mode not in MAP_MODES:
            raise ConfigError(f"MotorGeneratorParams.map_mode must be one of {MAP_MODES}, "
                              f"got {self.map_mode!r}")


@dataclass(frozen=True)
class MG1Params(MotorGeneratorParams):
    """MG1, the sun-side generator/starter: same model, its own ratings."""

    power_max_w: float = field(default=37.8e3, metadata={"range": (1.0, 1e7)})
    """Maximum mechanical power, W (≈ 37.8 kW, Prius THS-II MG1; docs/model.md)."""
    torque_max_nm: float = field(default=75.0, metadata={"range": (1.0, 1e5)})
    """Peak torque, Nm (≈ 75 Nm, Prius THS-II MG1)."""
    speed_max_rad_s: float = field(default=10000 * _RPM, metadata={"range": (1.0, 1e5)})
    """Maximum speed, rad/s (10 000 rpm, Prius THS-II MG1)."""
    eff_peak: float = field(default=0.90, metadata={"range": (0.05, 0.999)})
    """Calibration target: peak map efficiency, – (MG1 ≈ 0.90; docs/model.md)."""


class MotorGenerator:
    """One electric machine: torque envelope, loss map, electrical power."""

    def __init__(self, params: MotorGeneratorParams = MotorGeneratorParams()):
        self.params = p = params
        self.torque_max_map = self._envelope(p)
        env = self.torque_max_map
        self.legacy = p.map_mode == "efficiency"
        self.eff_map: Map2D | None = None
        """The η map, only in the legacy efficiency mode."""
        if p.eff_map_csv:
            w, t, v = load_matrix_csv(p.eff_map_csv)
            if np.any(v <= 0) or np.any(v > 1):
                raise ConfigError(f"{p.eff_map_csv}: efficiencies must lie in (0, 1]; is it in %?")
            if self.legacy:
                self.eff_map = Map2D.from_grid(f"machine efficiency {p.eff_map_csv}", w, t,
                                               np.maximum(v, p.eff_floor))
            w, t, loss = loss_models.loss_grid_from_efficiency(w, t, v, p.eff_floor)
            self.loss_map = Map2D.from_grid(f"machine loss from {p.eff_map_csv}", w, t, loss)
        else:
            self.loss_map = loss_models.machine_loss_map(p, lambda w: env(_NP, w))
            if self.legacy:
                self.eff_map = loss_models.machine_eff_map(p, lambda w: env(_NP, w))

    @staticmethod
    def _envelope(p) -> Map1D:
        if p.torque_max_csv:
            t = load_table_csv(p.torque_max_csv, ("torque_max_nm",))["torque_max_nm"]
            return Map1D.from_points("machine torque_max", speed_column(p.torque_max_csv), t)
        w = np.linspace(0.0, p.speed_max_rad_s, 4 * p.map_speed_points)
        t = np.minimum(p.torque_max_nm, p.power_max_w / np.maximum(w, _TINY_SPEED))
        return Map1D.from_points("machine torque_max", w, t)

    def torque_max(self, o, speed_rad_s):
        """Torque limit (≥ 0) at a speed, Nm; symmetric for motoring and generating."""
        if self.params.torque_max_csv:
            return self.torque_max_map(o, o.abs(speed_rad_s))
        p = self.params                                  # the closed-form T/P envelope
        return o.minimum(p.torque_max_nm, p.power_max_w / o.maximum(o.abs(speed_rad_s), _TINY_SPEED))

    def loss(self, o, speed_rad_s, torque_nm):
        """Machine + inverter loss map at (ω, T), W (≥ 0, continuous through T = 0)."""
        return self.loss_map(o, speed_rad_s, torque_nm)

    def speed_part(self, o, speed_rad_s):
        """Speed-only part of the loss-map lookup at ω, for :meth:`electrical_power` at many torques."""
        return None if self.legacy else o.interp2_x(self.loss_map, speed_rad_s)

    def electrical_power(self, o, speed_rad_s, torque_nm, power_mech_w=None, speed_part=None):
        """DC-bus power at (ω rad/s, T Nm), W (positive = motoring): T·ω + P_loss(ω, T).

        Args:
            power_mech_w: T·ω if the caller has it, W (saves a multiplication).
            speed_part: :meth:`speed_part` at ``speed_rad_s`` if the caller has it (same result).
        """
        if power_mech_w is None:
            power_mech_w = torque_nm * speed_rad_s
        if self.legacy:
            eff = self.eff_map(o, speed_rad_s, torque_nm)
            return o.where(power_mech_w > 0.0, power_mech_w / eff, power_mech_w * eff)
        if speed_part is None:
            return power_mech_w + self.loss_map(o, speed_rad_s, torque_nm)
        return power_mech_w + o.interp2_y(self.loss_map, speed_part, torque_nm)

    def efficiency(self, o, speed_rad_s, torque_nm):
        """Efficiency at (ω, T) derived from the powers, – (see :func:`efficiency_from_powers`)."""
        p_mech = torque_nm * speed_rad_s
        return efficiency_from_powers(o, p_mech, self.electrical_power(o, speed_rad_s, torque_nm, p_mech))

    def torque_for_electrical_power(self, o, speed_rad_s, power_elec_w, torque_nm, power_elec_now_w,
                                    torque_cap_nm, active=True):
        """Torque that draws ``power_elec_w`` from the bus at speed ω, Nm (clipped to ±cap).

        Secant iterations on T·ω + P_loss(ω, T) = target, started from the current point
        (``torque_nm`` drawing ``power_elec_now_w``) and a first guess at the current efficiency
        (fixed loss if the sign changes); exact once two iterates share a map cell (the loss is
        piecewise linear in T at fixed ω). Returns the best iterate (a rare secant that oscillates
        between cells stops at its closest point; the caller books P_elec − P_mech as the loss, so
        the energy balance stays exact either way).

        Args:
            speed_rad_s: machine speed, rad/s (|ω| > 0).
            power_elec_w: target DC-bus power, W.
            torque_nm, power_elec_now_w: current torque (Nm) and its bus power (W).
            torque_cap_nm: torque limit at this speed, Nm (≥ 0).
            active: where the caller uses the result (others do not hold the iterations up).
        """
        t0, f0 = torque_nm, power_elec_now_w - power_elec_w
        same_sign = power_elec_w * power_elec_now_w > 0.0          # first guess: efficiency held
        scaled = t0 * power_elec_w / o.where(same_sign, power_elec_now_w, 1.0)
        t1 = o.clip(o.where(same_sign, scaled, t0 - f0 / speed_rad_s), -torque_cap_nm, torque_cap_nm)
        best_t, best_f, live = t0, o.abs(f0), active
        neg_cap, at_speed = -torque_cap_nm, self.speed_part(o, speed_rad_s)
        for _ in range(_INVERSE_ITERATIONS):
            f1 = self.electrical_power(o, speed_rad_s, t1, None, at_speed) - power_elec_w
            abs_f1 = o.abs(f1)
            better = live & (abs_f1 < best_f)                 # keep the best iterate (safeguard)
            best_t, best_f = o.where(better, t1, best_t), o.where(better, abs_f1, best_f)
            df = f1 - f0
            ok = o.abs(df) > _TINY_POWER_W
            t2 = o.clip(o.where(ok, t1 - f1 * (t1 - t0) / o.where(ok, df, 1.0), t1), neg_cap, torque_cap_nm)
            # a converged element freezes, so its result does not depend on the others in the batch
            live = live & (o.abs(t2 - t1) > _INVERSE_TOL_NM) & (abs_f1 > _INVERSE_TOL_W)
            t0, f0, t1 = t1, f1, o.where(live, t2, t1)
            if not o.any(live):
                break
        return best_t


def efficiency_from_powers(o, power_mech_w, power_elec_w):
    """Machine efficiency from its shaft and bus powers, – (0–1).

    Motoring (P_mech > 0): P_mech/P_elec; generating with power returned (P_elec < 0):
    P_elec/P_mech; otherwise (T = 0, or losses exceeding the shaft power) 0.
    """
    motoring = power_mech_w > 0.0
    num = o.where(motoring, power_mech_w, power_elec_w)
    den = o.where(motoring, power_elec_w, power_mech_w)
    useful = motoring | (power_elec_w < 0.0)
    return o.where(useful, num / o.where(o.abs(den) > _TINY_POWER_W, den, 1.0), 0.0)
