"""The graph tests' helpers (``helpers.graph``) themselves: seeded checkpoints, the actor's command."""
from __future__ import annotations

import numpy as np
import pytest

from helpers.graph import actor_command_w, write_checkpoint


def test_checkpoints_differ_by_seed(tmp_path):
    a = write_checkpoint(tmp_path / "a.pt", seed=1)
    b = write_checkpoint(tmp_path / "b.pt", seed=2)
    ca, cb = (actor_command_w(p, 0.6, 10.0, 0.5) for p in (a, b))
    assert 0.0 <= ca <= 56e3 and 0.0 <= cb <= 56e3
    assert ca != pytest.approx(cb, rel=1e-3)
    assert actor_command_w(a, 0.6, 10.0, 0.5) == ca          # deterministic
    assert np.isfinite(ca)
