"""Control: the one :class:`~hev_sim.control.policy.Policy` interface, :func:`~hev_sim.control.evaluate.evaluate`
over whole cycles, and the baselines (:mod:`hev_sim.control.baselines`: DP, ECMS, rule)."""
