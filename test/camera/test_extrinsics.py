"""Extrinsic calibration with bundle adjustment on a synthetic rig (lab4) and a synthetic board."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.camera import CameraError, Rig, load_rig
from constrained_mocap_ros.camera.board import Board
from constrained_mocap_ros.camera.extrinsics import Observation, board_world_z_towards_cameras, calibrate_extrinsics
from constrained_mocap_ros.kinematics.rotations import matrix_from_rpy

BOARD = Board(8, 6, 0.05)


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1))))


def board_observations(rig: Rig, rng: np.random.Generator, n_snapshots: int, noise_px: float):
    """Board poses above the floor, face up, and the corners each camera sees (board facing it, all in image)."""
    observations, truth = [], {}
    for s in range(n_snapshots):
        pose = np.eye(4)
        pose[:3, :3] = matrix_from_rpy([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0, 2 * np.pi)]) @ np.diag([1, -1, -1])
        pose[:3, 3] = [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.6, 1.4)]
        truth[s] = pose
        points = BOARD.object_points() @ pose[:3, :3].T + pose[:3, 3]
        for cam in rig:
            px = cam.project(points)
            faces = np.dot(pose[:3, 2], cam.center - pose[:3, 3]) < 0  # board z points away from the camera
            if faces and np.all(cam.in_image(px)):
                observations.append(Observation(cam.name, s, BOARD.object_points(), px + rng.normal(0, noise_px, px.shape)))
    return observations, truth


def test_bundle_adjustment_recovers_the_rig_from_a_board() -> None:
    truth_rig = load_rig('lab4')
    rng = np.random.default_rng(0)
    observations, board2world = board_observations(truth_rig, rng, 8, noise_px=0.2)
    assert {o.camera for o in observations} == set(truth_rig.names)
    # start from a rig whose extrinsics are all wrong (identity)
    start = Rig(name='lab4', cameras=tuple(c.replace(camera2world=np.eye(4)) for c in truth_rig))
    result = calibrate_extrinsics(start, observations, anchor=0)
    assert result.rms_px < 0.35 and result.rms_px <= result.initial_rms_px  # noise 0.2 px per axis -> 0.28 px
    # bounds: camera centres within 2 cm and axes within 0.3 deg in the world of board 0 (which carries that
    # board's own pose error), camera-to-camera distances within 5 mm
    for cam in truth_rig:
        estimated = board2world[0] @ result.rig.camera(cam.name).camera2world  # world of the result = board 0
        assert np.linalg.norm(estimated[:3, 3] - cam.center) < 0.02, cam.name
        assert rotation_error_deg(estimated[:3, :3], cam.camera2world[:3, :3]) < 0.3, cam.name
    for a in truth_rig:
        for b in truth_rig:
            est = np.linalg.norm(result.rig.camera(a.name).center - result.rig.camera(b.name).center)
            assert abs(est - np.linalg.norm(a.center - b.center)) < 0.005, (a.name, b.name)
    np.testing.assert_array_equal(result.snapshot2world[0], np.eye(4))
    for s, pose in result.snapshot2world.items():
        assert np.linalg.norm((board2world[0] @ pose)[:3, 3] - board2world[s][:3, 3]) < 0.02
    # the intrinsics are kept
    for a, b in zip(start, result.rig):
        np.testing.assert_array_equal(a.K, b.K)
        np.testing.assert_array_equal(a.D, b.D)
    assert 'after bundle adjustment' in result.report()


def test_board_world_is_turned_so_that_the_cameras_are_above() -> None:
    truth_rig = load_rig('lab4')
    observations, _ = board_observations(truth_rig, np.random.default_rng(1), 4, noise_px=0.1)
    raw = calibrate_extrinsics(truth_rig, observations)
    result = board_world_z_towards_cameras(raw)
    sees_anchor = {o.camera for o in observations if o.snapshot == 0}
    assert all(raw.rig.camera(n).center[2] < 0 for n in sees_anchor)  # OpenCV's board z points away from them
    assert all(result.rig.camera(n).center[2] > 0 for n in sees_anchor)
    assert board_world_z_towards_cameras(result) == result
    assert all(np.linalg.det(c.camera2world[:3, :3]) > 0 for c in result.rig)


def test_surveyed_points_give_the_world_frame_directly() -> None:
    truth_rig = load_rig('lab4')
    rng = np.random.default_rng(2)
    world = np.column_stack([rng.uniform(-0.8, 0.8, 12), rng.uniform(-0.4, 0.4, 12), rng.uniform(0.0, 1.8, 12)])
    observations = [Observation(c.name, 0, world, c.project(world) + rng.normal(0, 0.3, (12, 2))) for c in truth_rig]
    start = Rig(name='lab4', cameras=tuple(c.replace(camera2world=np.eye(4)) for c in truth_rig))
    result = calibrate_extrinsics(start, observations)
    for cam in truth_rig:
        assert np.linalg.norm(result.rig.camera(cam.name).center - cam.center) < 0.03


def test_cameras_without_observations_or_links_are_named() -> None:
    rig = load_rig('lab4')
    observations, _ = board_observations(rig, np.random.default_rng(0), 5, noise_px=0.1)
    with pytest.raises(CameraError, match=r"camera\(s\) \['cam3'\] have no observation"):
        calibrate_extrinsics(rig, [o for o in observations if o.camera != 'cam3'])
    # every camera sees a board straight ahead, but cam0/cam1 and cam2/cam3 never see the same one
    island = []
    for cam, snapshot in zip(rig, (0, 0, 99, 99)):
        board2camera = np.eye(4)
        board2camera[:3, 3] = [-0.2, -0.1, 1.0]
        points = BOARD.object_points() @ board2camera[:3, :3].T + board2camera[:3, 3]
        island.append(Observation(cam.name, snapshot, BOARD.object_points(), cam.camera_to_pixels(points).pixels))
    with pytest.raises(CameraError, match=r"share no snapshot"):
        calibrate_extrinsics(rig, island)
    with pytest.raises(CameraError, match=r'need at least 4 points'):
        calibrate_extrinsics(rig, [observations[0]._replace(pixels=observations[0].pixels[:3], object_points=observations[0].object_points[:3])])
