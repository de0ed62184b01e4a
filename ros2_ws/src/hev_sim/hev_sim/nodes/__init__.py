"""The ROS side of hev_sim: the rclpy-free node core (:mod:`~hev_sim.nodes.core`) and reference
loading (:mod:`~hev_sim.nodes.reference`), and the ``cycle_player`` / ``vehicle_sim`` rclpy nodes
with the hev half of their runtime (:mod:`~hev_sim.nodes.graph_runtime`; the generic half is
:mod:`hev_msgs_py.nodes.runtime`)."""
