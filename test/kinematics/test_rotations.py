"""Rotation conventions: rpy is Rz Ry Rx (URDF), quaternions are (x, y, z, w) (ROS)."""
from __future__ import annotations

import math
import warnings

import numpy as np

from constrained_mocap_ros.kinematics.rotations import (
    matrix_from_quaternion,
    matrix_from_rpy,
    matrix_taking_z_to,
    quaternion_from_matrix,
    rpy_from_matrix,
)


def _rz_ry_rx(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def test_rpy_is_yaw_pitch_roll_product_and_round_trips() -> None:
    rng = np.random.default_rng(3)
    rpy = rng.uniform([-3, -1.5, -3], [3, 1.5, 3], size=(20, 3))
    mats = matrix_from_rpy(rpy)
    assert mats.shape == (20, 3, 3)
    for angles, mat in zip(rpy, mats):
        np.testing.assert_allclose(mat, _rz_ry_rx(*angles), atol=1e-12)
    np.testing.assert_allclose(rpy_from_matrix(mats), rpy, atol=1e-9)
    assert matrix_from_rpy([0.1, 0.2, 0.3]).shape == (3, 3)


def test_rpy_at_gimbal_lock_gives_the_same_matrix_without_a_warning() -> None:
    # A cylinder along +x (URDF export): pitch pi/2, where roll and yaw are not separable.
    rot = matrix_taking_z_to([1.0, 0.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        rpy = rpy_from_matrix(rot)
    np.testing.assert_allclose(rpy[1], math.pi / 2, atol=1e-9)
    np.testing.assert_allclose(matrix_from_rpy(rpy), rot, atol=1e-12)


def test_quaternion_is_ros_order_with_nonnegative_w() -> None:
    # A quarter turn about z: (0, 0, sin 45, cos 45) in (x, y, z, w).
    rot = _rz_ry_rx(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(quaternion_from_matrix(rot), [0, 0, math.sqrt(0.5), math.sqrt(0.5)], atol=1e-12)
    rng = np.random.default_rng(4)
    mats = matrix_from_rpy(rng.uniform(-3, 3, size=(10, 3)))
    quats = quaternion_from_matrix(mats)
    assert np.all(quats[:, 3] >= 0)
    np.testing.assert_allclose(matrix_from_quaternion(quats), mats, atol=1e-12)
    # Not normalised on input: still a rotation.
    np.testing.assert_allclose(matrix_from_quaternion([0, 0, 2.0, 2.0]), rot, atol=1e-12)


def test_matrix_taking_z_to() -> None:
    for d in ([1, 0, 0], [0, -2, 0], [1, 2, 3], [0, 0, 5], [0, 0, -1]):
        rot = matrix_taking_z_to(d)
        np.testing.assert_allclose(rot @ [0, 0, 1], np.asarray(d) / np.linalg.norm(d), atol=1e-12)
        np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(rot) > 0


def test_read_only_inputs_are_accepted() -> None:
    """The kinematic tree hands out read-only cached transforms; SciPy 1.11 refuses those as is."""
    rot = matrix_from_rpy([0.1, -0.2, 0.3])
    rot.setflags(write=False)
    quat = quaternion_from_matrix(rot)
    quat.setflags(write=False)
    rpy = np.array([0.1, -0.2, 0.3])
    rpy.setflags(write=False)
    np.testing.assert_allclose(matrix_from_quaternion(quat), rot, atol=1e-12)
    np.testing.assert_allclose(rpy_from_matrix(rot), rpy, atol=1e-12)
    np.testing.assert_allclose(matrix_from_rpy(rpy), rot, atol=1e-12)
