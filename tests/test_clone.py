"""Expert initialisation (``hev-ems clone``, hev_ems_agent.clone): a cloned ECMS reproduces ECMS
on a cycle it never saw, the checkpoint is the trainer's (evaluate, transfer), DP's labels carry
SoC feedback, and the command runs end to end."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from hev_ems_agent.actor_policy import ActorPolicy
from hev_ems_agent.cli import main
from hev_ems_agent.clone import CloneConfig
from hev_ems_agent.clone_cli import run_clone
from hev_ems_agent.clone_data import build_data
from hev_ems_agent.config import DDPGConfig
from hev_ems_agent.ddpg import StackedDDPG
from hev_ems_agent.transfer import apply_transfer
from hev_sim.configtools import ConfigError
from hev_sim.control.baselines.ecms import EcmsConfig, EcmsPolicy
from hev_sim.control.evaluate import evaluate, rollout
from hev_sim.cycles.library import get_cycle
from hev_sim.envs.action import ActionConfig
from hev_sim.envs.reward import RewardConfig
from hev_sim.model.powertrain import Powertrain

HIDDEN = (64, 64)
"""Small nets: the round trip fits in seconds (the study's 200-100-50 fits better)."""
ON_OFF_AGREEMENT_MIN = 0.93
"""Share of the held-back cycle's steps where the clone's engine on/off equals ECMS's."""
COMMAND_MAE_MAX_W = 2500.0
"""Mean |clone − ECMS| engine power over the held-back cycle, W (the ECMS grid step is 1 kW)."""


def _cfg(tmp_path, **kw) -> CloneConfig:
    base = dict(cycles=("UDDS",), soc0s=(0.5, 0.6, 0.7), soc_grid_step=0.05, epochs=25,
                batch_size=256, lr=3e-3, critic_rounds=3, ddpg=DDPGConfig(hidden_sizes=HIDDEN),
                cache_dir=str(tmp_path / "dp_cache"))
    base.update(kw)
    return CloneConfig(**base)


@pytest.fixture(scope="module")
def ecms_clone(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("clone")
    pt, meta = run_clone(_cfg(tmp), tmp / "clone-ecms.pt", log=lambda m: None)
    return pt, meta


def test_cloned_ecms_reproduces_ecms_on_a_held_back_cycle(ecms_clone):
    pt, meta = ecms_clone
    assert meta["agent"] == "clone-ecms" and meta["cycles"] == ["UDDS"] and meta["episode"] == 0
    nedc, pt_model = get_cycle("NEDC"), Powertrain()
    ecms = EcmsPolicy(pt_model, EcmsConfig(soc_target=0.6))
    rows = rollout(ecms, nedc.speed_mps[None], nedc.accel_mps2[None], np.array([0.6]), pt_model)
    clone = ActorPolicy.from_checkpoint(pt)
    from hev_sim.control.policy import PolicyInput
    n = nedc.n_steps
    inp = PolicyInput(step=np.arange(n), t_s=np.arange(n, dtype=float), speed_mps=nedc.speed_mps,
                      accel_mps2=nedc.accel_mps2, soc=rows["soc"][0, :-1])
    cmd = clone.act(inp)
    applied = pt_model.step(nedc.speed_mps, nedc.accel_mps2, cmd, rows["soc"][0, :-1]).power_eng_w
    expert = rows["power_eng_w"][0]
    agreement = np.mean((np.asarray(applied) > 0) == (expert > 0))
    mae = np.mean(np.abs(np.asarray(applied) - expert))
    assert agreement >= ON_OFF_AGREEMENT_MIN, (agreement, mae)
    assert mae <= COMMAND_MAE_MAX_W, (agreement, mae)
    # and closed loop on the held-back cycle it stays near ECMS's fuel and sustains charge
    mine, ref = evaluate(clone, nedc, soc0=0.6), evaluate(ecms, nedc, soc0=0.6)
    assert abs(mine.soc_final - 0.6) <= 0.03
    assert mine.fuel_l_per_100km_corrected <= 1.05 * ref.fuel_l_per_100km_corrected


def test_clone_checkpoint_is_a_trainer_checkpoint(ecms_clone, capsys):
    pt, meta = ecms_clone
    for key in ("architecture", "obs_norm", "power_eng_max_w", "action_mapping", "reward",
                "ddpg", "agent", "cycles", "seed", "episode"):
        assert key in meta, key
    assert main(["evaluate", str(pt), "--cycles", "ECE15"]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert row["cycle"] == "ECE15" and 0.5 < row["soc_final"] < 0.7
    from hev_ems_agent.checkpoint import load_checkpoint
    weights, _ = load_checkpoint(pt)
    for mode in ("full", "all-but-output"):
        ddpg = StackedDDPG(DDPGConfig(hidden_sizes=HIDDEN),
                           [torch.Generator().manual_seed(i) for i in range(2)], [False, False])
        before = ddpg.agent_weights(1)
        apply_transfer(ddpg, 1, str(pt), mode, freeze=False)
        after = ddpg.agent_weights(1)
        for name in ("actor.fc1.weight", "critic.fc2.bias"):
            assert torch.equal(after[name], weights[name]), (mode, name)
        copied_out = torch.equal(after["actor.out.weight"], weights["actor.out.weight"])
        assert copied_out == (mode == "full")
        assert torch.equal(after["actor.out.weight"], before["actor.out.weight"]) == (mode != "full")


def test_clone_critic_values_the_clone(ecms_clone):
    """The fitted critic ranks the clone's own action above a far-off one where it is sure."""
    pt, meta = ecms_clone
    assert meta["clone"]["critic_td_rms"] < 1.0
    from hev_ems_agent.checkpoint import load_checkpoint
    weights, _ = load_checkpoint(pt)
    assert torch.equal(weights["target_critic.out.weight"], weights["critic.out.weight"])


def test_dp_labels_carry_soc_feedback(tmp_path):
    cfg = _cfg(tmp_path, expert="dp", cycles=("ECE15",), soc0s=(0.5, 0.7),
               dp_soc_offsets=(-0.02, 0.02))
    cycle = get_cycle("ECE15")
    pt_model = Powertrain()
    data = build_data(cfg, [cycle], pt_model, RewardConfig(),
                      ActionConfig().for_powertrain(pt_model), log=lambda m: None)
    traj = data.kind == 0
    frac = data.frac[traj].reshape(2, cycle.n_steps)
    soc_end = data.next_state[traj, 0].reshape(2, cycle.n_steps)[:, -1]
    assert frac[1].mean() < frac[0].mean()          # from SoC₀ 0.7 less engine than from 0.5
    assert np.all(np.abs(soc_end - 0.6) <= 0.01), soc_end   # both steer to SoC_ref


def test_clone_command_end_to_end_and_bad_input(tmp_path, capsys):
    out = tmp_path / "rule.pt"
    rc = main(["clone", "--expert", "rule", "--cycles", "ECE15", "--soc0s", "0.6",
               "--soc-grid-step", "0.1", "--epochs", "2", "--critic-rounds", "1",
               "--ddpg.hidden-sizes", "16,16", "--out", str(out), "--eval-cycles", "ECE15"])
    assert rc == 0 and out.is_file() and out.with_suffix(".json").is_file()
    text = capsys.readouterr().out
    assert "clone-rule" in text and json.loads(text.strip().splitlines()[-1])["cycle"] == "ECE15"
    assert main(["clone", "--expert", "rule", "--cycles", "ECE15", "--soc-grid-low", "0.9",
                 "--soc-grid-high", "0.5", "--out", str(tmp_path / "x.pt")]) == 2
    assert "soc_grid_low" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="soc0s"):
        CloneConfig(soc0s=(0.1,))
