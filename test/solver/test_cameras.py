"""The solver on lines from the camera module: the shipped rigs and their distortion models."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.solver import Correspondences, PoseSolver
from constrained_mocap_ros.solver.problems import surface_samples

from .conftest import consistent_pose, perturbed


@pytest.mark.parametrize(('model_name', 'rig_name'), [('cyclist', 'lab4'), ('snowboarder', 'outdoor7')])
def test_exact_recovery_from_rig_pixels(models, model_name: str, rig_name: str) -> None:
    model = models[model_name]
    rig = load_rig(rig_name)
    rng = np.random.default_rng(len(rig_name))
    truth = consistent_pose(model, rng, joint_sigma=0.1)
    seg, pts = surface_samples(model, rng, 3000)
    world = model.tree.transform_points(truth, seg, pts)
    parts = []
    for cam in rig.cameras:
        pixels = cam.project(world)
        seen = np.isfinite(pixels).all(axis=1) & cam.in_image(pixels)
        n, m = cam.plucker_lines(pixels[seen])
        parts.append(Correspondences(seg[seen], pts[seen], n, m))
    corr = Correspondences.concatenate(parts)
    assert sum(len(p) > 100 for p in parts) >= 2
    result = PoseSolver(model).solve(perturbed(model, truth, rng), corr)
    assert result.converged, result.status
    # Undistortion round trips to ~1e-9 px, so the lines are exact to well below a micrometre.
    np.testing.assert_allclose(result.pose.theta, truth.theta, atol=1e-6)
    np.testing.assert_allclose(result.pose.model2world, truth.model2world, atol=1e-6)
