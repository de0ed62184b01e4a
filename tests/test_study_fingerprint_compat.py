"""A study folder begun before the aligned reward, the action mapping and the fine-tuning terms
existed still resumes: its phases' fingerprints are unchanged (values computed on 70d6d6a)."""
import pytest

from hev_ems_agent.config import AgentSpec
from hev_ems_agent.study.config import profile
from hev_ems_agent.study.phases import fingerprint
from hev_ems_agent.study.runner import trainer_configs

SRC, TGT = AgentSpec("a", seed=1), AgentSpec("b", seed=2, init_checkpoint="/x/src/a/checkpoints/latest.pt")


@pytest.mark.parametrize("prof, changes, src_fp, tgt_fp", [
    ("tiny", {}, "f385e323e4cd63ff1e03", "63e6310879b957859c00"),
    ("tiny", {"reward_basis": "paper_code"}, "8b364a88b3ef5cc06235", "94773ec4781fdbd43577"),
    ("converged", {}, "bdeda856a382d513e431", "0bf746601c43597df02d"),
    ("converged", {"target_soc_reserve_share": 0.5}, "bdeda856a382d513e431",
     "72936691db0d82061c19"),
    ("quick", {}, "71c354a600e919568566", "f4993f80d2e31230bb4c"),
])
def test_old_phases_keep_their_fingerprint(prof, changes, src_fp, tgt_fp):
    src, tgt = trainer_configs(profile(prof, **changes))
    assert (fingerprint(src, [SRC]), fingerprint(tgt, [TGT])) == (src_fp, tgt_fp)


def test_the_new_defaults_are_part_of_the_fingerprint():
    src, _ = trainer_configs(profile("tiny"))
    aligned, _ = trainer_configs(profile("tiny", reward_basis="aligned", action_kind="engine_off"))
    assert fingerprint(aligned, [SRC]) != fingerprint(src, [SRC])
