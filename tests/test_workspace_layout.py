"""colcon builds the three ament_python packages into the layout ``ros2 run`` expects."""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "ros2_ws" / "src"
PACKAGES = ("hev_msgs_py", "hev_sim", "hev_ems_agent")
COLCON_TIMEOUT_S = 240


def console_scripts(setup_py: Path) -> list[str]:
    """Executable names declared in a setup.py's ``entry_points["console_scripts"]``."""
    tree = ast.parse(setup_py.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            entry_points = ast.literal_eval(node.value)
            return [spec.split("=")[0].strip() for spec in entry_points.get("console_scripts", [])]
    return []


def test_every_package_declares_the_ament_python_pieces():
    for pkg in PACKAGES:
        root = SRC / pkg
        assert (root / "resource" / pkg).is_file(), f"{pkg}: resource marker missing"
        xml = (root / "package.xml").read_text()
        assert 'format="3"' in xml and "<build_type>ament_python</build_type>" in xml, pkg
        cfg = (root / "setup.cfg").read_text()
        assert f"script_dir=$base/lib/{pkg}" in cfg and f"install_scripts=$base/lib/{pkg}" in cfg, pkg
        assert console_scripts(root / "setup.py"), f"{pkg}: no console scripts"


@pytest.mark.slow
def test_colcon_build_installs_executables_and_index(tmp_path):
    colcon = Path(sys.executable).with_name("colcon")
    assert colcon.is_file(), f"colcon not found next to {sys.executable}; pip install colcon-common-extensions"
    src = tmp_path / "src"
    shutil.copytree(SRC, src, ignore=shutil.ignore_patterns("*.egg-info", "__pycache__", "build",
                                                              "install", "log"))
    env = {**os.environ, "PATH": f"{colcon.parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    proc = subprocess.run(
        [str(colcon), "--log-base", str(tmp_path / "log"), "build", "--base-paths", str(src),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=COLCON_TIMEOUT_S)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    install = tmp_path / "install"
    for pkg in PACKAGES:
        for exe in console_scripts(SRC / pkg / "setup.py"):
            path = install / pkg / "lib" / pkg / exe
            assert path.is_file() and os.access(path, os.X_OK), f"missing executable {path}"
        assert (install / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file()
        assert (install / pkg / "share" / pkg / "package.xml").is_file()
    # The installed hev_sim carries its cycle data and loads from the install tree.
    site = next((install / "hev_sim" / "lib").glob("python3*/site-packages"))
    assert (site / "hev_sim" / "cycles" / "data" / "udds.csv").is_file()
    code = ("import hev_sim; print(hev_sim.__file__); "
            "print(hev_sim.get_cycle('FTP75').n_steps)")
    out = subprocess.run([sys.executable, "-c", code], env={**env, "PYTHONPATH": str(site)},
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    file_line, steps_line = out.stdout.split()[-2:]
    assert file_line.startswith(str(site)) and steps_line == "1874"
