"""URDF export: parsed by yourdfpy, same joint names and limits, same forward kinematics as ours."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from constrained_mocap_ros.model import load_model, random_pose, urdf_text, write_urdf

MODELS = ('human', 'cyclist', 'snowboarder', 'weightlifter')


@pytest.mark.parametrize('name', MODELS)
def test_urdf_forward_kinematics_matches(tmp_path: Path, name: str) -> None:
    model = load_model(name)
    tree = model.tree
    path = write_urdf(model, tmp_path / f'{name}.urdf', meshes=False)
    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    assert urdf.base_link == tree.segment_names[0]
    assert set(urdf.actuated_joint_names) == set(tree.joint_names)
    for j, joint_name in enumerate(tree.joint_names):
        joint = urdf.joint_map[joint_name]
        if np.isfinite(tree.lower[j]):
            assert joint.type == 'revolute'
            assert (joint.limit.lower, joint.limit.upper) == (tree.lower[j], tree.upper[j])
        else:
            assert joint.type == 'continuous'
    rng = np.random.default_rng(11)
    root = tree.segment_names[0]
    for _ in range(3):
        pose = random_pose(model, rng)
        urdf.update_cfg({n: float(v) for n, v in zip(tree.joint_names, pose.theta)})
        frames = tree.segment_frames(pose)
        root2world = frames[0]
        for s, seg in enumerate(tree.segment_names):
            ours = np.linalg.solve(root2world, frames[s])  # segment frame relative to the root frame
            np.testing.assert_allclose(urdf.get_transform(seg, root), ours, atol=1e-8, err_msg=seg)


def test_urdf_mesh_files_load(tmp_path: Path) -> None:
    model = load_model('cyclist')
    path = write_urdf(model, tmp_path / 'out' / 'cyclist.urdf')
    mesh_dir = tmp_path / 'out' / 'cyclist_meshes'
    assert sorted(p.stem for p in mesh_dir.glob('*.stl')) == sorted(s.name for s in model.segments)
    urdf = yourdfpy.URDF.load(str(path), load_meshes=True)
    # Meshes are in link coordinates: the loaded scene at zero angles has the model's reference extent
    # relative to the root frame.
    verts = np.concatenate([p.vertices for seg in model.segments for p in seg.parts]) - model.tree.origins[0]
    lo, hi = urdf.scene.bounds
    np.testing.assert_allclose(lo, verts.min(axis=0), atol=1e-6)
    np.testing.assert_allclose(hi, verts.max(axis=0), atol=1e-6)
    filenames = {m.attrib['filename'] for m in ET.parse(path).iter('mesh')}
    assert all(f.startswith('file://') for f in filenames)
    prefixed = write_urdf(model, tmp_path / 'pkg.urdf', mesh_uri_prefix='package://demo/meshes/')
    assert 'package://demo/meshes/crank.stl' in prefixed.read_text(encoding='utf-8')


def test_urdf_structure() -> None:
    model = load_model('cyclist')
    robot = ET.fromstring(urdf_text(model))
    joints = {j.attrib['name']: j for j in robot.iter('joint')}
    links = {link.attrib['name'] for link in robot.iter('link')}
    # Multi-axis joints become chains through massless links <segment>__<joint>.
    assert {'thigh_l__hip_l_flex', 'thigh_l__hip_l_abd'} <= links and 'thigh_l__hip_l_rot' not in links
    assert joints['hip_l_rot'].find('child').attrib['link'] == 'thigh_l'
    assert joints['pedal_l__fixed'].attrib['type'] == 'fixed'
    assert joints['pedal_l_spindle'].attrib['type'] == 'continuous'
    # The crank's frame (axle centre) is not at its joint point: a fixed joint closes the chain.
    assert joints['crank__origin'].attrib['type'] == 'fixed'
    moving = [n for n, j in joints.items() if j.attrib['type'] != 'fixed']
    assert moving == list(model.joint_names)
    # Primitive visuals when no mesh files are written: capsule = cylinder + 2 spheres.
    upper = next(link for link in robot.iter('link') if link.attrib['name'] == 'upperarm_l')
    kinds = sorted(g[0].tag for g in upper.iter('geometry'))
    assert kinds == ['cylinder', 'sphere', 'sphere']
