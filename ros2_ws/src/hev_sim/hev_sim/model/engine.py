"""Internal-combustion engine: torque envelope, fuel map, best-efficiency (optimal operating) line.

Quasi-static: for a commanded brake power P the engine runs on its best-efficiency line,
ω = ω_opt(P), T = P/ω; fuel rate (g/s) is read from the fuel map at (ω, T). Below
``power_on_min_w`` the engine is off (no fuel, no torque). The best-efficiency line is computed
from whichever fuel map is loaded (minimum fuel rate per power over the admissible speeds), unless
an explicit line is loaded from CSV.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hev_sim.configtools import ConfigError
from hev_sim.model import loss_models
from hev_sim.model.map_csv import load_matrix_csv, load_table_csv, speed_column
from hev_sim.model.maps import NUMPY_OPS as _NP
from hev_sim.model.maps import Map1D, Map2D
from hev_sim.units import FUEL_LHV_J_PER_G
from hev_sim.units import RPM_TO_RAD_S

_RPM = RPM_TO_RAD_S
_S_PER_H = 3600.0
_W_PER_KW = 1000.0


@dataclass(frozen=True)
class EngineParams:
    """Engine ratings, loss-model coefficients and optional map files (Prius 1NZ-FXE class)."""

    power_max_w: float = field(default=56e3, metadata={"range": (1.0, 1e7)})
    """Maximum brake power, W (paper Table I: 56 kW); also the action scale."""
    torque_max_nm: float = field(default=120.0, metadata={"range": (1.0, 1e5)})
    """Peak brake torque, Nm (paper Table I: 120 Nm)."""
    speed_idle_rad_s: float = field(default=1000 * _RPM, metadata={"range": (0.0, 1e4)})
    """Lowest firing speed, rad/s (1000 rpm, Prius 1NZ-FXE; Toyota THS-II literature)."""
    speed_max_rad_s: float = field(default=5000 * _RPM, metadata={"range": (1.0, 1e4)})
    """Maximum engine speed, rad/s (5000 rpm, Prius Gen-2 rated-power speed)."""
    speed_torque_peak_rad_s: float = field(default=4000 * _RPM, metadata={"range": (1.0, 1e4)})
    """Speed above which the full torque is available, rad/s (≈ 4000–4200 rpm for the 1NZ-FXE)."""
    torque_low_speed_drop: float = field(default=0.35, metadata={"range": (0.0, 1.0)})
    """Relative torque drop at zero speed of the quadratic low-speed envelope, – (assumed)."""
    power_on_min_w: float = field(default=500.0, metadata={"range": (0.0, 1e6)})
    """Commands below this brake power switch the engine off, W (paper code's 500 W threshold)."""
    fuel_lhv_j_g: float = field(default=FUEL_LHV_J_PER_G, metadata={"range": (1.0, 1e6)})
    """Fuel lower heating value, J/g (default: hev_sim.units.FUEL_LHV_J_PER_G, 42.6 kJ/g)."""
    bsfc_best_g_kwh: float = field(default=224.0, metadata={"range": (50.0, 2000.0)})
    """Calibration target: best BSFC of the map, g/kWh (Prius 1NZ-FXE ≈ 224 g/kWh, ≈ 37 %)."""
    speed_best_rad_s: float = field(default=3500 * _RPM, metadata={"range": (1.0, 1e4)})
    """Peak indicated efficiency speed, rad/s (3500 rpm puts the best BSFC at ≈ 3000 rpm; docs/model.md)."""
    indicated_eff_speed_curv: float = field(default=0.25, metadata={"range": (0.0, 10.0)})
    """Curvature k_e of indicated efficiency vs relative speed, – (assumed, Willans model)."""
    indicated_eff_floor_rel: float = field(default=0.3, metadata={"range": (0.01, 1.0)})
    """Lower bound of e(ω)/e_max, – (keeps the model finite far from ω_best)."""
    friction_torque_0_nm: float = field(default=8.0, metadata={"range": (0.0, 1e3)})
    """Friction torque at zero speed T_f0, Nm (≈ 0.55 bar fmep for 1.5 l; Heywood ch. 13)."""
    friction_torque_quad_nm_s2: float = field(default=6.0e-5, metadata={"range": (0.0, 1.0)})
    """Quadratic friction coefficient c_f, Nm·s² (≈ 14 Nm total at 3000 rpm; Heywood ch. 13)."""
    map_speed_points: int = field(default=101, metadata={"range": (2, 10000)})
    """Speed grid points of the generated fuel map, –."""
    map_torque_points: int = field(default=61, metadata={"range": (2, 10000)})
    """Torque grid points of the generated fuel map, –."""
    map_torque_headroom: float = field(default=1.05, metadata={"range": (1.0, 2.0)})
    """Generated map spans torque 0 … headroom × torque_max_nm, –."""
    line_power_step_w: float = field(default=250.0, metadata={"range": (1.0, 1e5)})
    """Power step of the tabulated best-efficiency line, W."""
    line_speed_step_rad_s: float = field(default=1.0, metadata={"range": (0.01, 100.0)})
    """Speed resolution of the best-efficiency line search, rad/s."""
    fuel_map_csv: str = ""
    """Optional CSV fuel map (matrix format, g/s or g/kWh, see docs/model.md); '' = loss model."""
    fuel_map_quantity: str = field(default="fuel_rate_g_s", metadata={"choices": ("fuel_rate_g_s", "bsfc_g_kwh")})
    """What the fuel-map CSV holds: fuel_rate_g_s or bsfc_g_kwh."""
    torque_max_csv: str = ""
    """Optional CSV torque envelope (columns speed_rad_s|speed_rpm, torque_max_nm); '' = model."""
    optimal_line_csv: str = ""
    """Optional CSV best-efficiency line (columns power_w, speed_rad_s); '' = computed from map."""

    def __post_init__(self):
        if not self.speed_idle_rad_s < self.speed_max_rad_s:
            raise ConfigError("EngineParams.speed_idle_rad_s must be below speed_max_rad_s "
                              f"(got {self.speed_idle_rad_s} ≥ {self.speed_max_rad_s})")
        if self.power_max_w > self.torque_max_nm * self.speed_max_rad_s:
            raise ConfigError("EngineParams.power_max_w exceeds torque_max_nm × speed_max_rad_s; "
                              "raise the speed or torque limit or lower the power")
        if self.fuel_map_quantity not in ("fuel_rate_g_s", "bsfc_g_kwh"):
            raise ConfigError("EngineParams.fuel_map_quantity must be 'fuel_rate_g_s' or 'bsfc_g_kwh'")


class Engine:
    """Engine maps and operating-point functions (array namespace ``o`` first)."""

    def __init__(self, params: EngineParams = EngineParams()):
        self.params = p = params
        self.torque_max_map = self._torque_envelope(p)
        self.fuel_map = self._fuel_map(p)
        self.optimal_speed_map = self._optimal_line(p)

    def _model_torque_max(self, w):
        p = self.params
        rel = np.clip(1.0 - np.asarray(w, float) / p.speed_torque_peak_rad_s, 0.0, 1.0)
        t = p.torque_max_nm * (1.0 - p.torque_low_speed_drop * rel * rel)
        return np.minimum(t, p.power_max_w / np.maximum(w, 1e-9))

    def _torque_envelope(self, p) -> Map1D:
        if p.torque_max_csv:
            cols = load_table_csv(p.torque_max_csv, ("torque_max_nm",))
            w = speed_column(p.torque_max_csv)
            return Map1D.from_points("engine torque_max", w, cols["torque_max_nm"])
        w = np.linspace(0.0, p.speed_max_rad_s, p.map_speed_points)
        return Map1D.from_points("engine torque_max", w, self._model_torque_max(w))

    def _fuel_map(self, p) -> Map2D:
        if not p.fuel_map_csv:
            env = self.torque_max_map
            return loss_models.engine_fuel_map(p, lambda w: env(_NP, w))
        w, t, v = load_matrix_csv(p.fuel_map_csv)
        if p.fuel_map_quantity == "bsfc_g_kwh":
            v = v * (w[:, None] * t[None, :]) / (_S_PER_H * _W_PER_KW)
        return Map2D.from_grid(f"engine fuel map {p.fuel_map_csv}", w, t, v)

    def _optimal_line(self, p) -> Map1D:
        if p.optimal_line_csv:
            c = load_table_csv(p.optimal_line_csv, ("power_w", "speed_rad_s"))
            return Map1D.from_points("engine optimal line", c["power_w"], c["speed_rad_s"])
        power = np.arange(0.0, p.power_max_w + p.line_power_step_w / 2, p.line_power_step_w)
        w = np.arange(p.speed_idle_rad_s, p.speed_max_rad_s + 1e-9, p.line_speed_step_rad_s)
        P, W = np.meshgrid(power, w, indexing="ij")
        T = P / W
        fuel = self.fuel_map(_NP, W, T)
        fuel = np.where(T <= self.torque_max_map(_NP, W) + 1e-9, fuel, np.inf)
        best = np.argmin(fuel, axis=1)
        speed = w[best]
        speed[~np.isfinite(fuel[np.arange(power.size), best])] = p.speed_max_rad_s
        return Map1D.from_points("engine optimal line", power, speed)

    def optimal_speed(self, o, power_w):
        """Speed on the best-efficiency line for a brake power, rad/s."""
        return self.optimal_speed_map(o, power_w)

    def torque_max(self, o, speed_rad_s):
        """Maximum brake torque at a speed, Nm."""
        return self.torque_max_map(o, speed_rad_s)

    def fuel_rate(self, o, speed_rad_s, torque_nm):
        """Fuel mass flow at an operating point, g/s (caller zeroes it when the engine is off)."""
        return self.fuel_map(o, speed_rad_s, torque_nm)

    def bsfc_best(self) -> tuple[float, float, float]:
        """(best BSFC g/kWh, its speed rad/s, its torque Nm) over the map inside the envelope."""
        w, t = self.fuel_map.axes()
        W, T = np.meshgrid(w, t, indexing="ij")
        ok = (T > 0) & (W >= self.params.speed_idle_rad_s) & (T <= self.torque_max(_NP, W) + 1e-9)
        bsfc = np.where(ok, self.fuel_map.values / np.maximum(W * T, 1e-9) * _S_PER_H * _W_PER_KW, np.inf)
        i = np.unravel_index(np.argmin(bsfc), bsfc.shape)
        return float(bsfc[i]), float(W[i]), float(T[i])
