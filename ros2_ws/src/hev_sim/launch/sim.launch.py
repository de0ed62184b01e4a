"""Launch the cycle player and the vehicle sim (real ROS 2 installs; ``ros2 launch hev_sim sim.launch.py``).

Arguments: ``cycle`` (name, CSV or MCAP bag), ``loops``, ``mode`` (lockstep | realtime), ``rate``,
``namespace``. Parameters default to ``config/*.yaml`` of this package. On machines without
``launch`` use ``scripts/launch_graph.py`` instead (same nodes, same parameters).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    """The two hev_sim nodes in one namespace."""
    share = get_package_share_directory("hev_sim")
    args = {"cycle": "NEDC", "loops": "1", "mode": "lockstep", "rate": "1.0", "namespace": ""}
    decls = [DeclareLaunchArgument(k, default_value=v) for k, v in args.items()]
    ns, mode = LaunchConfiguration("namespace"), LaunchConfiguration("mode")
    player = Node(package="hev_sim", executable="cycle_player", namespace=ns, output="screen",
                  parameters=[os.path.join(share, "config", "cycle_player.yaml"),
                              {"cycle": LaunchConfiguration("cycle"), "mode": mode,
                               "loops": LaunchConfiguration("loops"),
                               "rate": LaunchConfiguration("rate")}])
    sim = Node(package="hev_sim", executable="vehicle_sim", namespace=ns, output="screen",
               parameters=[os.path.join(share, "config", "vehicle_sim.yaml"),
                           {"mode": mode, "rate": LaunchConfiguration("rate")}])
    return LaunchDescription([*decls, sim, player])
