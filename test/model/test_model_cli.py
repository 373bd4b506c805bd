"""``constrained-mocap model info`` / ``model list`` / ``export-urdf`` in a subprocess."""
from __future__ import annotations

import json
from pathlib import Path

import yourdfpy

from constrained_mocap_ros.model import load_model, model_path

CLI = ['-m', 'constrained_mocap_ros']


def test_model_info_json_for_every_shipped_model(run_python) -> None:
    names = json.loads(run_python([*CLI, 'model', 'list', '--json']).stdout)
    assert {'human', 'cyclist', 'snowboarder', 'weightlifter'} <= set(names)
    for name in ('cyclist', 'weightlifter'):
        info = json.loads(run_python([*CLI, 'model', 'info', name, '--json']).stdout)
        assert info['joints'] == list(load_model(name).joint_names)  # JointState order
        assert info['dof_grubler'] == info['dof_numerical'] == 19
        assert info['dof_agree'] is True
        assert all(d < 0.02 for d in info['initial_pose_constraint_distances'].values())
    text = run_python([*CLI, 'model', 'info', 'snowboarder']).stdout
    assert 'right_boot_binding' in text and 'DOF: Grübler 30, numerical 30: agree' in text


def test_a_new_sport_is_one_yaml_file(run_python, tmp_path: Path) -> None:
    # The fourth sport copied out of the package: the same file, loaded by path, no code.
    sport = tmp_path / 'my_lifter.yaml'
    sport.write_text(model_path('weightlifter').read_text(encoding='utf-8').replace(
        'name: weightlifter', 'name: my_lifter'), encoding='utf-8')
    info = json.loads(run_python([*CLI, 'model', 'info', str(sport), '--json']).stdout)
    assert info['name'] == 'my_lifter' and info['source'] == str(sport)
    assert [c['name'] for c in info['constraints']] == ['right_hand_on_bar', 'feet_on_floor']
    assert info['dof_grubler'] == info['dof_numerical'] == 19
    out = tmp_path / 'lifter.urdf'
    printed = run_python([*CLI, 'export-urdf', str(sport), '-o', str(out)]).stdout
    urdf = yourdfpy.URDF.load(str(out), load_meshes=False)
    assert set(urdf.actuated_joint_names) == set(info['joints'])
    # The summary counts what the file holds: 16 segments, 16 helpers for the six 3-DOF and four 2-DOF
    # segments, 30 revolute joints and a fixed one for the barbell.
    helpers = len(urdf.robot.links) - len(info['segments'])
    fixed = len(urdf.robot.joints) - len(info['joints'])
    assert printed.strip() == (f'wrote {out}: 16 segment links + {helpers} helper links, '
                               f'30 moving joints (the JointState names) + {fixed} fixed')
    assert helpers == 16 and fixed == 1


def test_bad_model_exits_1_with_the_message(run_python, tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text('extends: human\njoints:\n  - {name: knee_l, axis: [0, 0, 0]}\n', encoding='utf-8')
    completed = run_python([*CLI, 'model', 'info', str(bad)], check=False)
    assert completed.returncode == 1
    assert f'{bad}: joints[0].axis: zero joint axis' in completed.stderr
