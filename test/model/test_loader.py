"""Loading the shipped models, includes/overrides, the resolved YAML text, and validation errors."""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.model import (
    ModelError,
    load_model,
    load_model_text,
    model_path,
    models_dir,
    shipped_models,
)

SHIPPED = ('human', 'cyclist', 'snowboarder', 'weightlifter')


def test_shipped_models_are_found() -> None:
    assert set(SHIPPED) <= set(shipped_models())
    assert models_dir().name == 'models'
    assert model_path('cyclist') == models_dir() / 'cyclist.yaml'


@pytest.mark.parametrize('name', SHIPPED)
def test_every_shipped_model_loads(name: str) -> None:
    model = load_model(name)
    tree = model.tree
    assert model.name == name
    assert tree.segment_names[0] == 'pelvis'
    # Parents first, as KinematicTree needs.
    assert all(p < s for s, p in enumerate(tree.parents) if s > 0)
    assert len(set(tree.joint_names)) == tree.n_joints
    n_vertices = sum(len(p.vertices) for seg in model.segments for p in seg.parts)
    assert 2500 <= n_vertices <= 6000  # lean enough to project every iteration
    for seg in model.segments:
        assert seg.parts and len(seg.parts) == len(seg.shapes)
        assert all(0 <= c <= 255 for c in seg.color)
    assert model.initial_pose is not None
    theta = model.initial_pose.theta
    assert np.all(theta >= tree.lower) and np.all(theta <= tree.upper)
    # The initial pose satisfies every constraint to a few centimetres (the paper's closed chains).
    for set_name, dist in model.constraint_distances(model.initial_pose).items():
        assert dist.max() < 0.02, (set_name, dist)


def test_human_dimensions_and_joints() -> None:
    model = load_model('human')
    tree = model.tree
    assert tree.n_joints == 30
    assert len(model.segments) == 15
    assert not model.constraints
    verts = np.concatenate([p.vertices for seg in model.segments for p in seg.parts])
    height = verts[:, 2].max() - verts[:, 2].min()
    assert 1.70 < height < 1.80
    assert abs(verts[:, 2].min()) < 1e-9  # soles on z = 0 in the reference configuration
    counts = {tree.segment_names[s]: len(j) for s, j in enumerate(tree.segment_joints)}
    assert counts['torso'] == counts['head'] == 3
    assert counts['upperarm_l'] == counts['thigh_r'] == 3
    assert counts['forearm_l'] == counts['shank_r'] == 1
    assert counts['hand_l'] == counts['foot_r'] == 2
    # Left and right are told apart by colour.
    colors = {seg.name: seg.color for seg in model.segments}
    assert colors['foot_l'] != colors['foot_r'] and colors['upperarm_l'] != colors['upperarm_r']


def test_gear_models_structure() -> None:
    cyclist = load_model('cyclist')
    tree = cyclist.tree
    assert tree.n_joints == 31
    assert tree.joint_names[-1] == 'pedal_l_spindle'  # the one extra joint, appended to the human's
    assert tree.parents[tree.segment_index('pedal_l')] == tree.segment_index('foot_l')
    assert tree.parents[tree.segment_index('crank')] == tree.segment_index('pedal_l')
    assert not tree.segment_joints[tree.segment_index('pedal_l')]  # rigid to the foot
    assert [c.name for c in cyclist.constraints] == ['hands_on_bar', 'right_foot_on_pedal', 'pedal_axle_on_bike']
    assert sum(len(c.pairs) for c in cyclist.constraints) == 7  # the paper's seven constraints
    assert {w.name for w in cyclist.world_objects} >= {'bike_frame', 'saddle'}
    assert all(seg.gear for seg in cyclist.segments if seg.name in ('pedal_l', 'crank'))
    # The bike's geometry: bottom bracket 0.30 m, crank 0.17 m, saddle ~0.95 m, bar ~1.05 m.
    axle = cyclist.constraint('pedal_axle_on_bike')
    world = np.array([p.point_b for p in axle.pairs])
    assert np.allclose(world[:, 2], 0.30)
    crank = tree.segment_index('crank')
    pedal_r = cyclist.constraint('right_foot_on_pedal').pairs[0].point_b
    axle_ref = np.array([p.point_a for p in axle.pairs]).mean(axis=0)
    arm = np.asarray(pedal_r) - axle_ref
    assert abs(np.hypot(arm[0], arm[2]) - 0.17) < 1e-9
    assert cyclist.constraint('right_foot_on_pedal').pairs[0].segment_b == crank
    saddle = np.concatenate([p.vertices for p in cyclist.world_objects[1].parts])
    assert 0.93 < saddle[:, 2].max() < 0.97
    bar = np.array([p.point_b for p in cyclist.constraint('hands_on_bar').pairs])
    assert np.allclose(bar[:, 2], 1.05) and np.allclose(bar[:, 0] - saddle[:, 0].mean(), 0.55, atol=0.01)

    board = load_model('snowboarder')
    tree = board.tree
    b = tree.segment_index('board')
    assert tree.parents[b] == tree.segment_index('foot_l') and not tree.segment_joints[b]
    binding = board.constraint('right_boot_binding')
    assert binding.kind == 'point_point' and len(binding.pairs) == 3
    assert {(p.segment_a, p.segment_b) for p in binding.pairs} == {(tree.segment_index('foot_r'), b)}


