"""The comparative study: the paper's experiment as one command, ``hev-ems study``.

Pipeline (``runner.py``): source phase (the noise grid, one batched trainer run) → source
selection (``selection.py``, a documented stability criterion) → target phase (5 explorations ×
5 initialisations × seeds, one batched run) → evaluation against the DP optimum → tables
(``tables.py``), figures (``figures.py``), MCAP bags (``bags.py``) and REPORT.md
(``report.py``). Protocol and profiles: ``config.py``. No rclpy is imported by any of it.
"""
from .config import EXPLORATIONS, INITIALISATIONS, StudyConfig, profile

__all__ = ["StudyConfig", "profile", "EXPLORATIONS", "INITIALISATIONS"]
