"""Replay or live pipeline for a real ROS 2 Jazzy install (``ros2 launch constrained_mocap_ros mocap.launch.py``).

The same nodes and parameter files as ``constrained-mocap run``:

    ros2 launch constrained_mocap_ros mocap.launch.py bag:=/path/to/bag record:=/tmp/out
    ros2 launch constrained_mocap_ros mocap.launch.py live:=true sources:="['/dev/video0', '/dev/video2']" \
        cameras:="['cam0', 'cam1']" model:=cyclist rig:=lab4

Replay runs the bag_player with flow control on the tracker's acks (no frame set lost) and
shuts the whole launch down when the player is done; the recorder flushes on the SIGINT
that ``ros2 launch`` sends at shutdown. Export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
and a ROS_DOMAIN_ID first unless you mean to use the network.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition, UnlessCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

PACKAGE = 'constrained_mocap_ros'
ACK_TOPIC = '/mocap/tracker/ack'
# The streaming outputs the tracker waits for (run.TRACKER_OUTPUTS) and, recorded too, the latched
# descriptions (run.DEFAULT_RECORD_TOPICS).
TRACKER_OUTPUTS = ['/joint_states', '/mocap/root_pose', '/mocap/tf', '/mocap/constraint_residuals',
                   '/mocap/diagnostics', '/diagnostics', '/mocap/markers']
RECORD_TOPICS = [*TRACKER_OUTPUTS, '/mocap/model', '/mocap/rig', '/robot_description', '/mocap/tf_static']


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory(PACKAGE)
    tracker_yaml = os.path.join(share, 'config', 'tracker.yaml')
    tracker_node_yaml = os.path.join(share, 'config', 'tracker_node.yaml')
    live = LaunchConfiguration('live')
    record = LaunchConfiguration('record')
    args = [
        DeclareLaunchArgument('bag', default_value='', description='bag to replay'),
        DeclareLaunchArgument('record', default_value='', description='bag directory to record into ("" = none)'),
        DeclareLaunchArgument('live', default_value='false', description='ingest cameras instead of a bag'),
        DeclareLaunchArgument('cameras', default_value="['cam0']", description='live camera names'),
        DeclareLaunchArgument('sources', default_value="['0']", description='live sources, one per camera'),
        DeclareLaunchArgument('camera_info_urls', default_value="['']", description='calibration URLs'),
        DeclareLaunchArgument('fps', default_value='30.0', description='live rate (Hz)'),
        DeclareLaunchArgument('model', default_value='', description='model name or YAML'),
        DeclareLaunchArgument('rig', default_value='', description='rig name or YAML'),
        DeclareLaunchArgument('rate', default_value='1.0', description='replay rate factor'),
        DeclareLaunchArgument('tf_mode', default_value='segments',
                              description='segments: world -> every segment on /tf; root: world -> root only, '
                              'for robot_state_publisher'),
    ]
    replay = UnlessCondition(live)
    tracker = Node(
        package=PACKAGE, executable='tracker', name='tracker', output='screen',
        parameters=[
            tracker_yaml, tracker_node_yaml,
            {
                'model': LaunchConfiguration('model'),
                'rig': LaunchConfiguration('rig'),
                'description_bag': PythonExpression(["'' if '", live, "' == 'true' else '", LaunchConfiguration('bag'), "'"]),
                'mode': PythonExpression(["'live' if '", live, "' == 'true' else 'replay'"]),
                'image_reliability': PythonExpression(["'best_effort' if '", live, "' == 'true' else 'reliable'"]),
                'ack_topic': ACK_TOPIC,
                'wait_for_output_subscribers': PythonExpression(["1 if '", record, "' else 0"]),
                'wait_for_outputs': TRACKER_OUTPUTS,
                'tf_mode': LaunchConfiguration('tf_mode'),
            },
        ],
    )
    player = Node(
        package=PACKAGE, executable='bag_player', name='bag_player', output='screen', condition=replay,
        parameters=[{
            'bag': LaunchConfiguration('bag'), 'rate': LaunchConfiguration('rate'), 'ack_topic': ACK_TOPIC,
            'wait_for_subscribers': 1, 'subscriber_timeout': 60.0, 'ack_timeout': 30.0, 'reliable': True,
        }],
    )
    ingest = Node(
        package=PACKAGE, executable='camera_ingest', name='camera_ingest', output='screen', condition=IfCondition(live),
        parameters=[{
            'cameras': LaunchConfiguration('cameras'), 'sources': LaunchConfiguration('sources'),
            'camera_info_urls': LaunchConfiguration('camera_info_urls'), 'rate': LaunchConfiguration('fps'),
        }],
    )
    recorder = Node(
        package=PACKAGE, executable='recorder', name='recorder', output='screen',
        condition=IfCondition(PythonExpression(["'", record, "' != ''"])),
        parameters=[{'output': record, 'topics': RECORD_TOPICS}],
    )
    # Replay: the player exits once every frame set is acknowledged; then shut down (SIGINT
    # to the tracker and the recorder, which flushes its bag).
    done = RegisterEventHandler(OnProcessExit(target_action=player, on_exit=[EmitEvent(event=Shutdown(reason='bag played'))]))
    return LaunchDescription([*args, recorder, tracker, player, ingest, done])
