"""Baseline energy-management strategies and the yardstick every result is measured against.

* :mod:`hev_sim.baselines.dp` — deterministic dynamic programming (the optimum; ``solve``,
  ``solve_cached``, ``DPSolution``, ``DPReplayPolicy``), with its stage model in
  :mod:`hev_sim.baselines.dp_stages`;
* :mod:`hev_sim.baselines.ecms` — adaptive ECMS (``EcmsPolicy``, ``EcmsConfig``);
* :mod:`hev_sim.baselines.rule` — thermostat / power follower (``RuleBasedPolicy``, ``RuleConfig``);
* :mod:`hev_sim.baselines.report` and :mod:`hev_sim.baselines.cli` — the ``hev-baselines`` table
  and figures.

All of them are :class:`hev_sim.policy.Policy` implementations scored by
:func:`hev_sim.evaluate.evaluate`; none imports rclpy.
"""
