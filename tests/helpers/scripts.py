"""Load a file of scripts/ as a module (the scripts are not a package)."""
from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"
"""The repository's scripts/ folder."""


def load_script(name: str) -> ModuleType:
    """``scripts/<name>.py`` imported under ``name`` (its ``main`` guard does not run)."""
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
