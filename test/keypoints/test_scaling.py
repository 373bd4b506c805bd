"""Subject scaling: bone lengths from 3D keypoints, stretched segments, a loadable personalised model."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from constrained_mocap_ros.keypoints import KeypointError, load_keypoint_map
from constrained_mocap_ros.keypoints.scaling import BoneScale, scale_factors, scaled_model_document
from constrained_mocap_ros.model import load_model_text, load_model
from constrained_mocap_ros.model.analysis import random_pose


def _scaled(model, kmap, factors, name):
    names = {'thigh': ('thigh_l', 'thigh_r'), 'forearm': ('forearm_l', 'forearm_r'), 'shoulder_width': ('torso',),
             'hip_width': ('pelvis',)}
    scales = [BoneScale(b, names[b], 0.0, (), f, ()) for b, f in factors.items()]
    return load_model_text(yaml.safe_dump(scaled_model_document(model, kmap, scales, name=name)), source=name)


@pytest.mark.parametrize('model_name', ['human', 'cyclist'])
def test_scaling_recovers_a_subjects_bone_lengths(model_name):
    model = load_model(model_name)
    kmap = load_keypoint_map(model, 'coco17')
    subject = _scaled(model, kmap, {'thigh': 1.1, 'forearm': 0.9, 'shoulder_width': 1.05, 'hip_width': 0.95}, 'subject')
    tree = subject.tree
    knee = tree.points[subject.joint_names.index('knee_l')]
    hip = tree.points[subject.joint_names.index('hip_l_flex')]
    assert np.linalg.norm(knee - hip) == pytest.approx(1.1 * 0.4, abs=1e-6)
    # Keypoints of the subject in random poses (the map's offsets are relative to the segment
    # origins, so the subject's map is the generic one's names on the subject's segments).
    smap = load_keypoint_map(subject, 'coco17', path=model.source)
    rng = np.random.default_rng(0)
    frames = []
    for _ in range(5):
        pts = np.full((17, 3), np.nan)
        pts[smap.indices] = smap.world_points(subject, random_pose(subject, rng))
        pts[rng.integers(0, 17)] = np.nan
        frames.append(pts)
    scales = {s.bone: s for s in scale_factors(model, kmap, frames)}
    assert scales['thigh'].factor == pytest.approx(1.1, abs=1e-6)
    assert scales['forearm'].factor == pytest.approx(0.9, abs=1e-6)
    assert scales['shoulder_width'].factor == pytest.approx(1.05, abs=1e-6)
    assert scales['hip_width'].factor == pytest.approx(0.95, abs=1e-6)
    assert scales['shank'].factor == pytest.approx(1.0, abs=1e-6)
    assert scales['thigh'].segments == ('thigh_l', 'thigh_r')
    fitted = load_model_text(yaml.safe_dump(scaled_model_document(model, kmap, list(scales.values()), name='fitted')))
    pose = random_pose(model, rng)
    assert np.allclose(fitted.tree.segment_frames(pose), subject.tree.segment_frames(pose), atol=1e-5)
    if model.constraints:
        assert [c.name for c in fitted.constraints] == [c.name for c in model.constraints]


def test_implausible_scale_is_refused():
    model = load_model('human')
    kmap = load_keypoint_map(model, 'coco17')
    pts = np.full((17, 3), np.nan)
    pts[kmap.indices] = kmap.world_points(model, model.tree.zero_pose()) * 2.0
    with pytest.raises(KeypointError, match='bone thigh: factor 2.000'):
        scale_factors(model, kmap, [pts])
