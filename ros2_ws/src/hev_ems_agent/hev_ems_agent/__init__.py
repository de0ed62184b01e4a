"""hev_ems_agent: DDPG energy-management agent, noises, transfer and the batched trainer (ROS-free core).

The ROS node lives in :mod:`hev_ems_agent.nodes`.

Importing this package sets ``OMP_WAIT_POLICY=PASSIVE`` unless the caller already chose a policy:
with OpenMP's default (active spin-waiting), torch runs with more than one thread slowed down 8–40×
on a shared 2-core machine (measured with ``scripts/bench_trainer.py``; see docs/algorithm.md). It
only takes effect if torch has not been imported yet. PASSIVE makes each parallel region wake a
sleeping thread, which costs small-network training up to 2× on an idle box; the study therefore
trains with single-threaded worker processes instead (:mod:`hev_ems_agent.parallel`).
"""
import os as _os

_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
