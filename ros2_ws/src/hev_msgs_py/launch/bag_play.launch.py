"""Launch bag_player on a real ROS 2 Jazzy install (these machines have no `launch`).

    ros2 launch hev_msgs_py bag_play.launch.py bag_path:=bags/run1 rate:=2.0 namespace:=/car2
"""
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    """bag_player with config/bag_player.yaml, bag_path, rate and namespace overridable."""
    params = Path(get_package_share_directory("hev_msgs_py")) / "config" / "bag_player.yaml"
    return LaunchDescription([
        DeclareLaunchArgument("bag_path", description="Bag to play"),
        DeclareLaunchArgument("rate", default_value="1.0", description="Speed factor"),
        DeclareLaunchArgument("namespace", default_value="", description="Vehicle namespace"),
        Node(package="hev_msgs_py", executable="bag_player", name="bag_player",
             namespace=LaunchConfiguration("namespace"), output="screen",
             parameters=[str(params), {
                 "bag_path": LaunchConfiguration("bag_path"),
                 "rate": ParameterValue(LaunchConfiguration("rate"), value_type=float)}]),
    ])
