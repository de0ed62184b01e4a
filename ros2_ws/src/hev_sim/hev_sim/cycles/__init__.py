"""Driving cycles: the :class:`~hev_sim.cycles.cycle.Cycle` container and its loaders
(:mod:`~hev_sim.cycles.cycle`), the built-in library and named sets (:mod:`~hev_sim.cycles.library`),
and the packaged traces (``data/``)."""
