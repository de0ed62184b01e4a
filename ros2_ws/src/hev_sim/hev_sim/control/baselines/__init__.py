"""Baseline energy-management strategies and the yardstick every result is measured against.

* :mod:`hev_sim.control.baselines.dp` — deterministic dynamic programming (the optimum), split into
  ``grid`` (SoC / power grids), ``stages`` (stage model from the simulator), ``solver``
  (``DPConfig``, ``solve``, ``DPSolution``, ``DPReplayPolicy``) and ``cache`` (``solve_cached``);
* :mod:`hev_sim.control.baselines.ecms` — adaptive ECMS (``EcmsPolicy``, ``EcmsConfig``);
* :mod:`hev_sim.control.baselines.rule` — thermostat / power follower (``RuleBasedPolicy``,
  ``RuleConfig``);
* :mod:`hev_sim.control.baselines.report` and :mod:`hev_sim.control.baselines.cli` — the
  ``hev-baselines`` table and figures.

All of them are :class:`hev_sim.control.policy.Policy` implementations scored by
:func:`hev_sim.control.evaluate.evaluate`; none imports rclpy.
"""
