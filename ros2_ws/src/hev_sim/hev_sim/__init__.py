"""hev_sim: the Toyota Prius power-split model, driving cycles and baselines (ROS-free core).

Core modules never import rclpy; the ROS nodes live in :mod:`hev_sim.nodes`.
"""
__version__ = "0.1.0"
