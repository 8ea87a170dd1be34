"""launch_ros file of the rollover nodes, for users with a full ROS 2 Jazzy install.

    ros2 launch rollover_ros rollover.launch.py [params:=/path/params.yaml] [gait_servers:=2]
        [sim:=true] [sweep:=true]

The same nodes and parameters as `rollover-launch` (the PyPI set-up's launcher): the YAML has one
section per kind of node (rollover_sim, rollover_gait_server, rollover_sweep, rollover_launch),
see ros2_ws/config/params.yaml. ROS_AUTOMATIC_DISCOVERY_RANGE defaults to LOCALHOST, as in the
launcher; set it (SUBNET, or ROS_STATIC_PEERS) to reach gait servers on other machines.
"""
import os

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

HERE = os.path.dirname(os.path.abspath(__file__))


def _default_params() -> str:
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory("rollover_ros"), "config", "params.yaml")
        if os.path.exists(path):
            return path
    except Exception:  # noqa: BLE001 - not installed: the source tree
        pass
    return os.path.join(HERE, "..", "config", "params.yaml")


def _truthy(text: str) -> bool:
    return text.strip().lower() in ("1", "true", "yes", "on")


def _nodes(context, *args, **kwargs):
    path = LaunchConfiguration("params").perform(context)
    with open(path) as f:
        cfg = yaml.safe_load(f) or {}

    def section(name):
        return dict((cfg.get(name) or {}).get("ros__parameters") or {})

    launch_cfg = section("rollover_launch")
    n_text = LaunchConfiguration("gait_servers").perform(context)
    n = int(n_text) if n_text else int(launch_cfg.get("gait_servers", 2))
    sim = _truthy(LaunchConfiguration("sim").perform(context) or str(launch_cfg.get("sim", True)))
    sweep = _truthy(LaunchConfiguration("sweep").perform(context) or str(launch_cfg.get("sweep", True)))
    nodes = []
    if sim:
        nodes.append(Node(package="rollover_ros", executable="sim_node", name="rollover_sim",
                          parameters=[section("rollover_sim")], output="screen"))
    for i in range(n):
        # the node names itself gait_<i> in /rollover (service /rollover/gait_<i>/find_gait)
        nodes.append(Node(package="rollover_ros", executable="gait_server", arguments=["--index", str(i)],
                          parameters=[section("rollover_gait_server")], output="screen"))
    if sweep:
        nodes.append(Node(package="rollover_ros", executable="sweep_manager",
                          parameters=[section("rollover_sweep")], output="screen"))
    return nodes


def generate_launch_description():
    actions = [
        DeclareLaunchArgument("params", default_value=_default_params(), description="parameters YAML"),
        DeclareLaunchArgument("gait_servers", default_value="", description="number of gait servers (YAML: 2)"),
        DeclareLaunchArgument("sim", default_value="", description="start the simulator (YAML: true)"),
        DeclareLaunchArgument("sweep", default_value="", description="start the sweep manager (YAML: true)"),
    ]
    if "ROS_AUTOMATIC_DISCOVERY_RANGE" not in os.environ:
        actions.append(SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"))
    actions.append(OpaqueFunction(function=_nodes))
    return LaunchDescription(actions)
