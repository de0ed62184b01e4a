"""The reward ceiling (hev_sim.control.baselines.ceiling, ``hev-ems reward-ceiling``): DP on a
reward is that reward's optimum, and the aligned basis's optimum is the fuel optimum."""
from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from hev_sim.control.baselines.ceiling import reward_ceiling
from hev_sim.control.baselines.dp.solver import DPConfig, solve
from hev_sim.cycles.cycle import Cycle
from hev_sim.cycles.library import get_cycle
from hev_sim.envs.reward import RewardConfig, paper_reward
from hev_sim.model.powertrain import Powertrain

SHORT = Cycle("short", 1.0, np.array([0.0, 3.0, 7.0, 10.0, 10.5, 8.0, 4.0]))
"""Six decision steps: pull-away, cruise, braking."""
P_STEP_W = 14e3
"""A 5-command grid (0, 14, 28, 42, 56 kW): 5⁶ = 15 625 sequences to enumerate."""


def _brute_force_best(reward: RewardConfig, soc0: float) -> float:
    """Σ reward of the best command sequence, by enumerating every one through Powertrain.step."""
    pt = Powertrain()
    grid = np.arange(0.0, 56e3 + 1.0, P_STEP_W)
    seqs = np.array(list(itertools.product(grid, repeat=SHORT.n_steps)))
    soc, total = np.full(len(seqs), soc0), np.zeros(len(seqs))
    for k in range(SHORT.n_steps):
        r = pt.step(SHORT.speed_mps[k], SHORT.accel_mps2[k], seqs[:, k], soc, dt_s=1.0)
        total += paper_reward(r.fuel_g, r.power_batt_w, r.soc_next, 1.0, reward,
                              speed_mps=SHORT.speed_mps[k], soc_start=soc)[0]
        soc = np.asarray(r.soc_next)
    return float(total.max())


@pytest.mark.parametrize("basis", ["aligned", "project", "paper_code"])
def test_reward_dp_matches_a_brute_force_search(basis):
    reward = RewardConfig(basis=basis)
    cfg = DPConfig(cost="reward", power_step_w=P_STEP_W, soc_step=2e-5, terminal_tol=0.5,
                   projected_commands=True, charge_neutral_command=False,
                   unmet_penalty_g_per_j=0.0)
    for soc0 in (0.6, 0.52):
        sol = solve(SHORT, Powertrain(), soc0, cfg, reward_config=reward)
        best = _brute_force_best(reward, soc0)
        assert -sol.cost == pytest.approx(best, rel=1e-9, abs=1e-9), (basis, soc0)


GRID = DPConfig(power_step_w=2000.0, soc_step=0.002)
"""A coarse grid for the suite (the published table uses DP's 1 kW / 0.001 default)."""


def test_the_aligned_ceiling_on_nedc_is_the_fuel_optimum(tmp_path):
    nedc = get_cycle("NEDC")
    for free in (False, True):
        row = reward_ceiling(nedc, RewardConfig(), dp_config=GRID, free_end=free,
                             cache_dir=tmp_path)
        assert row.pct_of_dp >= 99.5 and abs(row.soc_final - 0.6) <= 0.02, row
    # the paper text's basis: its optimum burns ≥ 10 % more and cycles more energy through the pack
    proj = reward_ceiling(nedc, RewardConfig(basis="project"), dp_config=GRID, cache_dir=tmp_path)
    assert proj.pct_of_dp < 90.0 and proj.pack_in_mj > 1.5 * proj.dp_pack_in_mj
    assert proj.reward_sum > proj.dp_reward_sum          # it ranks the fuel optimum below its own


def test_the_command_prints_and_writes_the_rows(tmp_path, capsys):
    from hev_ems_agent import cli
    out = tmp_path / "c.json"
    assert cli.main(["reward-ceiling", "--cycles", "ECE15", "--end", "free", "--reward.basis",
                     "project", "--dp-power-step-w", "4000", "--cache-dir", str(tmp_path / "dp"),
                     "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| ECE15 | project | free |" in text and "% of fuel-DP" in text
    rows = json.loads(out.read_text())
    assert len(rows) == 1 and rows[0]["free_end"] is True and 50 < rows[0]["pct_of_dp"] < 100
    with pytest.raises(SystemExit):                       # argparse names the choices
        cli.main(["reward-ceiling", "--reward.basis", "fuel"])
    assert cli.main(["reward-ceiling", "--soc0", "1.5"]) == 2
