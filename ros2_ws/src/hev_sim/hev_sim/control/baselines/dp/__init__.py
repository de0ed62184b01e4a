"""Deterministic dynamic programming, the optimum every result is measured against.

* :mod:`~hev_sim.control.baselines.dp.grid` — SoC / power grids, interpolation, terminal cost;
* :mod:`~hev_sim.control.baselines.dp.stages` — stage cost and transition from the simulator;
* :mod:`~hev_sim.control.baselines.dp.solver` — ``DPConfig``, backward/forward passes, ``solve``;
* :mod:`~hev_sim.control.baselines.dp.cache` — ``solve_cached`` (on-disk, atomic).
"""
