"""Shared helpers of the solver tests: shipped models, constraint-consistent poses, synthetic views."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model import load_model, shipped_models
from constrained_mocap_ros.region.blas import set_blas_threads
from constrained_mocap_ros.solver import PointTargets, SolverConfig, solve_explicit
from constrained_mocap_ros.solver.problems import random_pose, ring_views, surface_samples, synthetic_correspondences

SHIPPED = shipped_models()

# The solver's normal equations are small; multi-threaded OpenBLAS on the shared 2-core machine is
# up to 60x slower on them than one thread (measured), so these tests run single-threaded.
set_blas_threads(1)


@pytest.fixture(scope='module')
def models():
    """Every shipped model, loaded once per module."""
    return {name: load_model(name) for name in SHIPPED}


def consistent_pose(model, rng: np.random.Generator, *, joint_sigma: float = 0.15) -> Pose:
    """A random pose near the model's initial pose, projected onto its constraints.

    Every iterate of the explicit solver satisfies the constraints, so a few IK iterations towards
    the random pose's own surface points are enough.
    """
    tree = model.tree
    base = model.initial_pose if model.initial_pose is not None else tree.zero_pose()
    wish = random_pose(tree, rng, around=base, joint_sigma=joint_sigma, rotation_sigma=0.05, translation_sigma=0.03)
    seg, pts = surface_samples(model, rng, 300)
    targets = PointTargets(seg, pts, tree.transform_points(wish, seg, pts))
    return solve_explicit(model, wish, targets=targets, config=SolverConfig(robust_loss='none', max_iterations=5)).pose


def views_around(model, pose: Pose, count: int = 4):
    """``count`` ring cameras 4 m around the posed model's surface centroid."""
    seg, pts = surface_samples(model, np.random.default_rng(0), 500)
    centre = model.tree.transform_points(pose, seg, pts).mean(axis=0)
    return ring_views(count, target=centre, radius=4.0, height=centre[2] + 0.5)


def observe(model, pose: Pose, rng: np.random.Generator, count: int, *, views=None, **kwargs):
    """Correspondences of ``count`` random surface points of the posed model, one camera each."""
    seg, pts = surface_samples(model, rng, count)
    views = views if views is not None else views_around(model, pose)
    corr, cam = synthetic_correspondences(model.tree, pose, seg, pts, views, rng, **kwargs)
    return corr, cam


def joint_positions(model, pose: Pose) -> np.ndarray:
    """World positions of every segment frame origin (joint centres), shape (S, 3), m."""
    return model.tree.segment_frames(pose)[:, :3, 3]


def perturbed(model, pose: Pose, rng: np.random.Generator, *, joint_sigma: float = 0.05) -> Pose:
    """A start pose near ``pose``."""
    return random_pose(model.tree, rng, around=pose, joint_sigma=joint_sigma, rotation_sigma=0.03,
                       translation_sigma=0.03)
