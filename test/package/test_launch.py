"""launch/mocap.launch.py: every node parameter is a launch argument, and the arguments give the nodes' parameters.

launch and launch_ros are not installed here: which config each node declares is read from the
node modules with ``ast``, and the launch file runs against stand-ins of the few launch classes it
uses, which record what they were given.
"""
from __future__ import annotations

import ast
import dataclasses
import importlib.util
import sys
import types
from pathlib import Path

import pytest

from constrained_mocap_ros.pipeline import PipelineError
from constrained_mocap_ros.pipeline import node_configs
from constrained_mocap_ros.pipeline.launch_arguments import LAUNCH_NODES, launch_arguments, launch_parameters

PKG = 'constrained_mocap_ros'


def _declared_configs(repo_root: Path, executable: str) -> list[str]:
    """Names of the config classes the node module passes to declare_config / declare_parameters."""
    tree = ast.parse((repo_root / PKG / 'nodes' / f'{executable}.py').read_text(encoding='utf-8'))
    names = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in ('declare_config', 'declare_parameters') and len(node.args) == 2
                and isinstance(node.args[1], ast.Name)):
            names.append(node.args[1].id)
    return names


def test_every_parameter_a_node_declares_is_set_by_exactly_one_launch_argument(repo_root: Path) -> None:
    targets = [t for a in launch_arguments() for t in a.targets]
    names = [a.name for a in launch_arguments()]
    assert len(names) == len(set(names))
    for executable, config in LAUNCH_NODES.items():
        declared = _declared_configs(repo_root, executable)
        # The tracker's core parameters (TrackerConfig) come from its parameter files (tracker_params adds one).
        assert set(declared) - {'TrackerConfig'} == {config.__name__}, executable
        params = {f.name for f in dataclasses.fields(getattr(node_configs, config.__name__))}
        mine = [p for node, p in targets if node == executable]
        # bag's targets include the tracker's description_bag: each (node, parameter) is set by one argument.
        assert sorted(mine) == sorted(params), executable
    assert {'flush_period', 'max_ack_timeouts', 'tracker_params'} <= set(names)


def test_the_launch_file_records_and_waits_for_what_run_does() -> None:
    from constrained_mocap_ros.tools.run import DEFAULT_RECORD_TOPICS, TRACKER_OUTPUTS

    params = launch_parameters({'bag': '/data/bag', 'record': '/tmp/out'})
    assert set(params) == {'bag_player', 'tracker', 'recorder'}
    assert params['recorder']['topics'] == list(DEFAULT_RECORD_TOPICS)
    assert params['tracker']['wait_for_outputs'] == list(TRACKER_OUTPUTS)
    assert params['tracker']['description_bag'] == params['bag_player']['bag'] == '/data/bag'
    assert params['tracker']['ack_topic'] == params['bag_player']['ack_topic']
    assert params['tracker']['mode'] == 'replay' and params['tracker']['wait_for_output_subscribers'] == 1
    assert 'flush_period' not in params['recorder']  # not given: the node's default


def test_launch_arguments_are_typed_as_their_parameters_and_checked() -> None:
    params = launch_parameters({'bag': '/b', 'record': '/o', 'flush_period': '1', 'max_ack_timeouts': '5',
                                'bag_player_loop': 'true', 'slop': '0'})
    assert params['recorder']['flush_period'] == 1.0 and isinstance(params['recorder']['flush_period'], float)
    assert params['bag_player']['max_ack_timeouts'] == 5 and params['bag_player']['loop'] is True
    assert params['tracker']['slop'] == 0.0
    live = launch_parameters({'live': 'true', 'cameras': "['a', 'b']", 'sources': "['0', '2']", 'fps': '15'})
    assert set(live) == {'camera_ingest', 'tracker'}
    assert live['camera_ingest']['cameras'] == ['a', 'b'] and live['camera_ingest']['rate'] == 15.0
    assert live['tracker']['mode'] == 'live' and 'description_bag' not in live['tracker']
    with pytest.raises(PipelineError, match='launch argument max_ack_timeouts'):
        launch_parameters({'max_ack_timeouts': 'many'})
    with pytest.raises(PipelineError, match=r"\['flush_periode'\]: unknown"):
        launch_parameters({'flush_periode': '1'})


class _Recorded:
    """Stand-in for a launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


class _Configuration(_Recorded):
    def perform(self, context) -> str:
        return context[self.args[0]]


def _stub_launch(monkeypatch, share: Path) -> None:
    modules = {name: types.ModuleType(name) for name in (
        'launch', 'launch.actions', 'launch.event_handlers', 'launch.events', 'launch.substitutions',
        'launch_ros', 'launch_ros.actions', 'ament_index_python', 'ament_index_python.packages')}
    modules['launch'].LaunchDescription = _Recorded
    for name in ('DeclareLaunchArgument', 'EmitEvent', 'OpaqueFunction', 'RegisterEventHandler'):
        setattr(modules['launch.actions'], name, type(name, (_Recorded,), {}))
    modules['launch.event_handlers'].OnProcessExit = type('OnProcessExit', (_Recorded,), {})
    modules['launch.events'].Shutdown = type('Shutdown', (_Recorded,), {})
    modules['launch.substitutions'].LaunchConfiguration = _Configuration
    modules['launch_ros.actions'].Node = type('Node', (_Recorded,), {})
    modules['ament_index_python.packages'].get_package_share_directory = lambda package: str(share)
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)


def test_the_launch_file_declares_every_argument_and_starts_the_nodes_with_their_parameters(
        repo_root: Path, monkeypatch, tmp_path: Path) -> None:
    _stub_launch(monkeypatch, repo_root)
    spec = importlib.util.spec_from_file_location('mocap_launch', repo_root / 'launch' / 'mocap.launch.py')
    launch_file = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch_file)
    description = launch_file.generate_launch_description()
    *declared, opaque = description.args[0]
    defaults = {d.args[0]: d.kwargs['default_value'] for d in declared}
    assert defaults == {a.name: a.default for a in launch_arguments()}
    context = {**defaults, 'bag': '/data/bag', 'record': str(tmp_path / 'out'), 'flush_period': '0.5',
               'max_ack_timeouts': '7', 'tracker_params': '/my/tracker.yaml'}
    actions = opaque.kwargs['function'](context)
    nodes = {a.kwargs['executable']: a.kwargs for a in actions if type(a).__name__ == 'Node'}
    assert set(nodes) == {'bag_player', 'recorder', 'tracker'}
    assert nodes['recorder']['parameters'][-1]['flush_period'] == 0.5
    assert nodes['bag_player']['parameters'][-1]['max_ack_timeouts'] == 7
    files = nodes['tracker']['parameters'][:-1]
    assert files[-1] == '/my/tracker.yaml' and all(Path(f).is_file() for f in files[:-1])
    # The player's exit shuts the launch down (the recorder flushes on the SIGINT).
    handlers = [a for a in actions if type(a).__name__ == 'RegisterEventHandler']
    assert [h.args[0].kwargs['target_action'].kwargs['executable'] for h in handlers] == ['bag_player']
