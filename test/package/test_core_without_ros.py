"""Everything but constrained_mocap_ros.nodes imports on a machine without ROS 2."""

from __future__ import annotations

import json

from ros_block import BLOCK_ROS

# Runs in a fresh interpreter: blocks every top-level module shipped by a ROS 2
# distribution (see ros_block.py), then imports every module of the package except nodes/.
PROBE = BLOCK_ROS + r'''
import json
import pkgutil

import constrained_mocap_ros

imported = []


def walk(package):
    for info in pkgutil.iter_modules(package.__path__, package.__name__ + '.'):
        if info.name in ('constrained_mocap_ros.nodes', 'constrained_mocap_ros.__main__'):
            continue
        module = importlib.import_module(info.name)
        imported.append(info.name)
        if info.ispkg:
            walk(module)


walk(constrained_mocap_ros)
ros_loaded = sorted(m for m in sys.modules if m.partition('.')[0] in blocked)
print(json.dumps({
    'blocked': sorted(blocked),
    'blocker_works': blocker_works,
    'imported': imported,
    'ros_loaded': ros_loaded,
}))
'''


def test_core_imports_without_any_ros_module(run_python) -> None:
    report = json.loads(run_python(['-c', PROBE]).stdout)
    assert 'rclpy' in report['blocked']
    assert 'sensor_msgs' in report['blocked']
    assert report['blocker_works'] is True
    for module in ('cli', 'errors', 'paths', 'tools', 'tools.info'):
        assert f'constrained_mocap_ros.{module}' in report['imported']
    assert not any(m.startswith('constrained_mocap_ros.nodes') for m in report['imported'])
    assert report['ros_loaded'] == []


def test_nodes_package_itself_imports_without_rclpy(run_python) -> None:
    code = (
        'import sys\n'
        'import constrained_mocap_ros.nodes\n'
        "print('rclpy' in sys.modules)\n"
    )
    assert run_python(['-c', code]).stdout.strip() == 'False'
