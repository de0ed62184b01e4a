"""The project's own default Prius maps, built from documented loss models (no copied data).

Engine — a Willans-line model (Guzzella & Sciarretta, *Vehicle Propulsion Systems*, 3rd ed., §4.2):
fuel power = (brake power + friction power) / indicated efficiency,

    P_fuel(ω, T) = (T + T_f(ω))·ω / e(ω),   T_f(ω) = T_f0 + c_f·ω²,
    e(ω) = e_max·(1 − k_e·((ω − ω_best)/ω_best)²),

and fuel rate = P_fuel / LHV. e_max is **calibrated**: chosen so the best BSFC over the map equals
the published figure (≈ 224 g/kWh for the Prius 1NZ-FXE Atkinson engine, ≈ 37 % brake efficiency).

Electric machines — copper, iron, mechanical and inverter losses (Guzzella & Sciarretta §4.3;
Hendershot & Miller, *Design of Brushless PM Motors*):

    L(ω, T) = s·P_rated·(a_cu·(T/T_max)² + a_fe·(ω/ω_max)^1.5 + a_m·(ω/ω_max) + a_sw·|T|/T_max
                         + a_fw·φ²·λ),

with φ = (|ω| − ω_b)/(ω_max − ω_b) above base speed ω_b = P_max/T_max (field weakening), else 0,
load λ = |T|·max(|ω|, ω_b)/P_max (the d-axis current grows with load; at no load the boosted bus
covers the back-EMF, so no-load loss is iron + mechanical only),
and inverter switching loss ∝ phase current ∝ |T| (so a machine at rest with no torque loses nothing);

used directly as the machine's loss map (P_elec = T·ω + L, continuous through T = 0). The scale s
is **calibrated** so the peak efficiency η = P/(P + L) inside the envelope equals the published
figure (MG2 ≈ 0.94, MG1 ≈ 0.90). User efficiency maps (CSV) are converted to loss grids by
:func:`loss_grid_from_efficiency`. Battery tables are built in :mod:`hev_sim.model.battery`.
"""
from __future__ import annotations

import numpy as np

from hev_sim.model.maps import Map2D

_BISECT_STEPS = 80
"""Bisection iterations for the calibrations (converges to float precision)."""
_W_PER_KW = 1000.0
_S_PER_H = 3600.0


def engine_fuel_power_shape(speed_rad_s, torque_nm, p) -> np.ndarray:
    """Willans fuel power with e_max = 1 (to be divided by the calibrated e_max), W.

    Args:
        speed_rad_s: engine speed grid, rad/s.
        torque_nm: brake torque grid, Nm (≥ 0).
        p: :class:`hev_sim.model.engine.EngineParams`.
    """
    w = np.asarray(speed_rad_s, float)
    t_f = p.friction_torque_0_nm + p.friction_torque_quad_nm_s2 * w * w
    rel = (w - p.speed_best_rad_s) / p.speed_best_rad_s
    e_rel = np.maximum(1.0 - p.indicated_eff_speed_curv * rel * rel, p.indicated_eff_floor_rel)
    return (np.asarray(torque_nm, float) + t_f) * w / e_rel


def engine_fuel_map(p, torque_max_fn) -> Map2D:
    """Default engine fuel-rate map (g/s) over speed × torque, calibrated to the best BSFC.

    Args:
        p: :class:`hev_sim.model.engine.EngineParams`.
        torque_max_fn: callable ω (rad/s, array) → maximum brake torque (Nm, array).
    """
    w = np.linspace(0.0, p.speed_max_rad_s, p.map_speed_points)
    t = np.linspace(0.0, p.torque_max_nm * p.map_torque_headroom, p.map_torque_points)
    W, T = np.meshgrid(w, t, indexing="ij")
    shape = engine_fuel_power_shape(W, T, p)
    valid = (W >= p.speed_idle_rad_s) & (T > 0) & (T <= torque_max_fn(W) + 1e-9)
    # bsfc (g/kWh) = fuel_power/(LHV·e_max)·3.6e6/P; min over valid points = target → solve e_max
    ratio = shape[valid] / (W[valid] * T[valid])            # fuel power per brake power at e_max=1
    e_max = ratio.min() * _S_PER_H * _W_PER_KW / (p.bsfc_best_g_kwh * p.fuel_lhv_j_g)
    fuel_g_s = shape / (e_max * p.fuel_lhv_j_g)
    return Map2D.from_grid("engine fuel (loss model)", w, t, fuel_g_s)


def machine_loss_shape(speed_rad_s, torque_nm, p) -> np.ndarray:
    """Machine loss with scale s = 1, W (see module docstring)."""
    tr = np.abs(torque_nm) / p.torque_max_nm
    wr = np.abs(speed_rad_s) / p.speed_max_rad_s
    w_base = p.power_max_w / p.torque_max_nm
    fw = np.maximum(np.abs(speed_rad_s) - w_base, 0.0) / max(p.speed_max_rad_s - w_base, 1e-9)
    load = np.abs(torque_nm) * np.maximum(np.abs(speed_rad_s), w_base) / p.power_max_w
    return p.power_max_w * (p.loss_copper_frac * tr * tr + p.loss_iron_frac * wr ** 1.5
                            + p.loss_mech_frac * wr + p.loss_const_frac * tr
                            + p.loss_field_weakening_frac * fw * fw * load)


