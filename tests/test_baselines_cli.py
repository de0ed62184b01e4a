"""hev-baselines end to end on a short cycle with a coarse grid: table, CSV, figure, config."""
from __future__ import annotations

import csv

import pytest

from helpers.limits import DP_GRID_GAP_PCT
from hev_sim.control.baselines import cli


@pytest.mark.slow
def test_cli_writes_table_csv_png_and_config_and_dp_wins(tmp_path, capsys):
    out, cache = tmp_path / "out", tmp_path / "cache"
    argv = ["--cycles", "ECE15", "--out-dir", str(out), "--cache-dir", str(cache),
            "--dp.soc-step", "0.001", "--dp.power-step-w", "4000", "--dp.terminal-tol", "0.01",
            "--ecms.power-step-w", "4000"]  # same power grid, so DP must win (up to its grid)
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "| ECE15 | DP |" in printed and "| ECE15 | ECMS |" in printed
    rows = list(csv.DictReader((out / "baselines.csv").open()))
    assert [r["policy"] for r in rows] == ["DP", "ECMS", "rule"]
    assert float(rows[0]["economy_pct_of_dp"]) == pytest.approx(100.0)
    for r in rows[1:]:
        assert float(r["l_per_100km_corrected"]) > 0
        assert 50.0 < float(r["economy_pct_of_dp"]) <= 100.0 + DP_GRID_GAP_PCT, r
        assert 50.0 < float(r["economy_pct_of_dp_same_soc"]) <= 100.0 + DP_GRID_GAP_PCT, r
    assert float(rows[0]["economy_pct_of_dp_same_soc"]) == pytest.approx(100.0)
    assert (out / "ECE15.png").stat().st_size > 10_000
    assert "soc_step: 0.001" in (out / "baselines_config.yaml").read_text()
    assert "DP solve time" in (out / "baselines.md").read_text()
    assert len(list(cache.glob("*.json"))) == 3      # DP at SoC_0 and at ECMS/rule final SoC


def test_cli_rejects_bad_config_with_the_field_name(tmp_path, capsys):
    assert cli.main(["--soc0", "1.5", "--out-dir", str(tmp_path)]) == 2
    assert "soc0" in capsys.readouterr().err


def test_help_shows_percent_signs(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--help"])
    assert exit_.value.code == 0
    assert "% column" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("cycles, says", [("NOPE", "unknown cycle 'NOPE'; known cycles"),
                                          ("x.csv", "cycle file x.csv does not exist"),
                                          ("NEDC,,UDDS", "empty entry (item 2)"),
                                          ("NEDC,", "empty entry (item 2)")])
def test_unknown_cycles_are_a_clear_error_before_any_work(tmp_path, capsys, cycles, says):
    assert cli.main(["--cycles", cycles, "--out-dir", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "hev-baselines: error:" in err and "Traceback" not in err
    assert says in err, err
    assert not (tmp_path / "out").exists()                  # refused before the first solve


@pytest.mark.parametrize("content, says", [(b"a,b\nfoo,bar\n", "'foo' is not a number"),
                                           (b"\x00" * 300, "is binary"),
                                           (b"", "x.csv")])
def test_a_bad_cycle_file_is_a_clear_error_naming_it(tmp_path, capsys, content, says):
    bad = tmp_path / "x.csv"
    bad.write_bytes(content)
    assert cli.main(["--cycles", f"NEDC,{bad}", "--out-dir", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hev-baselines: error:") and str(bad) in err and says in err, err
    assert not (tmp_path / "out").exists()
