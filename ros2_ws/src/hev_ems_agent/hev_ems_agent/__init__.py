"""hev_ems_agent: DDPG energy-management agent, noises, transfer and the batched trainer (ROS-free core).

The ROS node lives in :mod:`hev_ems_agent.nodes`. Importing this package changes no process
state; entry points call :func:`hev_ems_agent.runtime.configure_runtime` (OpenMP wait policy,
torch threads and denormal flushing, headless matplotlib).
"""
__version__ = "0.1.0"