def machine_loss_scale(p, torque_max_fn) -> float:
    """Loss scale s that puts the machine's peak efficiency inside its envelope at ``p.eff_peak``.

    Args:
        p: :class:`hev_sim.model.motor_generator.MotorGeneratorParams`.
        torque_max_fn: callable ω (rad/s, array ≥ 0) → torque limit (Nm, array).

    Returns:
        s, – (the loss is s × :func:`machine_loss_shape`).
    """
    w = np.linspace(0.0, p.speed_max_rad_s, p.map_speed_points)
    t = np.linspace(0.0, p.torque_max_nm, p.map_torque_points)
    W, T = np.meshgrid(w, t, indexing="ij")
    mech = W * T
    shape = machine_loss_shape(W, T, p)
    inside = (mech > 0) & (T <= torque_max_fn(W) + 1e-9)
    mech, shape = mech[inside], shape[inside]
    lo, hi = 1e-6, 1e3                          # bracket of the loss scale s
    for _ in range(_BISECT_STEPS):
        s = np.sqrt(lo * hi)
        peak = np.max(mech / (mech + s * shape))
        lo, hi = (s, hi) if peak > p.eff_peak else (lo, s)
    return float(np.sqrt(lo * hi))


def machine_loss_map(p, torque_max_fn) -> Map2D:
    """Default quarter loss map P_loss(|ω|, |T|) ≥ 0 of an electric machine, W, calibrated.

    The loss model is even in ω and in T, so the quarter map mirrored to all four quadrants is
    exact (up to bilinear interpolation) and continuous through T = 0, where it is the no-load
    (iron, friction, inverter, field-weakening) loss.

    Args:
        p: :class:`hev_sim.model.motor_generator.MotorGeneratorParams`.
        torque_max_fn: callable ω (rad/s, array ≥ 0) → torque limit (Nm, array).
    """
    w, t, _, _, loss = _quarter_loss_grid(p, torque_max_fn)
    return Map2D.from_grid("machine loss (loss model)", w, t, loss)


def _quarter_loss_grid(p, torque_max_fn):
    """Speed axis, torque axis, their mesh (W, T) and the calibrated loss on it, W."""
    s = machine_loss_scale(p, torque_max_fn)
    w = np.linspace(0.0, p.speed_max_rad_s, p.map_speed_points)
    t = np.linspace(0.0, p.torque_max_nm, p.map_torque_points)
    W, T = np.meshgrid(w, t, indexing="ij")
    return w, t, W, T, s * machine_loss_shape(W, T, p)


def machine_eff_map(p, torque_max_fn) -> Map2D:
    """Quarter efficiency map η = P/(P + L) of the loss model (for the legacy efficiency mode).

    Args:
        p: :class:`hev_sim.model.motor_generator.MotorGeneratorParams`.
        torque_max_fn: callable ω (rad/s, array ≥ 0) → torque limit (Nm, array).
    """
    w, t, W, T, loss = _quarter_loss_grid(p, torque_max_fn)
    mech = W * T
    eff = np.where(mech > 0, mech / np.maximum(mech + loss, 1e-300), 0.0)
    return Map2D.from_grid("machine efficiency (loss model)", w, t, np.maximum(eff, p.eff_floor))


def _unfold(axis: np.ndarray, values: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Mirror a grid that starts at 0 along one dimension onto the negative side."""
    if axis[0] != 0.0:
        return axis, values
    idx = np.arange(axis.size - 1, 0, -1)
    return (np.concatenate((-axis[idx], axis)),
            np.concatenate((np.take(values, idx, axis=dim), values), axis=dim))


def loss_grid_from_efficiency(speed_rad_s, torque_nm, eff, eff_floor: float):
    """Convert an efficiency grid η(ω, T) into a four-quadrant loss grid P_loss(ω, T) ≥ 0, W.

    The grid is first made uniform as :meth:`Map2D.from_grid` does; a quarter map (both axes
    starting at 0) is then unfolded to all four quadrants (η mirrored).
    At each grid point with P = T·ω ≠ 0: motoring (P > 0) ``L = |P|(1/η − 1)``, generating
    (P < 0) ``L = |P|(1 − η)`` — exactly what P/η and P·η give there. At ω = 0 the map carries no
    loss information (P = 0), so L = 0 (as P/η gives). On the T = 0 column (ω ≠ 0) η says
    nothing either, so the loss is interpolated linearly in T between the nearest columns on
    either side (the nearest one's value if T = 0 is an edge): the loss is continuous through
    T = 0 instead of jumping between the motoring and generating formulas.

    Args:
        speed_rad_s: row axis, rad/s (strictly increasing).
        torque_nm: column axis, Nm (strictly increasing).
        eff: efficiencies, shape (n_speed, n_torque), 0–1 (floored at ``eff_floor``).
        eff_floor: lowest efficiency used, – (keeps 1/η finite).

    Returns:
        (speed axis, torque axis, loss grid) with the unfolded axes.
    """
    w, t, v = Map2D.uniform_grid("machine efficiency", speed_rad_s, torque_nm, eff)
    v = np.maximum(v, eff_floor)
    if w[0] == 0.0 and t[0] == 0.0:
        w, v = _unfold(w, v, 0)
        t, v = _unfold(t, v, 1)
    W, T = np.meshgrid(w, t, indexing="ij")
    mech = W * T
    loss = np.where(mech > 0, np.abs(mech) * (1.0 / v - 1.0), np.abs(mech) * (1.0 - v))
    zero = np.flatnonzero(t == 0.0)
    if zero.size:
        j = int(zero[0])
        if 0 < j < t.size - 1:
            f = (0.0 - t[j - 1]) / (t[j + 1] - t[j - 1])
            loss[:, j] = (1.0 - f) * loss[:, j - 1] + f * loss[:, j + 1]
        elif t.size > 1:
            loss[:, j] = loss[:, 1 if j == 0 else j - 1]
        loss[w == 0.0, j] = 0.0
    return w, t, loss
