"""The paper's reward and the fuel accounting (one home for fuel constants and SoC correction)."""
from __future__ import annotations

import argparse
from types import SimpleNamespace

import numpy as np
import pytest

from hev_sim.configtools import ConfigError, add_arguments, from_dict, from_namespace, parameter_specs
from hev_sim.envs.reward import RewardConfig, elec_equiv_g, paper_reward
from hev_sim.model import accounting as acc


def test_defaults_are_the_papers():
    cfg = RewardConfig()
    assert (cfg.alpha, cfg.beta, cfg.n, cfg.soc_ref) == (1.0, 350.0, 2.0, 0.6)
    assert cfg.elec_equiv_efficiency == acc.FUEL_TO_BATTERY_EFFICIENCY


def test_formula_by_hand():
    fuel_g, p_batt_w, soc, dt = 0.8, 6000.0, 0.55, 1.0
    r, elec = paper_reward(fuel_g, p_batt_w, soc, dt)
    e = p_batt_w * dt / (0.33 * 42.6e3)
    assert elec == pytest.approx(e)
    assert r == pytest.approx(-(1.0 * (fuel_g + e) + 350.0 * (0.6 - 0.55) ** 2))


def test_signs_charging_is_a_credit_and_deviation_costs():
    r_dis, e_dis = paper_reward(0.0, 5e3, 0.6)
    r_chg, e_chg = paper_reward(0.0, -5e3, 0.6)
    assert e_dis > 0 > e_chg and e_dis == pytest.approx(-e_chg)
    assert r_chg > 0 > r_dis
    assert paper_reward(0.0, 0.0, 0.6)[0] == 0.0
    below, above = paper_reward(0.0, 0.0, 0.5)[0], paper_reward(0.0, 0.0, 0.7)[0]
    assert below == pytest.approx(above) and below == pytest.approx(-350 * 0.01)


def test_paper_code_convention_and_odd_exponent():
    paper = RewardConfig(elec_equiv_efficiency=1.0)
    assert paper_reward(0.0, 42600.0, 0.6, 1.0, paper)[1] == pytest.approx(1.0)  # P/42600 g
    odd = RewardConfig(n=3.0, beta=1000.0)
    assert paper_reward(0.0, 0.0, 0.7, cfg=odd)[0] == pytest.approx(-1.0)        # |−0.1|³·1000
    assert paper_reward(0.0, 0.0, 0.5, cfg=odd)[0] == pytest.approx(-1.0)


def test_vectorised_broadcast():
    fuel = np.array([[0.1], [0.2]])
    r, elec = paper_reward(fuel, np.array([1e3, 0.0, -1e3]), 0.6, 0.5)
    assert r.shape == (2, 3) and elec.shape == (3,)
    assert elec_equiv_g(np.ones(4) * 1e3, 2.0).shape == (4,)
    np.testing.assert_allclose(r[1] - r[0], -0.1)


def test_config_through_configtools():
    specs = {s.name: s for s in parameter_specs(RewardConfig)}
    assert set(specs) == {"alpha", "beta", "n", "soc_ref", "elec_equiv_efficiency"}
    assert all(s.doc for s in specs.values()) and specs["soc_ref"].range == (0.0, 1.0)
    parser = argparse.ArgumentParser()
    add_arguments(parser, RewardConfig)
    cfg = from_namespace(RewardConfig, parser.parse_args(["--beta", "200", "--soc-ref", "0.55"]))
    assert cfg == RewardConfig(beta=200.0, soc_ref=0.55)
    with pytest.raises(ConfigError, match="soc_ref"):
        from_dict(RewardConfig, {"soc_ref": 1.2})
    with pytest.raises(ConfigError, match="beta"):
        RewardConfig(beta=-1.0)
    with pytest.raises(ConfigError, match="alpha"):
        RewardConfig(alpha=float("nan"))


def test_fuel_per_100km_and_errors():
    assert acc.fuel_l_per_100km(749.0, 20e3) == pytest.approx(5.0)      # 1 L over 20 km
    np.testing.assert_allclose(acc.fuel_l_per_100km(np.array([749.0, 1498.0]), 1e5), [1.0, 2.0])
    with pytest.raises(ValueError, match="distance_m"):
        acc.fuel_l_per_100km(1.0, 0.0)


def test_soc_correction():
    batt = SimpleNamespace(capacity_ah=6.5, voltage_nom_v=201.6)
    de = 0.1 * 6.5 * 201.6 * 3600                                        # J taken out of the pack
    expect = 300.0 + de / (0.33 * 42.6e3)
    assert acc.soc_corrected_fuel_g(300.0, 0.6, 0.5, batt) == pytest.approx(expect)
    assert acc.soc_corrected_fuel_g(300.0, 0.5, 0.6, batt) == pytest.approx(600.0 - expect)
    assert acc.soc_corrected_fuel_g(300.0, 0.6, 0.6, batt) == 300.0
    assert acc.soc_corrected_fuel_g(300.0, 0.6, 0.5, capacity_ah=6.5, voltage_nom_v=201.6) == pytest.approx(expect)
    with pytest.raises(ValueError, match="capacity"):
        acc.soc_corrected_fuel_g(1.0, 0.6, 0.5, SimpleNamespace(voltage_nom_v=200.0))


def test_soc_correction_defaults_to_the_prius_pack():
    from hev_sim.model.params import prius
    b = prius().battery
    got = acc.soc_corrected_fuel_g(0.0, 0.6, 0.5)
    assert got == pytest.approx(0.1 * b.capacity_ah * b.voltage_nom_v * 3600 / (0.33 * 42.6e3))
    assert 30.0 < got < 40.0                      # 6.5 Ah · 201.6 V · 0.1 ≈ 0.47 MJ ≈ 33 g
