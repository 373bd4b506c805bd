"""The arguments of ``launch/mocap.launch.py`` and the node parameters they give (no launch, no rclpy).

Every parameter of the four nodes (:data:`LAUNCH_NODES`, their config dataclasses) can be set from
``ros2 launch constrained_mocap_ros mocap.launch.py NAME:=VALUE``:

* the pipeline's own arguments (:data:`SHARED_ARGUMENTS`): ``bag`` (the player's bag and, in
  replay, the tracker's ``description_bag``), ``record`` (the recorder's ``output``; "" = no
  recorder), ``ack_topic`` (player and tracker), ``cameras``/``sources``/``camera_info_urls``/``fps``
  (camera_ingest), ``rate`` (the player), ``model``/``rig``/``tf_mode`` (the tracker), and ``live``
  (camera_ingest instead of the player; it also picks the tracker's ``mode`` and ``image_reliability``);
* one argument per other parameter: its own name where only one node has it (``flush_period``,
  ``max_ack_timeouts``, ``slop``, ...), else ``<node>_<parameter>`` (``bag_player_loop``,
  ``camera_ingest_loop``, ``recorder_topics``, ``tracker_cameras``, ...);
* ``tracker_params``: a further parameter file for the tracker (its core parameters, config/tracker.yaml's
  keys), read after config/tracker.yaml and config/tracker_node.yaml.

An argument left at "" keeps what the launch file sets for that parameter (:func:`launch_parameters`:
the flow control between player and tracker, the recorded topics) or else the node's default.
Values are YAML, typed as the parameter (``flush_period:=1`` is a double), as ``run --set``.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, NamedTuple

from .errors import PipelineError
from .node_configs import BagPlayerConfig, CameraIngestConfig, RecorderConfig, TrackerNodeConfig
from .parameters import field_docs, parameter_specs, parse_overrides, typed_overrides
from constrained_mocap_ros.bag.topics import DEFAULT_RECORD_TOPICS, TRACKER_OUTPUTS

__all__ = ['LAUNCH_NODES', 'SHARED_ARGUMENTS', 'LaunchArgument', 'launch_arguments', 'launch_parameters']

#: Executable name -> its parameters' config dataclass.
LAUNCH_NODES: dict[str, type] = {
    'bag_player': BagPlayerConfig,
    'recorder': RecorderConfig,
    'camera_ingest': CameraIngestConfig,
    'tracker': TrackerNodeConfig,
}
ACK_TOPIC = '/mocap/tracker/ack'


class LaunchArgument(NamedTuple):
    """One launch argument.

    Attributes:
        name: the argument's name.
        default: its default (a string, as launch arguments are).
        description: what it sets.
        targets: ``(node, parameter)`` pairs it sets (none for ``live`` and ``tracker_params``).
    """

    name: str
    default: str
    description: str
    targets: tuple[tuple[str, str], ...]


#: Arguments of the pipeline: name -> (default, description, (node, parameter) pairs).
SHARED_ARGUMENTS: dict[str, tuple[str, str, tuple[tuple[str, str], ...]]] = {
    'live': ('false', 'ingest cameras (camera_ingest) instead of replaying a bag (bag_player)', ()),
    'bag': ('', 'bag to replay (also the tracker\'s description_bag in replay)',
            (('bag_player', 'bag'), ('tracker', 'description_bag'))),
    'record': ('', 'bag directory to record into ("" = no recorder)', (('recorder', 'output'),)),
    'ack_topic': (ACK_TOPIC, 'flow-control acks of the tracker, waited for by the player',
                  (('bag_player', 'ack_topic'), ('tracker', 'ack_topic'))),
    'cameras': ("['cam0']", 'live camera names', (('camera_ingest', 'cameras'),)),
    'sources': ("['0']", 'live sources, one per camera', (('camera_ingest', 'sources'),)),
    'camera_info_urls': ("['']", 'calibration URLs, one per camera', (('camera_ingest', 'camera_info_urls'),)),
    'fps': ('30.0', 'live rate (Hz)', (('camera_ingest', 'rate'),)),
    'rate': ('1.0', 'replay rate factor', (('bag_player', 'rate'),)),
    'model': ('', 'model name or YAML', (('tracker', 'model'),)),
    'rig': ('', 'rig name or YAML', (('tracker', 'rig'),)),
    'tf_mode': ('segments', 'segments: world -> every segment on /tf; root: world -> root only, for '
                'robot_state_publisher', (('tracker', 'tf_mode'),)),
    'tracker_params': ('', 'a further tracker parameter file (core parameters), read last', ()),
}


def launch_arguments() -> list[LaunchArgument]:
    """Every argument of the launch file (see the module docstring), the pipeline's first."""
    out = [LaunchArgument(name, default, text, targets) for name, (default, text, targets) in SHARED_ARGUMENTS.items()]
    covered = {target for _, _, targets in SHARED_ARGUMENTS.values() for target in targets}
    fields = {node: [f.name for f in dataclasses.fields(cfg)] for node, cfg in LAUNCH_NODES.items()}
    for node, names in fields.items():
        docs = field_docs(LAUNCH_NODES[node])
        for param in names:
            if (node, param) in covered:
                continue
            shared = sum(param in other for other in fields.values()) > 1 or param in SHARED_ARGUMENTS
            name = f'{node}_{param}' if shared else param
            text = f'{node} parameter {param}: {docs.get(param, "")}'.strip()
            out.append(LaunchArgument(name, '', f'{text} ("" = the launch file\'s or node default)', ((node, param),)))
    return out


