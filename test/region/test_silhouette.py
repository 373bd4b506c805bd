from __future__ import annotations

import numpy as np

from constrained_mocap_ros.region import BACKGROUND_LABEL, build_part_table, render_silhouette

from .conftest import render


def _reference_mask(img: np.ndarray) -> np.ndarray:
    return (img != (90, 110, 90)).any(2) & (img != (120, 120, 70)).any(2)


def test_silhouette_matches_triangle_fill_and_normals_point_out(model, cameras):
    table = build_part_table(model)
    pose = model.tree.zero_pose()
    pose = type(pose)(pose.model2world, np.array([0.3, -0.2, 0.5]))
    wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
    for cam in cameras:
        ref = _reference_mask(render(model, cam, pose))
        sil = render_silhouette(cam, table, wv, spacing_px=2.0)
        full = sil.full_mask(cam.width, cam.height) > 0
        # Hulls of the vertices equal the filled triangles up to boundary pixels.
        assert (full ^ ref).sum() < 0.15 * ref.sum()
        assert sil.area == full.sum() and sil.points.shape[0] > 30
        out = np.round(sil.points + 2.5 * sil.normals).astype(int)
        inn = np.round(sil.points - 2.5 * sil.normals).astype(int)
        ok = (out[:, 0] >= 0) & (out[:, 0] < cam.width) & (out[:, 1] >= 0) & (out[:, 1] < cam.height)
        assert 1 - ref[out[ok, 1], out[ok, 0]].mean() > 0.95
        assert ref[inn[:, 1], inn[:, 0]].mean() > 0.9
        # Contour samples are projections of their surface points.
        world = model.tree.transform_points(pose, sil.segments, sil.ref_points)
        assert np.abs(cam.project(world) - sil.points).max() < 0.1
        np.testing.assert_allclose(np.linalg.norm(sil.normals, axis=1), 1.0)


def test_occluded_and_interior_contours_are_dropped(model, cameras):
    table = build_part_table(model)
    pose = model.tree.zero_pose()
    wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
    sil = render_silhouette(cameras[1], table, wv, spacing_px=1.0)
    x0, y0, _, _ = sil.roi
    loc = np.round(sil.points - 1.5 * sil.normals).astype(int) - [x0, y0]
    # Every kept sample's inner neighbour belongs to the sample's own part (not hidden).
    assert np.all(sil.labels[loc[:, 1], loc[:, 0]] == sil.parts)
    out = np.round(sil.points + 1.5 * sil.normals).astype(int) - [x0, y0]
    assert np.all(sil.labels[out[:, 1], out[:, 0]] == BACKGROUND_LABEL)


def test_model_behind_camera_gives_empty_silhouette(model, cameras):
    table = build_part_table(model)
    cam = cameras[0]
    pose = model.tree.zero_pose()
    m2w = np.eye(4)
    m2w[:3, 3] = cam.center - 5.0 * cam.optical_axis  # behind the camera
    m2w[:3, 3] -= [0.3, 0, 1.1]
    pose = type(pose)(m2w, pose.theta)
    wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
    sil = render_silhouette(cam, table, wv)
    assert sil.area == 0 and sil.points.shape == (0, 2)


def test_world_object_occludes_model_contours(model, cameras):
    from dataclasses import replace

    from constrained_mocap_ros.model.types import Segment

    from .conftest import ellipsoid

    cam = cameras[1]
    # A big ellipsoid between the camera and the forearm.
    centre = 0.5 * (cam.center + np.array([0.6, 0.0, 1.2]))
    blocker = Segment('pillar', None, (ellipsoid(centre, [0.05, 0.05, 0.4]),))
    occluded = replace(model, world_objects=(blocker,))
    pose = model.tree.zero_pose()
    free = build_part_table(model)
    table = build_part_table(occluded, include_world_objects=True)
    assert table.n_parts == free.n_parts + 1 and table.part_segment[-1] == -1
    wv_free = free.posed_vertices(model.tree.segment_transforms(pose))
    wv = table.posed_vertices(model.tree.segment_transforms(pose))
    np.testing.assert_allclose(wv[-table.vertices.shape[0] + free.vertices.shape[0]:], table.vertices[free.vertices.shape[0]:])
    a = render_silhouette(cam, free, wv_free, spacing_px=1.0)
    b = render_silhouette(cam, table, wv, spacing_px=1.0)
    assert b.points.shape[0] < a.points.shape[0]
    assert b.area < a.area and b.mask.sum() == b.area
    assert set(b.segments) <= {0, 1, 2}


def test_tracker_undistortion_criteria_match_the_exact_rays(cameras):
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.region.forces import UNDISTORT_CRITERIA

    rng = np.random.default_rng(8)
    for cam in [cameras[0], *load_rig('outdoor7')]:
        px = rng.uniform([0, 0], [cam.width, cam.height], (50, 2))
        n, m = cam.plucker_lines(px, criteria=UNDISTORT_CRITERIA)
        n2, m2 = cam.plucker_lines(px)
        np.testing.assert_allclose(n, n2, atol=1e-9)
        np.testing.assert_allclose(m, m2, atol=1e-8)
