"""Launch bag_recorder on a real ROS 2 Jazzy install (these machines have no `launch`).

    ros2 launch hev_msgs_py bag_record.launch.py bag_path:=bags/run1 namespace:=/car2
"""
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    """bag_recorder with config/bag_recorder.yaml, bag_path and namespace overridable."""
    params = Path(get_package_share_directory("hev_msgs_py")) / "config" / "bag_recorder.yaml"
    return LaunchDescription([
        DeclareLaunchArgument("bag_path", description="Bag directory to create"),
        DeclareLaunchArgument("namespace", default_value="", description="Vehicle namespace"),
        Node(package="hev_msgs_py", executable="bag_recorder", name="bag_recorder",
             namespace=LaunchConfiguration("namespace"), output="screen",
             parameters=[str(params), {"bag_path": LaunchConfiguration("bag_path")}]),
    ])
