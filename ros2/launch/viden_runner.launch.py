"""Launches the viden runner node (``viden.deploy.ros2``) with a parameters file.

    ros2 launch viden_ros viden_runner.launch.py artifact:=<exported folder> [robot:=go2] [params_file:=<yaml>]
        [use_sim_time:=true]

``params_file`` defaults to the package's ``config/viden_runner.yaml`` (the node's defaults); ``artifact`` and
``robot``, when given, override what the file says. ``use_sim_time:=true`` runs the node on ``/clock`` (a bag
played with ``ros2 bag play --clock``: the runner refuses frames whose stamps are far from its clock).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = "viden_ros"
OVERRIDES = ("artifact", "robot")  # launch arguments that override the parameters file where they are given


def _node(context):
    given = {name: LaunchConfiguration(name).perform(context) for name in OVERRIDES}
    sim_time = LaunchConfiguration("use_sim_time").perform(context).lower() in ("true", "1")
    return [
        Node(
            package=PACKAGE,
            executable="viden_runner",
            name="viden_policy",
            output="screen",
            parameters=[
                LaunchConfiguration("params_file"),
                {k: v for k, v in given.items() if v},
                {"use_sim_time": sim_time},  # rclpy's own parameter: the node's clock is /clock
            ],
        )
    ]


def generate_launch_description() -> LaunchDescription:
    params = PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "viden_runner.yaml"])
    return LaunchDescription(
        [
            DeclareLaunchArgument("params_file", default_value=params, description="the node's parameters file"),
            DeclareLaunchArgument("artifact", default_value="", description="exported folder (deploy.py out=)"),
            DeclareLaunchArgument("robot", default_value="", description="conf/robot/<name>.yaml, e.g. go2"),
            DeclareLaunchArgument("use_sim_time", default_value="false", description="true: the clock is /clock"),
            OpaqueFunction(function=_node),
        ]
    )
