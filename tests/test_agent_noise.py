"""Exploration noises: statistics with seeded RNGs, reset, parameter noise copy/adapt/legacy."""
import numpy as np
import pytest
import torch

from hev_sim import configtools
from hev_ems_agent.config import NoiseConfig
from hev_ems_agent.networks import StackedMLP, actor_spec
from hev_ems_agent.noise import (GaussianActionNoise, NoActionNoise, OUActionNoise, explore,
                                 make_action_noise, ou_stationary_variance)
from hev_ems_agent.param_noise import StackedParamNoise

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.mark.parametrize("var", [0.02, 0.06])
def test_gaussian_variance_matches_config(var):
    n = make_action_noise(NoiseConfig(action="gaussian", action_variance=var), np.random.default_rng(1))
    x = np.array([n() for _ in range(20000)])
    assert isinstance(n, GaussianActionNoise)
    assert abs(x.mean()) < 0.01 and x.var() == pytest.approx(var, rel=0.05)


@pytest.mark.parametrize("var,theta", [(0.09, 0.15), (0.13, 0.5)])
def test_ou_stationary_variance_and_correlation(var, theta):
    n = OUActionNoise(var, theta, 1.0, np.random.default_rng(2))
    assert ou_stationary_variance(n.sigma, theta, 1.0) == pytest.approx(var)
    n.x = np.sqrt(var) * 0.0
    x = np.array([n() for _ in range(60000)])[1000:]
    assert x.var() == pytest.approx(var, rel=0.1)
    lag1 = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert lag1 == pytest.approx(1.0 - theta, abs=0.03)


def test_ou_reset_restarts_at_mu_and_same_seed_same_sequence():
    a = OUActionNoise(0.1, 0.15, 1.0, np.random.default_rng(5))
    b = OUActionNoise(0.1, 0.15, 1.0, np.random.default_rng(5))
    sa = [a() for _ in range(10)]
    assert sa == [b() for _ in range(10)]
    a.reset()
    assert a.x == 0.0
    with pytest.raises(ValueError, match="theta"):
        OUActionNoise(0.1, 3.0, 1.0, np.random.default_rng(0))


def test_explore_clips_and_none_is_zero():
    assert np.array_equal(explore(np.array([0.9, 0.1, 0.5]), np.array([0.5, -0.5, 0.1])), [1.0, 0.0, 0.6])
    assert make_action_noise(NoiseConfig(action="none"), np.random.default_rng(0))() == 0.0
    assert isinstance(make_action_noise(NoiseConfig(action="none"), None), NoActionNoise)


def test_noise_config_validation_names_field():
    with pytest.raises(configtools.ConfigError, match="action_variance"):
        configtools.from_dict(NoiseConfig, {"action_variance": -1.0})
    with pytest.raises(configtools.ConfigError, match="param"):
        configtools.from_dict(NoiseConfig, {"param": "sometimes"})
    assert NoiseConfig(param="adaptive", param_initial_variance=0.04).target_std == pytest.approx(0.2)


def _actor(k, seed=0):
    return StackedMLP(actor_spec((16, 8)), k, [torch.Generator().manual_seed(seed + i) for i in range(k)])


def test_adaptive_perturbs_a_copy_and_legacy_writes_in_place():
    cfgs = [NoiseConfig(action="none", param="adaptive"), NoiseConfig(action="none", param="legacy"),
            NoiseConfig(action="none")]
    actor = _actor(3)
    before = [p.detach().clone() for p in actor.flat_params()]
    pn = StackedParamNoise(cfgs, [np.random.default_rng(i) for i in range(3)], actor.flat_params())
    for k in range(3):
        pn.on_episode_start(k, actor.flat_params())
    after = actor.flat_params()
    assert torch.equal(after[0][0], before[0][0])          # adaptive: actor untouched
    assert not torch.equal(pn.perturbed[0][0], before[0][0])  # … its copy perturbed
    assert not torch.equal(after[0][1], before[0][1])      # legacy: in place
    assert torch.equal(after[0][2], before[0][2])          # none
    obs = torch.randn(3, 5, 3)
    out = pn.acting_output(actor.flat_params(), obs, None)
    assert not torch.allclose(out[0], actor(obs)[0]) and torch.equal(out[2], actor(obs)[2])


@pytest.mark.parametrize("target,grows", [(5.0, True), (1e-6, False)])
def test_sigma_adapts_toward_target_distance(target, grows):
    cfg = NoiseConfig(action="none", param="adaptive", param_target_std=target, param_adapt_every=2)
    actor = _actor(1)
    pn = StackedParamNoise([cfg], [np.random.default_rng(0)], actor.flat_params())
    s0 = pn.sigma[0]
    obs = torch.randn(1, 32, 3)
    for _ in range(10):
        pn.adapt(actor.flat_params(), obs, None, np.array([True]))
    expect = s0 * cfg.param_adapt_factor ** (5 if grows else -5)
    assert pn.sigma[0] == pytest.approx(expect) and np.isfinite(pn.last_distance[0])
    pn.adapt(actor.flat_params(), obs, None, np.array([False]))   # inactive: no count, no change
    assert pn.updates[0] == 10
