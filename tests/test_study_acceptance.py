"""scripts/study_acceptance.py: the acceptance figures read from a study's evaluations."""
from __future__ import annotations

import json

import pytest

from helpers.scripts import load_script


def _load():
    return load_script("study_acceptance")


def _entry(cycle, init, seed, pct, soc):
    return {"run": f"none__{init}__s{seed}", "exploration": "none", "init": init,
            "cycle": cycle, "pct_of_dp": pct, "soc_final": soc}


def test_counts_cells_over_seed_means(tmp_path, capsys):
    study = tmp_path / "s"
    (study / "eval").mkdir(parents=True)
    target = [_entry("NEDC", "APS", 0, 96.0, 0.61), _entry("NEDC", "APS", 1, 95.0, 0.60),  # meets
              _entry("NEDC", "OU_AS", 0, 99.0, 0.65),                                       # SoC off
              _entry("NEDC", "TFS", 0, 90.0, 0.60)]
    general = [_entry("X", "APS", 0, 97.5, 0.60), _entry("X", "OU_AS", 0, 90.0, 0.60)]
    yard = {c: {"rule": {"pct_of_dp": 97.0, "soc_final": 0.6},
                "ECMS": {"pct_of_dp": 98.0, "soc_final": 0.6}} for c in ("NEDC", "X")}
    (study / "eval" / "evaluations.json").write_text(json.dumps(
        {"target": target, "general": general, "source": [], "yardsticks": yard}))
    mod = _load()
    assert mod.main([str(study)]) == 0
    rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| NEDC") or
            r.startswith("| X")]
    nedc_tr, nedc_tfs, x_tr = rows
    assert "transferred (2)" in nedc_tr and "| 1/2 | 1/2 |" in nedc_tr   # 95.5 % at 0.605; 99 > 97
    assert "0.605–0.650" in nedc_tr and "TFS (1)" in nedc_tfs and "| 0/1 | 0/1 |" in nedc_tfs
    assert "| 1/2 | 1/2 |" in x_tr and "93.8 (90.0–97.5)" in x_tr


def test_missing_evaluations_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(SystemExit):
        _load().main([str(tmp_path)])
    assert "run the study to its end first" in capsys.readouterr().err