def test_yaml_text_is_self_contained_and_round_trips(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    model = load_model('cyclist')
    doc = yaml.safe_load(model.yaml_text)
    assert 'include' not in doc and 'extends' not in doc
    monkeypatch.chdir(tmp_path)  # nothing relative to resolve
    again = load_model_text(model.yaml_text, source='bag:/model')
    assert again.name == model.name and again.source == 'bag:/model'
    assert again.tree.joint_names == model.tree.joint_names
    assert again.tree.segment_names == model.tree.segment_names
    np.testing.assert_array_equal(again.tree.twists, model.tree.twists)
    np.testing.assert_array_equal(again.tree.origins, model.tree.origins)
    for s1, s2 in zip(again.segments, model.segments):
        for m1, m2 in zip(s1.parts, s2.parts):
            np.testing.assert_array_equal(m1.vertices, m2.vertices)
    assert again.constraints == model.constraints
    np.testing.assert_array_equal(again.initial_pose.model2world, model.initial_pose.model2world)
    np.testing.assert_array_equal(again.initial_pose.theta, model.initial_pose.theta)
    def body(text: str) -> list[str]:
        return [line for line in text.splitlines() if not line.startswith('#')]

    assert body(again.yaml_text) == body(model.yaml_text)  # a fixed point


def _write(tmp_path: Path, name: str, doc: Any) -> Path:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
    return p


def test_include_overrides_and_removals(tmp_path: Path) -> None:
    human_file = model_path('human')
    _write(tmp_path, 'base.yaml', human_file.read_text(encoding='utf-8'))
    p = _write(tmp_path, 'variant.yaml', {
        'include': 'base.yaml',
        'name': 'variant',
        'remove': {'joints': ['wrist_l_dev', 'wrist_r_dev']},
        'segments': [
            {'name': 'foot_l', 'color': [1, 2, 3]},  # override one field of a base segment
            # a new segment listed before... nothing: parents may come in any order
            {'name': 'cap', 'parent': 'head', 'gear': True,
             'shapes': [{'type': 'ellipsoid', 'center': [0.0, 0.0, 1.74], 'radii': [0.1, 0.09, 0.03]}]},
        ],
        'joints': [{'name': 'knee_l', 'limits': [0.0, 2.0]}],
        'initial_pose': {'joints': {'knee_l': 0.5}},
    })
    model = load_model(p)
    tree = model.tree
    assert model.name == 'variant'
    assert 'wrist_l_dev' not in tree.joint_names and tree.n_joints == 28
    assert model.segments[tree.segment_index('foot_l')].color == (1, 2, 3)
    assert model.segments[tree.segment_index('foot_l')].shapes  # the base's shapes are kept
    assert tree.segment_names[-1] == 'cap'
    k = tree.joint_names.index('knee_l')
    assert (tree.lower[k], tree.upper[k]) == (0.0, 2.0)
    assert model.initial_pose.theta[k] == 0.5
    # extends: by name finds the shipped model.
    q = _write(tmp_path, 'short.yaml', {'extends': 'human', 'name': 'short'})
    assert load_model(q).tree.n_joints == 30


def test_segments_in_any_order(tmp_path: Path) -> None:
    doc = _minimal()
    doc['segments'] = list(reversed(doc['segments']))
    model = load_model(_write(tmp_path, 'rev.yaml', doc))
    assert model.tree.segment_names == ('body', 'arm', 'hand')


def test_mesh_file_shapes_are_inlined(tmp_path: Path) -> None:
    obj = tmp_path / 'tet.obj'
    obj.write_text('v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n', encoding='utf-8')
    doc = _minimal()
    doc['segments'][2]['shapes'] = [{'type': 'mesh', 'file': 'tet.obj', 'scale': 0.1, 'offset': [0.0, 0.0, 1.0]}]
    model = load_model(_write(tmp_path, 'm.yaml', doc))
    part = model.segments[2].parts[0]
    assert len(part.vertices) == 4 and np.isclose(part.vertices[:, 2].max(), 1.1)
    obj.unlink()  # the resolved text no longer needs the file
    again = load_model_text(model.yaml_text, base_dir=tmp_path)
    np.testing.assert_allclose(again.segments[2].parts[0].vertices, part.vertices)


# ----------------------------------------------------------------------------- validation
def _minimal() -> dict[str, Any]:
    return {
        'name': 'mini',
        'segments': [
            {'name': 'body', 'parent': None, 'shapes': [{'type': 'box', 'center': [0, 0, 1], 'size': [0.3, 0.3, 0.6]}]},
            {'name': 'arm', 'parent': 'body',
             'shapes': [{'type': 'capsule', 'p0': [0, 0.2, 1.2], 'p1': [0, 0.5, 1.2], 'radius': 0.04}]},
            {'name': 'hand', 'parent': 'arm', 'color': [200, 150, 120],
             'shapes': [{'type': 'ellipsoid', 'center': [0, 0.6, 1.2], 'radii': [0.05, 0.08, 0.02]}]},
        ],
        'joints': [
            {'name': 'shoulder', 'segment': 'arm', 'axis': [1, 0, 0], 'point': [0, 0.2, 1.2], 'limits': [-1, 1]},
            {'name': 'wrist', 'segment': 'hand', 'axis': [0, 0, 1], 'point': [0, 0.5, 1.2], 'limits': [-1, 1]},
        ],
        'constraints': [
            {'name': 'hand_fixed', 'type': 'point_world', 'weight': 10.0,
             'points': [{'segment': 'hand', 'point': [0, 0.6, 1.2], 'world': [0, 0.6, 1.2]}]},
            {'name': 'hand_to_body', 'type': 'point_point',
             'pairs': [{'segment_a': 'hand', 'point_a': [0, 0.6, 1.2], 'segment_b': 'body', 'point_b': [0, 0.15, 1.2]}]},
        ],
    }


def test_minimal_model_is_valid(tmp_path: Path) -> None:
    model = load_model(_write(tmp_path, 'mini.yaml', _minimal()))
    assert model.tree.joint_names == ('shoulder', 'wrist')
    assert model.constraint('hand_fixed').pairs[0].segment_b == -1
    assert model.constraint('hand_to_body').weight == 1.0  # default weight


def _set(doc: dict, path: str, value: Any) -> dict:
    """A copy of ``doc`` with ``path`` (like ``joints[1].axis``) set to ``value``; ``...`` deletes it."""
    doc = copy.deepcopy(doc)
    node: Any = doc
    parts = path.replace(']', '').replace('[', '.').split('.')
    for part in parts[:-1]:
        node = node[int(part)] if part.isdigit() else node[part]
    last = parts[-1]
    key: Any = int(last) if last.isdigit() else last
    if value is ...:
        del node[key]
    else:
        node[key] = value
    return doc


BROKEN = [
    # (field path, new value, expected fragments of the message)
    ('segments[1].parent', 'torso', ['segments[1].parent', 'unknown parent', "'torso'"]),
    ('segments[0].parent', 'hand', ['parent', 'exactly one segment must have no parent']),
    ('segments[2].name', 'arm', ['segments[2].name', 'duplicate segment name', "'arm'"]),
    ('segments[1].color', [300, 0, 0], ['segments[1].color[0]', '0-255', '300']),
    ('segments[1].gear', 'yes', ['segments[1].gear', 'true or false', "'yes'"]),
    ('segments[1].shapes[0].type', 'cone', ['segments[1].shapes[0].type', 'unknown shape type', "'cone'"]),
    ('segments[1].shapes[0].type', ['capsule'], ['segments[1].shapes[0].type', 'unknown shape type', "['capsule']"]),
    ('segments[1].shapes[0].radius', ..., ['segments[1].shapes[0].radius', 'missing required field']),
    ('segments[1].shapes[0].radius', -0.1, ['segments[1].shapes[0].radius', '> 0', '-0.1']),
    ('segments[0].shapes[0].size', [0.3, 0.3], ['segments[0].shapes[0].size', '3 numbers', '[0.3, 0.3]']),
    ('segments[2].shapes[0].radii', [0.05, 'a', 0.1], ['segments[2].shapes[0].radii[1]', 'number', "'a'"]),
    ('segments[1].colour', [1, 2, 3], ['segments[1].colour', 'unknown key']),
    ('joints[0].axis', [0, 0, 0], ['joints[0].axis', 'zero joint axis', '[0, 0, 0]']),
    ('joints[1].axis', [0, 0, 2], ['joints[1].axis', 'unit length', '[0, 0, 2]']),
    ('joints[1].axis', [0, 1], ['joints[1].axis', '3 numbers']),
    ('joints[1].limits', [1.0, -1.0], ['joints[1].limits', 'lower limit above upper limit', '[1.0, -1.0]']),
    ('joints[1].limits', ..., ['joints[1].limits', 'missing required field']),
    ('joints[1].segment', 'leg', ['joints[1].segment', 'unknown segment', "'leg'"]),
    ('joints[1].segment', 'body', ['joints[1].segment', 'root segment', "'body'"]),
    ('joints[1].name', 'shoulder', ['joints[1].name', 'duplicate joint name', "'shoulder'"]),
    ('joints[0].name', 'bad name', ['joints[0].name', 'names must match', "'bad name'"]),
    ('constraints[0].points[0].segment', 'foot', ['constraints[0].points[0].segment', 'missing segment', "'foot'"]),
    ('constraints[1].pairs[0].segment_b', 'leg', ['constraints[1].pairs[0].segment_b', 'missing segment', "'leg'"]),
    ('constraints[1].pairs[0].segment_b', 'hand', ['constraints[1].pairs[0].segment_b', 'same segment']),
    ('constraints[0].type', 'point_plane', ['constraints[0].type', 'reserved', 'not yet supported', "'point_plane'"]),
    ('constraints[0].type', 'fixed_distance', ['constraints[0].type', 'reserved', "'fixed_distance'"]),
    ('constraints[0].type', 'glue', ['constraints[0].type', 'unknown constraint type', "'glue'"]),
    ('constraints[0].weight', 0, ['constraints[0].weight', '> 0', '0']),
    ('constraints[0].points', [], ['constraints[0].points', 'at least one point']),
    ('constraints[1].name', 'hand_fixed', ['constraints[1].name', 'duplicate constraint set name']),
    ('constraints[0].points[0].world', 'origin', ['constraints[0].points[0].world', '3 numbers', "'origin'"]),
    ('initial_pose', {'joints': {'elbow': 0.1}}, ['initial_pose.joints.elbow', 'no joint of that name']),
    ('initial_pose', {'joints': {'wrist': 2.0}}, ['initial_pose.joints.wrist', 'outside the joint limits', '2.0']),
    ('initial_pose', {'root': {'position': [0, 0]}}, ['initial_pose.root.position', '3 numbers']),
    ('world_objects', [{'name': 'arm', 'shapes': []}], ['world_objects[0].name', 'share a name with a segment']),
    ('segments', [], ['segments', 'at least one segment']),
    ('bodies', [], ['bodies', 'unknown key']),
]


@pytest.mark.parametrize(('path', 'value', 'fragments'), BROKEN, ids=[f'{b[0]}={b[1]!r}' for b in BROKEN])
def test_validation_errors_name_file_field_and_value(tmp_path: Path, path: str, value: Any, fragments: list[str]) -> None:
    file = _write(tmp_path, 'broken.yaml', _set(_minimal(), path, value))
    with pytest.raises(ModelError) as info:
        load_model(file)
    message = str(info.value)
    assert message.startswith(f'{file}: '), message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert isinstance(info.value, MocapError)


def test_parent_cycle_is_reported(tmp_path: Path) -> None:
    doc = _minimal()
    doc['segments'].append({'name': 'a', 'parent': 'b'})
    doc['segments'].append({'name': 'b', 'parent': 'a'})
    with pytest.raises(ModelError, match=r'segments\[3\]\.parent: parent cycle: a -> b -> a'):
        load_model(_write(tmp_path, 'cycle.yaml', doc))


def test_include_errors(tmp_path: Path) -> None:
    a = _write(tmp_path, 'a.yaml', {'include': 'b.yaml'})
    _write(tmp_path, 'b.yaml', {'include': 'a.yaml'})
    with pytest.raises(ModelError, match='include cycle'):
        load_model(a)
    c = _write(tmp_path, 'c.yaml', {'include': 'missing.yaml'})
    with pytest.raises(ModelError, match=r'c\.yaml: include: .*not found'):
        load_model(c)
    d = _write(tmp_path, 'd.yaml', {'extends': 'human', 'remove': {'joints': ['tail_wag']}})
    with pytest.raises(ModelError, match=r"remove\.joints\[0\]: no joint of that name .*'tail_wag'"):
        load_model(d)
    # An error in an override names the overriding file and its own field path.
    e = _write(tmp_path, 'e.yaml', {'extends': 'human', 'joints': [{'name': 'knee_l', 'axis': [0, 2, 0]}]})
    with pytest.raises(ModelError, match=rf'^{e}: joints\[0\]\.axis: joint axis must be unit length'):
        load_model(e)


def test_unknown_model_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="no model named 'rowboat'.*cyclist"):
        load_model('rowboat')
    bad = _write(tmp_path, 'bad.yaml', 'segments: [1, 2\n')
    with pytest.raises(ModelError, match='not valid YAML'):
        load_model(bad)
    with pytest.raises(ModelError, match='needs a name'):
        load_model_text(yaml.safe_dump({k: v for k, v in _minimal().items() if k != 'name'}))
