"""DOF analysis: Grübler's count and the numerical count agree for every shipped model."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from constrained_mocap_ros.kinematics import numerical_rank
from constrained_mocap_ros.model import analyse_dof, load_model, random_pose
from constrained_mocap_ros.model.types import Model

# name: (joints, Grübler = numerical DOF, constraint rank)
EXPECTED = {
    'human': (30, 36, 0),
    'cyclist': (31, 19, 18),
    'snowboarder': (30, 30, 6),
    'weightlifter': (30, 19, 17),
}


@pytest.mark.parametrize('name', sorted(EXPECTED))
def test_grubler_and_numerical_counts_agree(name: str) -> None:
    model = load_model(name)
    dof = analyse_dof(model)
    n_joints, expected_dof, rank = EXPECTED[name]
    assert model.tree.n_joints == n_joints
    assert dof.n_unknowns == 6 + n_joints
    assert dof.dof_grubler == dof.dof_numerical == expected_dof
    assert dof.constraint_rank == rank
    assert dof.agree
    if dof.singular_values:
        # A clear gap between the kept and the dropped singular values: the rank is not a tolerance accident.
        sv = np.array(dof.singular_values)
        assert sv[rank - 1] > 1e-4 * sv[0]
        assert np.all(sv[rank:] < 1e-12 * sv[0])


def test_cyclist_grubler_joints() -> None:
    dof = analyse_dof(load_model('cyclist'))
    constraint = {j.name: j.freedom for j in dof.joints if j.kind == 'constraint'}
    # Two points per hand on the bar: a hinge each; the foot on the pedal: a ball joint; the axle: a hinge.
    assert constraint == {'world~hand_l': 1, 'world~hand_r': 1, 'foot_r~crank': 3, 'world~crank': 1}
    revolute = {j.name: j.freedom for j in dof.joints if j.kind == 'revolute'}
    assert revolute['pedal_l'] == 0 and revolute['crank'] == 1 and revolute['thigh_l'] == 3
    assert dof.n_links == 17 and len(dof.joints) == 21


def _project_onto_constraints(model: Model, rng: np.random.Generator) -> object:
    """Gauss-Newton from a random pose onto the constraint manifold (minimum-norm steps)."""
    tree = model.tree
    pose = random_pose(model, rng)
    for _ in range(100):
        rows, res = [], []
        for cset in model.constraints:
            a, b = model.constraint_points(pose, cset)
            sa = [p.segment_a for p in cset.pairs]
            sb = np.array([p.segment_b for p in cset.pairs])
            jac = tree.point_jacobian(pose, sa, a)
            moving = sb >= 0
            if moving.any():
                jac[moving] -= tree.point_jacobian(pose, sb[moving], b[moving])
            rows.append(jac.reshape(-1, tree.n_dof))
            res.append((a - b).ravel())
        step = np.linalg.lstsq(np.concatenate(rows), -np.concatenate(res), rcond=None)[0]
        pose = tree.apply_increment(pose, step)
        if np.abs(step).max() < 1e-12:
            break
    return pose, np.concatenate(rows)


@pytest.mark.parametrize('name', ['cyclist', 'snowboarder', 'weightlifter'])
def test_rank_on_the_constraint_manifold_matches(name: str) -> None:
    # The analysis linearises at random poses that violate the constraints, with both sides'
    # Jacobians at the same point; on the manifold the plain difference rows must have that rank.
    model = load_model(name)
    pose, rows = _project_onto_constraints(model, np.random.default_rng(7))
    worst = max(d.max() for d in model.constraint_distances(pose).values())
    assert worst < 1e-6  # point spacings in the files are rounded to 1e-7 m
    assert numerical_rank(rows) == EXPECTED[name][2]


def test_redundant_constraints_show_as_disagreement(tmp_path: Path) -> None:
    # A planar loop (parallel axes, tip held on a point) is rigid, but Grübler's spatial count says -1:
    # the counts disagree, and the numerical one is what the solver sees.
    doc = {
        'name': 'planar',
        'segments': [
            {'name': 'base', 'parent': None},
            {'name': 'l1', 'parent': 'base'},
            {'name': 'l2', 'parent': 'l1'},
        ],
        'joints': [
            {'name': 'j1', 'segment': 'l1', 'axis': [0, 1, 0], 'point': [0, 0, 0], 'limits': [-3, 3]},
            {'name': 'j2', 'segment': 'l2', 'axis': [0, 1, 0], 'point': [0, 0, 3], 'limits': [-3, 3]},
        ],
        'constraints': [
            {'name': 'base_fixed', 'type': 'point_world',
             'points': [{'segment': 'base', 'point': p, 'world': p} for p in ([0, 0, 0], [1, 0, 0], [0, 1, 0])]},
            {'name': 'tip_fixed', 'type': 'point_world',
             'points': [{'segment': 'l2', 'point': [0, 0, 5], 'world': [0, 0, 5]}]},
        ],
    }
    path = tmp_path / 'planar.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    dof = analyse_dof(load_model(path))
    assert dof.dof_grubler == -1 and dof.dof_numerical == 0 and not dof.agree


def test_disabled_sets_are_left_out_unless_asked(tmp_path: Path) -> None:
    text = load_model('snowboarder').yaml_text.replace('enabled: true', 'enabled: false')
    path = tmp_path / 'free_snowboarder.yaml'
    path.write_text(text, encoding='utf-8')
    model = load_model(path)
    assert analyse_dof(model).dof_numerical == 36
    assert analyse_dof(model, include_disabled=True).dof_numerical == 30
