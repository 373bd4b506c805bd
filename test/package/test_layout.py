"""The package's metadata agrees with itself: versions, executables, requirements."""

from __future__ import annotations

import ast
import configparser
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import constrained_mocap_ros

PKG = 'constrained_mocap_ros'


def _setup_constant(repo_root: Path, name: str) -> object:
    tree = ast.parse((repo_root / 'setup.py').read_text(encoding='utf-8'))
    for node in tree.body:
        targets = (
            [node.target] if isinstance(node, ast.AnnAssign) else getattr(node, 'targets', [])
        )
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return ast.literal_eval(node.value)
    msg = f'setup.py has no {name}'
    raise AssertionError(msg)


def _pins(path: Path) -> dict[str, str]:
    pins = {}
    for line in path.read_text(encoding='utf-8').splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            name, _, version = line.partition('==')
            assert version, f'{path.name}: {line!r} is not pinned with =='
            pins[name.lower()] = version
    return pins


def _requires(requires_txt: Path) -> list[str]:
    """Requirements of an egg-info ``requires.txt`` as ``'spec; extra == "x"'`` strings."""
    requires, extra = [], None
    for line in requires_txt.read_text(encoding='utf-8').splitlines():
        line = line.strip()
        if line.startswith('[') and line.endswith(']'):
            extra = line[1:-1]
        elif line:
            requires.append(line if extra is None else f'{line}; extra == "{extra}"')
    return requires


def _version_tuple(version: str) -> tuple[int, ...]:
    return tuple(int(part) for part in re.findall(r'\d+', version))


def test_versions_agree(repo_root: Path, run_python) -> None:
    manifest = ET.parse(repo_root / 'package.xml').getroot()
    assert manifest.get('format') == '3'
    assert manifest.findtext('name') == PKG
    assert manifest.findtext('version') == constrained_mocap_ros.__version__
    out = run_python(['setup.py', '--version'], cwd=repo_root).stdout
    assert out.strip().splitlines()[-1] == constrained_mocap_ros.__version__


def test_manifest_declares_ament_python_and_ros_dependencies(repo_root: Path) -> None:
    manifest = ET.parse(repo_root / 'package.xml').getroot()
    assert manifest.findtext('export/build_type') == 'ament_python'
    exec_depends = {e.text for e in manifest.iter('exec_depend')}
    for dep in ('rclpy', 'sensor_msgs', 'geometry_msgs', 'std_msgs', 'visualization_msgs',
                'diagnostic_msgs', 'python3-numpy', 'python3-scipy', 'python3-opencv',
                'python3-yaml'):  # fmt: skip
        assert dep in exec_depends, dep
    assert 'python3-pytest' in {e.text for e in manifest.iter('test_depend')}
    assert (repo_root / 'resource' / PKG).is_file()


def test_scripts_go_to_lib_package(repo_root: Path) -> None:
    config = configparser.ConfigParser()
    config.read(repo_root / 'setup.cfg', encoding='utf-8')
    assert config['develop']['script_dir'] == f'$base/lib/{PKG}'
    assert config['install']['install_scripts'] == f'$base/lib/{PKG}'


def test_every_node_module_with_main_is_an_executable(repo_root: Path) -> None:
    listed = set(_setup_constant(repo_root, 'NODE_EXECUTABLES'))
    nodes = repo_root / PKG / 'nodes'
    with_main = set()
    for path in nodes.glob('*.py'):
        tree = ast.parse(path.read_text(encoding='utf-8'))
        if any(isinstance(n, ast.FunctionDef) and n.name == 'main' for n in tree.body):
            with_main.add(path.stem)
    existing = {name for name in listed if (nodes / f'{name}.py').is_file()}
    assert with_main == existing, (
        'every nodes/<name>.py defining main() must be in setup.py NODE_EXECUTABLES, and '
        'every listed node module must define main()'
    )


