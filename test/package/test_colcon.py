"""`colcon build` of the package lays out what `ros2 run` and ament expect.

Builds a copy of the source tree in a temporary workspace with the colcon and
ament_package of the venv (PyPI), sources ``install/setup.bash`` and runs the installed
executables from ``install/constrained_mocap_ros/lib/constrained_mocap_ros/``, which is
where ``ros2 run constrained_mocap_ros <exe>`` looks.
"""

from __future__ import annotations

import configparser
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PKG = 'constrained_mocap_ros'
# Extra files dropped into the copied tree: data_files must pick up new files and
# sub-folders without setup.py changes.
PROBE_FILES = (
    'config/models/zz_probe_model.yaml',
    'config/rigs/zz_probe_rig.yaml',
    'config/zz_probe_params.yaml',
    'launch/zz_probe.launch.py',
    'bags/zz_probe/metadata.yaml',
)


def _copy_source(repo_root: Path, dest: Path) -> None:
    def ignore(directory: str, names: list[str]) -> set[str]:
        skipped = {'.git', '.venv', '__pycache__', '.pytest_cache', 'build', 'install', 'log'}
        if Path(directory) == repo_root:
            skipped |= {'out'}
        return {n for n in names if n in skipped or n.endswith('.egg-info')}

    shutil.copytree(repo_root, dest, ignore=ignore)
    for relative in PROBE_FILES:
        path = dest / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text('# layout probe\n', encoding='utf-8')


def _colcon_build(workspace: Path, env: dict[str, str], *extra: str) -> None:
    colcon = Path(sys.executable).parent / 'colcon'
    completed = subprocess.run(
        [str(colcon), '--log-base', 'log', 'build', '--base-paths', 'src',
         '--build-base', 'build', '--install-base', 'install', *extra],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert completed.returncode == 0, f'colcon build failed:\n{completed.stdout}\n{completed.stderr}'
    assert 'Summary: 1 package finished' in completed.stdout, completed.stdout


def _sourced(workspace: Path, env: dict[str, str], command: str) -> subprocess.CompletedProcess:
    """Run ``command`` in bash after ``source install/setup.bash``, as a ROS user would."""
    return subprocess.run(
        ['bash', '-c', f'source install/setup.bash && {command}'],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip


def _console_scripts(workspace: Path) -> dict[str, str]:
    """Console scripts (name -> 'module:function') from the built egg-info metadata."""
    scripts: dict[str, str] = {}
    for entry_points in workspace.glob('**/constrained_mocap_ros*-info/entry_points.txt'):
        parser = configparser.ConfigParser()
        parser.read(entry_points, encoding='utf-8')
        scripts.update(parser['console_scripts'])
    return scripts


@pytest.fixture
def workspace(tmp_path: Path, repo_root: Path, ros_env: dict[str, str]) -> tuple[Path, dict]:
    workspace = tmp_path / 'ws'
    _copy_source(repo_root, workspace / 'src' / PKG)
    env = dict(ros_env, COLCON_HOME=str(tmp_path / 'colcon_home'))
    for name in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'CMAKE_PREFIX_PATH'):
        env.pop(name, None)
    return workspace, env


@pytest.mark.parametrize('symlink', [False, True], ids=['install', 'symlink-install'])
def test_colcon_build_lays_out_executables(workspace, symlink: bool) -> None:
    workspace, env = workspace
    _colcon_build(workspace, env, *(['--symlink-install'] if symlink else []))
    prefix = workspace / 'install' / PKG
    share = prefix / 'share' / PKG
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG).is_file()
    assert (share / 'package.xml').is_file()
    for relative in PROBE_FILES:
        assert (share / relative).is_file(), relative
    for relative in (workspace / 'src' / PKG).glob('config/**/*.yaml'):
        assert (share / relative.relative_to(workspace / 'src' / PKG)).is_file(), relative

    lib = prefix / 'lib' / PKG
    scripts = _console_scripts(workspace)
    assert 'constrained-mocap' in scripts
    assert {p.name for p in lib.iterdir()} == set(scripts)
    for script in scripts:
        assert os.access(lib / script, os.X_OK), script
    # Every executable's module (nodes included, which import rclpy) imports from the
    # installed tree.
    modules = sorted({value.partition(':')[0].strip() for value in scripts.values()})
    probe = f"import importlib; [print(importlib.import_module(m).__file__) for m in {modules!r}]"
    imported = _sourced(workspace, env, f'{sys.executable} -c "{probe}"')
    assert imported.returncode == 0, imported.stderr
    expected_root = workspace / 'src' / PKG if symlink else prefix / 'lib'
    for module_file in imported.stdout.split():
        assert Path(module_file).resolve().is_relative_to(expected_root.resolve()), module_file

    helped = _sourced(workspace, env, f'{lib / "constrained-mocap"} --help')
    assert helped.returncode == 0, helped.stderr
    assert helped.stdout.startswith('usage: constrained-mocap')

    info = _sourced(workspace, env, f'{lib / "constrained-mocap"} info --json')
    assert info.returncode == 0, info.stderr
    facts = json.loads(info.stdout)
    assert facts['loopback_only'] is True
    assert 'zz_probe_model' in facts['models']
    if symlink:
        # An editable install runs the (copied) sources.
        assert Path(facts['package_dir']) == (workspace / 'src' / PKG / PKG)
    else:
        # The installed copy runs, not the sources: a real install layout.
        assert Path(facts['package_dir']).is_relative_to(prefix / 'lib')
        assert Path(facts['share_dir']) == share
