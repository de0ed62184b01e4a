"""scripts/publish_study.py: copies only the readable artefacts, with provenance, atomically."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "publish_study.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=60)


def _fake_study(root: Path) -> Path:
    study = root / "runs" / "demo"
    for rel, text in {"REPORT.md": "# report\n![f](figures/f.png)\n", "config.yaml": "name: demo\n",
                      "tables/t.md": "|a|\n", "tables/t.csv": "a\n1\n", "figures/f.png": "png",
                      "source/run/checkpoints/latest.pt": "ckpt", "bags/b/b.mcap": "bag",
                      "target/run/resume/state.pt": "state"}.items():
        (study / rel).parent.mkdir(parents=True, exist_ok=True)
        (study / rel).write_text(text)
    (study / "wall_time.json").write_text(json.dumps({"invocations_s": [3600.0, 1800.0]}))
    return study


def test_publishes_report_tables_figures_and_provenance_only(tmp_path):
    study = _fake_study(tmp_path)
    out = tmp_path / "docs" / "results" / "demo-2026"
    res = _run(str(study), "--out", str(out), "--command", "hev-ems study --profile converged",
               "--command", "hev-ems study --profile converged --extra-cycles X", "--commit", "abc1234")
    assert res.returncode == 0, res.stderr
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert files == ["README.md", "REPORT.md", "config.yaml", "figures/f.png", "tables/t.csv",
                     "tables/t.md", "wall_time.json"]
    readme = (out / "README.md").read_text()
    assert "abc1234" in readme and "--extra-cycles X" in readme and "logical cores" in readme
    assert "1.50 h over 2 invocation(s)" in readme
    assert (out / "REPORT.md").read_text() == (study / "REPORT.md").read_text()


def test_refuses_unfinished_study_and_existing_output_without_force(tmp_path):
    study = _fake_study(tmp_path)
    out = tmp_path / "pub"
    (study / "REPORT.md").unlink()
    res = _run(str(study), "--out", str(out), "--command", "c", "--commit", "x")
    assert res.returncode != 0 and "no REPORT.md" in res.stderr and not out.exists()
    (study / "REPORT.md").write_text("# r\n")
    assert _run(str(study), "--out", str(out), "--command", "c", "--commit", "x").returncode == 0
    again = _run(str(study), "--out", str(out), "--command", "c", "--commit", "y")
    assert again.returncode != 0 and "--force" in again.stderr
    assert "`x`" in (out / "README.md").read_text()
    forced = _run(str(study), "--out", str(out), "--command", "c", "--commit", "y", "--force")
    assert forced.returncode == 0 and "`y`" in (out / "README.md").read_text()