def test_requirement_files_pin_what_setup_py_requires(
    repo_root: Path, run_python, tmp_path: Path
) -> None:
    # egg_info writes the requirements setup.py declares, without installing anything.
    run_python(['setup.py', '-q', 'egg_info', '--egg-base', str(tmp_path)], cwd=repo_root)
    requires = _requires(tmp_path / f'{PKG}.egg-info' / 'requires.txt')
    runtime = _pins(repo_root / 'requirements.txt')
    test = _pins(repo_root / 'requirements-test.txt')
    ros = _pins(repo_root / 'requirements-ros.txt')
    keypoints = _pins(repo_root / 'requirements-keypoints.txt')
    assert set(ros) == {'ros-jazzy-rclpy', 'ros-jazzy-common-interfaces', 'ros-jazzy-rmw-fastrtps-cpp'}
    seen_runtime, seen_test, seen_keypoints = set(), set(), set()
    for requirement in requires:
        spec, _, marker = requirement.partition(';')
        match = re.fullmatch(r'\s*([A-Za-z0-9_.\-]+)\s*>=\s*([0-9.]+)\s*', spec)
        assert match, f'setup.py requirement {requirement!r} must be "name>=lower_bound"'
        name, lower = match.group(1).lower(), match.group(2)
        pins, seen = (
            (test, seen_test) if 'extra == "test"' in marker
            else (keypoints, seen_keypoints) if 'extra == "keypoints"' in marker
            else (runtime, seen_runtime)
        )  # fmt: skip
        assert name in pins, f'{name} is required by setup.py but not pinned'
        assert _version_tuple(pins[name]) >= _version_tuple(lower), name
        seen.add(name)
        assert not name.startswith('ros-jazzy-rclpy'), 'rclpy must not be an install requirement'
    assert seen_runtime == set(runtime)
    assert seen_test == set(test)
    assert seen_keypoints == set(keypoints)


def test_lock_file_agrees_with_the_requirement_files(repo_root: Path) -> None:
    lock = {name.replace('_', '-'): v for name, v in _pins(repo_root / 'requirements-lock.txt').items()}
    for requirements in ('requirements.txt', 'requirements-ros.txt', 'requirements-test.txt',
                         'requirements-keypoints.txt'):  # fmt: skip
        for name, version in _pins(repo_root / requirements).items():
            assert lock.get(name.replace('_', '-')) == version, f'{requirements}: {name}'


#: Top-level import name -> its rosdep key in package.xml; None: no rosdep key exists (rosdistro
#: has none), so pip installs it from setup.py (install_requires or an extra).
ROSDEP_KEYS: dict[str, str | None] = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'cv2': 'python3-opencv',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'tqdm': 'python3-tqdm',
    'rosbags': 'python3-rosbags-pip',
    'c3d': None,
    'threadpoolctl': None,
    'ai_edge_litert': None,  # the optional BlazePose detector (extra `keypoints`)
    'numba': 'python3-numba',
}
#: ROS 2 packages whose rosdep key is their package name.
ROS_PACKAGES = {
    'rclpy', 'rcl_interfaces', 'rosgraph_msgs', 'builtin_interfaces', 'ament_index_python', 'launch',
    'launch_ros', 'tf2_msgs', 'sensor_msgs', 'geometry_msgs', 'std_msgs', 'visualization_msgs', 'diagnostic_msgs',
}


def _imported_top_level(paths) -> set[str]:
    names: set[str] = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                names |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names) - {PKG, '__future__'}


def test_every_import_has_a_rosdep_key_in_the_manifest(repo_root: Path) -> None:
    """rosdep install on a stock Jazzy machine must bring every module the package and its launch
    file import (a ROS install has no pip requirements file)."""
    exec_depends = {e.text for e in ET.parse(repo_root / 'package.xml').getroot().iter('exec_depend')}
    imported = _imported_top_level([*(repo_root / PKG).rglob('*.py'), *(repo_root / 'launch').glob('*.py')])
    unknown = imported - set(ROSDEP_KEYS) - ROS_PACKAGES
    assert not unknown, f'imports without a rosdep mapping in this test (add one): {sorted(unknown)}'
    keys = {ROSDEP_KEYS.get(n, n) for n in imported} - {None}
    assert keys <= exec_depends, f'package.xml lacks exec_depend {sorted(keys - exec_depends)}'


def test_floor_file_pins_the_lower_bounds_of_setup_py(repo_root: Path, run_python, tmp_path: Path) -> None:
    """`make test-floor` tests exactly the oldest versions setup.py accepts (Ubuntu 24.04's)."""
    run_python(['setup.py', '-q', 'egg_info', '--egg-base', str(tmp_path)], cwd=repo_root)
    lower = {}
    for requirement in _requires(tmp_path / f'{PKG}.egg-info' / 'requires.txt'):
        spec, _, marker = requirement.partition(';')
        if not marker:
            name, _, bound = spec.partition('>=')
            lower[name.strip().lower()] = bound.strip()
    floor = _pins(repo_root / 'requirements-floor.txt')
    assert set(floor) == set(lower)
    for name, bound in lower.items():
        assert _version_tuple(floor[name])[:len(_version_tuple(bound))] == _version_tuple(bound), name
