"""The ``constrained-mocap`` command: --help, --version, dispatch, errors."""

from __future__ import annotations

import argparse
import importlib
import json
from pathlib import Path

import pytest

import constrained_mocap_ros
from constrained_mocap_ros import cli
from constrained_mocap_ros.errors import MocapError


def _subparsers(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def test_help_lists_every_command_without_importing_rclpy(run_python) -> None:
    code = (
        'import sys\n'
        'from constrained_mocap_ros.cli import main\n'
        'try:\n'
        "    main(['--help'])\n"
        'except SystemExit as exit_:\n'
        "    print('exit', exit_.code)\n"
        "print('rclpy imported:', 'rclpy' in sys.modules)\n"
    )
    out = run_python(['-c', code]).stdout
    assert out.startswith('usage: constrained-mocap')
    assert 'exit 0' in out
    assert 'rclpy imported: False' in out
    for verb in _subparsers(cli.build_parser()).choices:
        assert f'    {verb}' in out, verb


def test_version_matches_the_package(run_python) -> None:
    out = run_python(['-m', 'constrained_mocap_ros', '--version']).stdout
    assert out.strip() == f'constrained-mocap {constrained_mocap_ros.__version__}'


def test_no_command_prints_help_and_exits_2(run_python) -> None:
    completed = run_python(['-m', 'constrained_mocap_ros'], check=False)
    assert completed.returncode == 2
    assert 'usage: constrained-mocap' in completed.stderr


def test_every_command_module_follows_the_contract() -> None:
    assert cli.COMMANDS, 'at least one subcommand'
    assert len(set(cli.COMMANDS)) == len(cli.COMMANDS)
    for name in cli.COMMANDS:
        module = importlib.import_module(f'constrained_mocap_ros.tools.{name}')
        assert callable(module.add_parser), name
        assert callable(module.run), name
    for verb, subparser in _subparsers(cli.build_parser()).choices.items():
        assert callable(subparser.get_default('_run')), verb


def test_mocap_error_becomes_message_and_status_1(monkeypatch, capsys) -> None:
    def failing_run(args: argparse.Namespace) -> int:
        msg = 'models/x.yaml: field "mass" = -1 must be > 0'
        raise MocapError(msg)

    from constrained_mocap_ros.tools import info

    monkeypatch.setattr(info, 'run', failing_run)
    assert cli.main(['info']) == 1
    assert capsys.readouterr().err == (
        'constrained-mocap info: error: models/x.yaml: field "mass" = -1 must be > 0\n'
    )


def test_info_reports_the_source_tree_and_ros_settings(run_python, ros_env, repo_root) -> None:
    facts = json.loads(run_python(['-m', 'constrained_mocap_ros', 'info', '--json']).stdout)
    assert facts['version'] == constrained_mocap_ros.__version__
    assert Path(facts['share_dir']) == repo_root
    assert Path(facts['package_dir']) == repo_root / 'constrained_mocap_ros'
    expected_models = sorted(p.stem for p in (repo_root / 'config' / 'models').glob('*.yaml'))
    assert facts['models'] == expected_models
    assert facts['rclpy_available'] is True
    assert facts['ros_domain_id'] == ros_env['ROS_DOMAIN_ID']
    assert facts['loopback_only'] is True


def test_info_text_warns_when_discovery_is_not_localhost(run_python, ros_env) -> None:
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
    completed = run_python(['-m', 'constrained_mocap_ros', 'info'], env=env)
    assert 'loopback_only' in completed.stdout
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE is not LOCALHOST' in completed.stderr


@pytest.mark.parametrize('argv', [['--bogus'], ['no-such-command']])
def test_usage_errors_exit_2(argv) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    assert exit_.value.code == 2
