"""Product-of-exponentials forward kinematics and the pose-increment Jacobian."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import (
    Joint,
    KinematicTree,
    KinematicsError,
    Pose,
    exp_se3,
    joint_twist,
)


def _arm() -> KinematicTree:
    """Root, upper arm (2 joints at the shoulder), forearm (elbow), and a side branch."""
    return KinematicTree(
        ['torso', 'upper', 'fore', 'side'],
        [-1, 0, 1, 0],
        [
            Joint('shoulder_y', 1, (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
            Joint('shoulder_x', 1, (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
            Joint('elbow', 2, (0.0, 1.0, 0.0), (0.3, 0.0, 1.0)),
            Joint('side', 3, (0.0, 0.0, 1.0), (0.0, 0.2, 0.8)),
        ],
    )


def _random_pose(tree: KinematicTree, rng: np.random.Generator) -> Pose:
    return Pose(exp_se3(rng.normal(size=6) * 0.5), rng.uniform(-1.0, 1.0, tree.n_joints))


def test_forward_kinematics_is_product_of_exponentials() -> None:
    tree = _arm()
    rng = np.random.default_rng(0)
    pose = _random_pose(tree, rng)
    x = np.array([0.5, 0.05, 1.0])  # a point on the forearm
    t = pose.theta
    expected = (
        pose.model2world
        @ exp_se3(joint_twist((0, 1, 0), (0, 0, 1)) * t[0])
        @ exp_se3(joint_twist((1, 0, 0), (0, 0, 1)) * t[1])
        @ exp_se3(joint_twist((0, 1, 0), (0.3, 0, 1)) * t[2])
        @ np.append(x, 1.0)
    )
    np.testing.assert_allclose(tree.transform_points(pose, [2], [x])[0], expected[:3], atol=1e-12)
    # The side branch does not depend on the arm's joints.
    moved = Pose(pose.model2world, t + np.array([0.3, 0.3, 0.3, 0.0]))
    np.testing.assert_allclose(
        tree.transform_points(moved, [3], [[0.1, 0.2, 0.8]]),
        tree.transform_points(pose, [3], [[0.1, 0.2, 0.8]]),
    )


@pytest.mark.parametrize('name', ['cyclist', 'snowboarder', 'human'])
def test_batched_forward_kinematics_is_each_segments_chain_of_exponentials(name) -> None:
    """The tree multiplies all joints of one depth at once, with a closed-form revolute exponential;
    every segment's and joint's motion must still be the chain of ``exp_se3`` along its path, also
    for an axis that is unit length only within the loader's tolerance."""
    from constrained_mocap_ros.model import load_model

    tree = load_model(name).tree
    rng = np.random.default_rng(2)
    for _ in range(5):
        pose = Pose(exp_se3(rng.normal(size=6)), rng.uniform(-np.pi, np.pi, tree.n_joints))
        seg = tree.segment_transforms(pose)
        _, points = tree.world_joint_axes(pose)
        for s in range(1, len(tree.segment_names)):
            chain, expected = [], np.eye(4)
            node = s
            while node > 0:
                chain = list(tree.segment_joints[node]) + chain
                node = tree.parents[node]
            expected = pose.model2world.copy()
            for j in chain:
                expected = expected @ exp_se3(tree.twists[j] * pose.theta[j])
                np.testing.assert_allclose(points[j], expected[:3, :3] @ tree.points[j] + expected[:3, 3], atol=1e-12)
            np.testing.assert_allclose(seg[s], expected, atol=1e-12)
    skewed = KinematicTree(['a', 'b'], [-1, 0], [Joint('j', 1, (0.0, 0.6, 0.8 + 5e-7), (0.1, 0.2, 0.3))])
    pose = Pose(np.eye(4), np.array([2.0]))
    np.testing.assert_allclose(skewed.segment_transforms(pose)[1], exp_se3(skewed.twists[0] * 2.0), atol=1e-12)


def test_point_jacobian_matches_finite_differences() -> None:
    tree = _arm()
    rng = np.random.default_rng(1)
    pose = _random_pose(tree, rng)
    segs = rng.integers(0, 4, size=50)
    ref = rng.normal(size=(50, 3))
    world = tree.transform_points(pose, segs, ref)
    jac = tree.point_jacobian(pose, segs, world)
    eps = 1e-6
    for k in range(tree.n_dof):
        step = np.zeros(tree.n_dof)
        step[k] = eps
        plus = tree.transform_points(tree.apply_increment(pose, step), segs, ref)
        minus = tree.transform_points(tree.apply_increment(pose, -step), segs, ref)
        np.testing.assert_allclose(jac[:, :, k], (plus - minus) / (2 * eps), atol=1e-7)


def test_segment_frames_sit_at_joint_points() -> None:
    tree = _arm()
    pose = _random_pose(tree, np.random.default_rng(2))
    frames = tree.segment_frames(pose)
    axes, points = tree.world_joint_axes(pose)
    np.testing.assert_allclose(frames[2, :3, 3], points[2], atol=1e-12)
    np.testing.assert_allclose(frames[2, :3, :3] @ [0.0, 1.0, 0.0], axes[2], atol=1e-12)


def test_increment_clamps_joint_limits_on_request() -> None:
    tree = KinematicTree(['a', 'b'], [-1, 0], [Joint('j', 1, (0, 0, 1), (0, 0, 0), -0.5, 0.5)])
    pose = tree.apply_increment(tree.zero_pose(), np.r_[np.zeros(6), 2.0], clamp_limits=True)
    assert pose.theta[0] == 0.5


@pytest.mark.parametrize(
    ('parents', 'joints', 'message'),
    [
        ([-1, 1], [], 'parent index'),
        ([-1, -1], [], 'only root'),
        ([-1, 0], [Joint('j', 1, (0, 0, 2), (0, 0, 0))], 'unit length'),
    ],
)
def test_malformed_trees_are_rejected(parents, joints, message) -> None:
    with pytest.raises(KinematicsError, match=message):
        KinematicTree(['a', 'b'], parents, joints)
