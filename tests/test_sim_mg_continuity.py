"""Machine electrical power is continuous in torque through T = 0 (the loss-map formulation).

Both machines, both map sources (the default loss model and a CSV efficiency map converted to a
loss map). The legacy ``map_mode="efficiency"`` (P/η, P·η) is checked to *fail* the same test, so
the test can tell the two apart.
"""
from __future__ import annotations

import numpy as np
import pytest

from hev_sim.model.maps import NUMPY_OPS as O
from hev_sim.model.maps import SCALAR_OPS
from hev_sim.model.motor_generator import MG1Params, MotorGenerator, MotorGeneratorParams
from hev_sim.model.powertrain import Powertrain

N_FINE = 2001
"""Torque samples across ±TORQUE_SPAN_FRAC · T_max."""
TORQUE_SPAN_FRAC = 0.1
"""Half-width of the sampled torque band, fraction of T_max."""
SPEED_FRACS = (0.1, 0.35, 0.7)
"""Sampled speeds, fractions of ω_max (also negative: MG1 runs backwards)."""


def _eta_csv(path, params):
    """A synthetic quarter efficiency map shaped like many bench maps: η → ~0 at zero torque/speed."""
    w = np.linspace(0.0, params.speed_max_rad_s, 21)
    t = np.linspace(0.0, params.torque_max_nm, 17)
    W, T = np.meshgrid(w, t, indexing="ij")
    eta = 0.02 + 0.9 * (1 - np.exp(-W / (0.15 * w[-1]))) * (1 - np.exp(-T / (0.1 * t[-1])))
    lines = ["speed_rad_s\\torque_nm," + ",".join(f"{x:.6f}" for x in t)]
    lines += [f"{wi:.6f}," + ",".join(f"{x:.6f}" for x in row) for wi, row in zip(w, eta)]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def _machines(tmp_path, map_mode="loss"):
    out = {}
    for name, cls in (("mg1", MG1Params), ("mg2", MotorGeneratorParams)):
        out[f"{name}-model"] = MotorGenerator(cls(map_mode=map_mode))
        out[f"{name}-csv"] = MotorGenerator(cls(eff_map_csv=_eta_csv(tmp_path / f"{name}.csv", cls()),
                                                map_mode=map_mode))
    return out


def _max_jump(mg, speed, n):
    t_max = mg.params.torque_max_nm * TORQUE_SPAN_FRAC
    t = np.linspace(-t_max, t_max, n)
    return float(np.max(np.abs(np.diff(mg.electrical_power(O, np.full(n, speed), t)))))


def _jumps(mg):
    """Per speed: (max jump at N_FINE samples, max jump at twice the resolution, |ω|·ΔT)."""
    rows = []
    for frac in SPEED_FRACS:
        for sign in (1.0, -1.0):
            w = sign * frac * mg.params.speed_max_rad_s
            dt = 2 * mg.params.torque_max_nm * TORQUE_SPAN_FRAC / (N_FINE - 1)
            rows.append((_max_jump(mg, w, N_FINE), _max_jump(mg, w, 2 * N_FINE - 1), abs(w) * dt))
    return rows


def test_electrical_power_is_continuous_through_zero_torque(tmp_path):
    for name, mg in _machines(tmp_path).items():
        for coarse, fine, mech_step in _jumps(mg):
            # Lipschitz: the biggest step is a few shaft-power steps and halves with the torque step
            assert coarse <= 4.0 * mech_step, name
            assert fine <= 0.6 * coarse, name


def test_legacy_efficiency_mode_is_discontinuous_and_detected(tmp_path):
    # the check above must be able to fail: with η → small at T = 0, P/η (η interpolated) has a
    # near-vertical step there — the DP engineer's 2.8 kW drop for a 250 W engine step
    failed = [name for name, mg in _machines(tmp_path, "efficiency").items()
              if any(fine > 0.6 * coarse or coarse > 4.0 * step for coarse, fine, step in _jumps(mg))]
    assert sorted(failed) == ["mg1-csv", "mg1-model", "mg2-csv", "mg2-model"]