def _is_true(text: str) -> bool:
    return str(text).strip().lower() in ('true', '1', 'yes', 'on')


def launch_parameters(values: Mapping[str, str]) -> dict[str, dict[str, Any]]:
    """The parameters of each node the launch starts, from the launch arguments' values.

    Args:
        values: argument name -> its string value (the launch configurations); missing ones
            take their defaults.

    Returns:
        node -> parameter -> typed value, for the nodes that run: ``tracker`` always,
        ``bag_player`` in replay, ``camera_ingest`` live, ``recorder`` with ``record``.

    Raises:
        PipelineError: an unknown argument, or a value that is not YAML or not of its parameter's type,
            naming the argument.
    """
    arguments = {a.name: a for a in launch_arguments()}
    unknown = sorted(set(values) - set(arguments))
    if unknown:
        msg = f'launch arguments {unknown}: unknown; known: {", ".join(sorted(arguments))}'
        raise PipelineError(msg)
    text = {name: str(values.get(name, a.default)) for name, a in arguments.items()}
    live, record = _is_true(text['live']), text['record']
    params: dict[str, dict[str, Any]] = {
        'tracker': {
            'mode': 'live' if live else 'replay',
            'image_reliability': 'best_effort' if live else 'reliable',
            'wait_for_output_subscribers': 1 if record else 0,
            'wait_for_outputs': list(TRACKER_OUTPUTS),
        },
        'bag_player': {'wait_for_subscribers': 1, 'subscriber_timeout': 60.0, 'ack_timeout': 30.0, 'reliable': True},
        'camera_ingest': {},
        'recorder': {'topics': list(DEFAULT_RECORD_TOPICS)},
    }
    for name, argument in arguments.items():
        if not argument.targets:
            continue
        value = text[name]
        for node, param in argument.targets:
            if (node, param) == ('tracker', 'description_bag') and live:
                continue  # live: model and rig come from their parameters or topics
            if value == '':
                continue  # not given: the launch file's value above, or the node's default
            specs = parameter_specs(LAUNCH_NODES[node])
            raw = parse_overrides([f'{param}={value}'], flag=f'launch argument {name}')
            params[node].update(typed_overrides(raw, specs, flag=f'launch argument {name}'))
    running = {'tracker'} | ({'camera_ingest'} if live else {'bag_player'}) | ({'recorder'} if record else set())
    return {node: params[node] for node in LAUNCH_NODES if node in running}
