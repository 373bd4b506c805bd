"""Replay or live pipeline for a real ROS 2 Jazzy install (``ros2 launch constrained_mocap_ros mocap.launch.py``).

The same nodes and parameter files as ``constrained-mocap run``:

    ros2 launch constrained_mocap_ros mocap.launch.py bag:=/path/to/bag record:=/tmp/out
    ros2 launch constrained_mocap_ros mocap.launch.py live:=true sources:="['/dev/video0', '/dev/video2']" \
        cameras:="['cam0', 'cam1']" model:=cyclist rig:=lab4

Every node parameter is an argument (pipeline/launch_arguments.py: its own name where one node
has it, e.g. ``flush_period:=0.5`` for the recorder, ``max_ack_timeouts:=5`` for the player, else
``<node>_<parameter>``; ``tracker_params:=FILE`` adds a tracker parameter file); ``ros2 launch
constrained_mocap_ros mocap.launch.py --show-args`` lists them.

Replay runs the bag_player with flow control on the tracker's acks (no frame set lost) and
shuts the whole launch down when the player is done; the recorder flushes on the SIGINT
that ``ros2 launch`` sends at shutdown. Export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
and a ROS_DOMAIN_ID first unless you mean to use the network.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from constrained_mocap_ros.pipeline.launch_arguments import launch_arguments, launch_parameters

PACKAGE = 'constrained_mocap_ros'


def _nodes(context, *_args, **_kwargs) -> list:
    """The nodes with the parameters the arguments give (evaluated at launch time)."""
    values = {a.name: LaunchConfiguration(a.name).perform(context) for a in launch_arguments()}
    params = launch_parameters(values)
    share = get_package_share_directory(PACKAGE)
    files = [os.path.join(share, 'config', 'tracker.yaml'), os.path.join(share, 'config', 'tracker_node.yaml')]
    if values['tracker_params']:
        files.append(values['tracker_params'])
    actions = []
    for executable, parameters in params.items():
        node = Node(package=PACKAGE, executable=executable, name=executable, output='screen',
                    parameters=[*files, parameters] if executable == 'tracker' else [parameters])
        actions.append(node)
        if executable == 'bag_player':
            # Replay: the player exits once every frame set is acknowledged; then shut down (SIGINT
            # to the tracker and the recorder, which flushes its bag).
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=node, on_exit=[EmitEvent(event=Shutdown(reason='bag played'))])))
    return actions


def generate_launch_description() -> LaunchDescription:
    args = [DeclareLaunchArgument(a.name, default_value=a.default, description=a.description)
            for a in launch_arguments()]
    return LaunchDescription([*args, OpaqueFunction(function=_nodes)])
