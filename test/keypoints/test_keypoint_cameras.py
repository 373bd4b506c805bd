"""Keypoints in another image size of the same cameras (``--keypoint-rig``): same rays, other pixels."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.camera import Rig, load_rig
from constrained_mocap_ros.keypoints import KeypointError
from constrained_mocap_ros.keypoints.source import keypoint_cameras


def test_full_size_pixels_give_the_rays_of_the_scaled_cameras():
    full = load_rig('lab4')
    small = full.scaled(0.125)
    cams = keypoint_cameras(list(small), full)
    assert [c.name for c in cams] == small.names and cams[0].width == full.cameras[0].width
    point = np.array([[0.1, -0.2, 1.0]])
    n_small, m_small = small.cameras[0].plucker_lines(small.cameras[0].project(point))
    n_full, m_full = cams[0].plucker_lines(cams[0].project(point))
    assert np.allclose(n_small, n_full, atol=1e-6) and np.allclose(m_small, m_full, atol=1e-6)
    assert keypoint_cameras(list(small), None) == list(small)


def test_a_missing_or_moved_camera_is_named():
    full = load_rig('lab4')
    with pytest.raises(KeypointError, match="no camera 'cam3'"):
        keypoint_cameras(list(full), full.subset(['cam0', 'cam1', 'cam2']))
    moved = list(full.cameras)
    pose = np.array(moved[1].camera2world)
    pose[0, 3] += 0.2
    from dataclasses import replace

    moved[1] = replace(moved[1], camera2world=pose)
    with pytest.raises(KeypointError, match="camera 'cam1' is 0.200 m from"):
        keypoint_cameras(list(full), Rig('moved', tuple(moved)))