def test_loss_is_nonnegative_and_positive_when_spinning(tmp_path):
    rng = np.random.default_rng(5)
    for name, mg in _machines(tmp_path).items():
        w = rng.uniform(-1, 1, 500) * mg.params.speed_max_rad_s
        t = rng.uniform(-1, 1, 500) * mg.params.torque_max_nm
        loss = mg.loss(O, w, t)
        assert np.all(loss >= 0.0), name
        assert mg.loss(SCALAR_OPS, 0.5 * mg.params.speed_max_rad_s, 0.0) > 0.0, name   # no-load loss
        p = mg.electrical_power(O, w, t)
        np.testing.assert_allclose(p, w * t + loss, rtol=1e-12, atol=1e-9, err_msg=name)
    assert _machines(tmp_path)["mg2-model"].loss(SCALAR_OPS, 0.0, 0.0) == 0.0      # at rest, no torque


def test_torque_for_electrical_power_inverts_the_loss_map(tmp_path):
    rng = np.random.default_rng(11)
    for name, mg in _machines(tmp_path).items():
        w = rng.uniform(0.2, 0.9, 300) * mg.params.speed_max_rad_s
        cap = mg.torque_max(O, w)
        t_now = rng.uniform(0.3, 1.0, 300) * cap * rng.choice([-1.0, 1.0], 300)
        p_now = mg.electrical_power(O, w, t_now)
        t_goal = t_now * rng.uniform(0.0, 1.0, 300)             # give up part of the torque
        target = mg.electrical_power(O, w, t_goal)
        t = mg.torque_for_electrical_power(O, w, target, t_now, p_now, cap)
        np.testing.assert_allclose(mg.electrical_power(O, w, t), target,
                                   atol=1e-6 * mg.params.power_max_w, err_msg=name)


def test_bus_power_follows_the_engine_command_smoothly():
    # the DP engineer's case: at 22 m/s cruise, 3500 → 3750 W used to drop the bus power by 2.8 kW
    pt = Powertrain()
    cmd = np.arange(1000.0, 20000.0, 50.0)
    bus = pt.electrical_demand(22.0, 0.0, cmd).power_bus_w
    assert np.max(np.abs(np.diff(bus))) <= 3.0 * 50.0
    assert np.all(np.diff(bus) < 0.0)          # more engine power, less battery power
    r = pt.step(22.0, 0.0, np.array([3500.0, 3750.0]), 0.6)
    assert 0.0 < r.power_batt_w[0] - r.power_batt_w[1] <= 2.0 * 250.0


def test_reported_efficiency_is_derived_from_powers():
    pt = Powertrain()
    r = pt.step(np.array([10.0, 20.0, 15.0]), np.array([1.0, 0.0, -1.0]),
                np.array([0.0, 20e3, 0.0]), 0.6)
    for p_mech, p_elec, eff in ((r.torque_mg2_nm * r.speed_mg2_rad_s, r.power_mg2_elec_w, r.eff_mg2),
                                (r.torque_mg1_nm * r.speed_mg1_rad_s, r.power_mg1_elec_w, r.eff_mg1)):
        expect = np.where(p_mech > 0, p_mech / np.where(p_mech > 0, p_elec, 1.0),
                          np.where(p_elec < 0, p_elec / np.where(p_elec < 0, p_mech, 1.0), 0.0))
        np.testing.assert_allclose(eff, expect, rtol=1e-12)
        assert np.all((eff >= 0.0) & (eff < 1.0))
    assert r.eff_mg2[0] > 0.5 and r.eff_mg2[2] > 0.5        # motoring and regenerating


def test_no_load_loss_is_iron_and_mechanical_only():
    # field weakening costs only under load: at T = 0 the loss is the speed (spin) loss alone,
    # below 2 % of MG2's rating at 3000 rpm and below 5 % at 6000 rpm (was 2.7 % and 11 %)
    from hev_sim.model import loss_models
    pt = Powertrain()
    for mg in (pt.mg1, pt.mg2):
        p = mg.params
        w = np.array([0.5, 0.9]) * p.speed_max_rad_s
        s = loss_models.machine_loss_scale(p, lambda x: mg.torque_max(O, x))
        spin = s * p.power_max_w * (p.loss_iron_frac * (w / p.speed_max_rad_s) ** 1.5
                                    + p.loss_mech_frac * w / p.speed_max_rad_s)
        np.testing.assert_allclose(mg.loss(O, w, np.zeros(2)), spin, rtol=1e-9)
        assert np.all(mg.loss(O, w, np.full(2, 0.2 * p.torque_max_nm)) > spin)
    no_load_w = pt.mg2.loss(O, np.array([3000.0, 6000.0]) * np.pi / 30.0, np.zeros(2))
    assert no_load_w[0] < 0.02 * pt.mg2.params.power_max_w and no_load_w[1] < 0.05 * pt.mg2.params.power_max_w
