"""Launch the whole graph on a real ROS 2 install: ``ros2 launch hev_ems_agent graph.launch.py``.

cycle_player + vehicle_sim (hev_sim's ``sim.launch.py``) + ems_agent, optionally a bag recorder.
Arguments: ``cycle``, ``loops``, ``mode`` (lockstep | realtime), ``rate``, ``agent_mode``
(infer | train), ``policy_path``, ``transfer_mode``, ``namespace``, ``record`` (true | false),
``bag`` (output folder). Without ``launch`` (these PyPI machines) use ``scripts/launch_graph.py``.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.conditions import IfCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    """Sim side, agent and (optionally) the recorder, all in one namespace."""
    sim_share = get_package_share_directory("hev_sim")
    agent_share = get_package_share_directory("hev_ems_agent")
    args = {"cycle": "NEDC", "loops": "1", "mode": "lockstep", "rate": "1.0",
            "agent_mode": "infer", "policy_path": "", "transfer_mode": "full",
            "namespace": "", "record": "false", "bag": "hev_run"}
    decls = [DeclareLaunchArgument(k, default_value=v) for k, v in args.items()]
    ns = LaunchConfiguration("namespace")
    sim = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(os.path.join(sim_share, "launch", "sim.launch.py")),
        launch_arguments={k: LaunchConfiguration(k) for k in
                          ("cycle", "loops", "mode", "rate", "namespace")}.items())
    agent = Node(package="hev_ems_agent", executable="ems_agent", namespace=ns, output="screen",
                 parameters=[os.path.join(agent_share, "config", "ems_agent.yaml"),
                             {"mode": LaunchConfiguration("agent_mode"),
                              "policy_path": LaunchConfiguration("policy_path"),
                              "transfer_mode": LaunchConfiguration("transfer_mode")}])
    recorder = Node(package="hev_msgs_py", executable="bag_recorder", namespace=ns,
                    output="screen", condition=IfCondition(LaunchConfiguration("record")),
                    parameters=[{"bag_path": LaunchConfiguration("bag")}])
    return LaunchDescription([*decls, recorder, agent, sim])
