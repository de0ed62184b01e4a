"""hev_ems_agent: DDPG energy-management agent, noises, transfer and the batched trainer (ROS-free core).

The ROS node lives in :mod:`hev_ems_agent.nodes`.
"""
__version__ = "0.1.0"
