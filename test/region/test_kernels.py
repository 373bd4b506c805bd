"""The compiled kernels agree with the numpy reference on the same inputs (constrained_mocap_ros.kernels).

Tolerances: the kernels run the same formulas with the same rounding, so contour samples, forces
and lines agree to round-off: 1e-9 px for image quantities, 1e-12 for unit directions and moments;
the numbers of samples and forces are equal. The one exception is the silhouette fill, the
kernel's own rule instead of OpenCV's (``FILL_TOL``): the label images differ on outline pixels,
so a few contour samples differ, and whole-tracker poses agree to ``POSE_TOL_MM``.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from constrained_mocap_ros.camera import Camera
from constrained_mocap_ros.kinematics import Pose, exp_se3
from constrained_mocap_ros.region import (
    ColourDensities,
    DensityConfig,
    ForceConfig,
    RegionError,
    Tracker,
    TrackerConfig,
    build_part_table,
    contour_forces,
    lab_bins,
    render_silhouette,
)
from constrained_mocap_ros.region.forces import (SPLIT_LEVELS, UNDISTORT_CRITERIA, contour_correspondences, contour_rows,
                                                 linear_luminance, reprojected_contour_rows)
from constrained_mocap_ros.region.silhouette import _projection_args
from constrained_mocap_ros.kernels import compiled, resolve_kernels, set_cache_dir

from .conftest import render

PX_TOL = 1e-9
LINE_TOL = 1e-12
#: The compiled fill differs from cv2.fillConvexPoly on at most this share of the silhouette's area
#: (on part outlines only; 2.4 % on this fixture's small 160x120 silhouettes, 1.9 % on the 7 x VGA
#: bench frames), and at most this share of the contour samples changes with it.
FILL_TOL = 0.05
SAMPLE_TOL = 0.03
#: A tenth of the error to the truth on this fixture and 0.3 px of its 160x120 images (one pixel
#: is ~17 mm at its 3 m distance); on the 7 x VGA bench scenes both paths' MPJPE agree to 0.3 mm.
POSE_TOL_MM = 5.0
#: Log densities and their ratio (natural log units, values within +-14): the compiled smoothing
#: adds the same products in another order than BLAS, and its ratio table is libm's log of p1 / p2,
#: not numpy's log p1 - log p2.
DENSITY_TOL = 1e-12


def _poses(model, n: int, seed: int) -> list[Pose]:
    rng = np.random.default_rng(seed)
    base = model.tree.zero_pose()
    out = []
    for _ in range(n):
        m2w = exp_se3(np.concatenate([rng.normal(0, 0.05, 3), rng.normal(0, 0.03, 3)]))
        out.append(Pose(m2w @ base.model2world, base.theta + rng.normal(0, 0.3, base.theta.shape)))
    return out


def _distorted(camera: Camera) -> Camera:
    return Camera(camera.name, camera.width, camera.height, camera.K, distortion_model='plumb_bob',
                  D=np.array([-0.21, 0.05, 0.001, -0.002, 0.01]), camera2world=camera.camera2world)


def test_numba_is_what_auto_runs_here_and_names_are_checked():
    # The test environments install numba (requirements.txt, requirements-floor.txt).
    assert resolve_kernels('auto') == 'numba' and compiled('numba') and not compiled('numpy')
    with pytest.raises(RegionError, match='kernels'):
        TrackerConfig(kernels='cuda')


def _label_outline(labels: np.ndarray) -> np.ndarray:
    """Pixels with a different label in their 3x3 neighbourhood (part outlines, either side)."""
    import cv2

    box = np.ones((3, 3), np.uint8)
    return cv2.dilate(labels, box) != cv2.erode(labels, box)


def test_compiled_silhouette_agrees_with_opencv(model, cameras):
    # The compiled render takes the same hulls as cv2.convexHull (exactly: the same hull edges) and
    # its own fill: at most FILL_TOL of the area differs from cv2.fillConvexPoly, only on outlines.
    # The contour samples are then the same except where a visibility test lands on such a pixel.
    import cv2

    from constrained_mocap_ros.kernels import numba_kernels
    from constrained_mocap_ros.region.silhouette import BACKGROUND_LABEL, FILL_GROW_PX, NEAR_PLANE_M, project_vertices

    table = build_part_table(model)
    total = common = differ = area = edges = 0
    for cam in [*cameras, _distorted(cameras[0])]:
        for pose in _poses(model, 4, seed=7):
            wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
            ref = render_silhouette(cam, table, wv, spacing_px=2.5, kernels='numpy')
            out = render_silhouette(cam, table, wv, spacing_px=2.5, kernels='numba')
            assert out.roi == ref.roi and abs(out.area - ref.area) <= FILL_TOL * ref.area
            diff = out.labels != ref.labels
            assert not np.any(diff & ~_label_outline(ref.labels))
            differ += int(diff.sum())
            area += ref.area
            # Hull edges: those of cv2.convexHull on the same float32 ROI coordinates.
            pix, depth = project_vertices(cam, wv, 'numba')
            _, _, _, ea, eb, epart, _, _ = numba_kernels().silhouette_labels(
                pix, depth, table.offsets_i64, table.part_segment_i64, 8, 0, 0, cam.width, cam.height,
                BACKGROUND_LABEL, NEAR_PLANE_M, 4.0, FILL_GROW_PX)
            local = (pix - np.array(ref.roi[:2])).astype(np.float32)
            for p in range(table.n_parts):
                lo, hi = table.offsets[p], table.offsets[p + 1]
                idx = cv2.convexHull(local[lo:hi], clockwise=False, returnPoints=False).reshape(-1) + lo
                want = set(zip(idx.tolist(), np.roll(idx, -1).tolist()))
                assert set(zip(ea[epart == p].tolist(), eb[epart == p].tolist())) == want
                edges += len(want)
            # Contour samples: the common ones carry the same normals, surface points and parts.
            key = {tuple(np.round(q, 9)): i for i, q in enumerate(ref.points)}
            for j, q in enumerate(out.points):
                i = key.get(tuple(np.round(q, 9)))
                if i is None:
                    continue
                common += 1
                np.testing.assert_allclose(out.normals[j], ref.normals[i], rtol=0, atol=PX_TOL)
                np.testing.assert_allclose(out.ref_points[j], ref.ref_points[i], rtol=0, atol=LINE_TOL)
                assert out.parts[j] == ref.parts[i] and out.segments[j] == ref.segments[i]
            assert abs(out.points.shape[0] - ref.points.shape[0]) <= SAMPLE_TOL * ref.points.shape[0]
            total += ref.points.shape[0]
    assert total > 500 and edges > 100  # the comparison saw real contours
    assert differ <= FILL_TOL * area and common >= (1 - SAMPLE_TOL) * total
    # Labels-only renders are the same label images.
    wv = model.tree.transform_points(model.tree.zero_pose(), table.vertex_segment, table.vertices)
    full = render_silhouette(cameras[0], table, wv, kernels='numba')
    only = render_silhouette(cameras[0], table, wv, kernels='numba', labels_only=True)
    assert np.array_equal(full.labels, only.labels) and full.area == only.area and only.points.shape == (0, 2)


def test_contour_samples_agree_with_numpy_on_the_same_labels(model, cameras):
    # The contour sampling and visibility kernel alone, given the reference's labels and hulls.
    import cv2

    from constrained_mocap_ros.kernels import numba_kernels
    from constrained_mocap_ros.region.silhouette import BACKGROUND_LABEL, INSIDE_PX, OUTSIDE_PX, project_vertices

    table = build_part_table(model)
    total = 0
    for cam in [*cameras, _distorted(cameras[0])]:
        for pose in _poses(model, 4, seed=7):
            wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
            ref = render_silhouette(cam, table, wv, spacing_px=2.5, kernels='numpy')
            pix, _ = project_vertices(cam, wv, 'numpy')
            local = (pix - np.array(ref.roi[:2])).astype(np.float32)
            ea, eb, ep = [], [], []
            for p in np.unique(ref.labels[ref.labels != BACKGROUND_LABEL]):
                lo, hi = table.offsets[p], table.offsets[p + 1]
                idx = cv2.convexHull(local[lo:hi], clockwise=False, returnPoints=False).reshape(-1) + lo
                ea += idx.tolist()
                eb += np.roll(idx, -1).tolist()
                ep += [int(p)] * idx.shape[0]
            q, nrm, refp, part = numba_kernels().contour_samples(
                pix, table.vertices_c, np.array(ea, np.int64), np.array(eb, np.int64), np.array(ep, np.int64),
                table.n_parts, ref.labels, ref.roi[0], ref.roi[1], 2.5, cam.width, cam.height, INSIDE_PX,
                OUTSIDE_PX, BACKGROUND_LABEL)
            order = np.lexsort(ref.points.T[::-1])
            mine = np.lexsort(q.T[::-1])
            assert q.shape == ref.points.shape
            np.testing.assert_allclose(q[mine], ref.points[order], rtol=0, atol=PX_TOL)
            np.testing.assert_allclose(nrm[mine], ref.normals[order], rtol=0, atol=PX_TOL)
            np.testing.assert_allclose(refp[mine], ref.ref_points[order], rtol=0, atol=LINE_TOL)
            assert np.array_equal(part[mine], ref.parts[order])
            total += q.shape[0]
    assert total > 500


def test_forces_and_lines_agree_with_numpy(model, cameras):
    rng = np.random.default_rng(4)
    table = build_part_table(model)
    truth = model.tree.zero_pose()
    n_forces = 0
    for cam in [cameras[1], _distorted(cameras[2])]:
        img = render(model, cam, truth, rng)
        bins = lab_bins(img, DensityConfig())
        dens = ColourDensities(len(model.segments), DensityConfig())
        wv = model.tree.transform_points(truth, table.vertex_segment, table.vertices)
        dens.update(bins, (0, 0), render_silhouette(cam, table, wv), table.part_segment)
        # An offset crop origin and a pose off the truth: samples leave the crop, shifts are non-zero.
        crop = bins[5:, 3:]
        luma = linear_luminance(img)[5:, 3:]
        for pose in _poses(model, 3, seed=11):
            wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
            sil = render_silhouette(cam, table, wv, spacing_px=2.0)
            for k, level in itertools.product((3, 6), SPLIT_LEVELS):
                ref = contour_forces(sil, crop, (3, 5), dens, ForceConfig(search_samples=k, kernels='numpy', split_level=level), luma)
                out = contour_forces(sil, crop, (3, 5), dens, ForceConfig(search_samples=k, kernels='numba', split_level=level), luma)
                for name in ('shift', 'weights', 'evidence', 'shifted'):
                    np.testing.assert_allclose(getattr(out, name), getattr(ref, name), rtol=0, atol=PX_TOL, err_msg=name)
                assert np.any(np.abs(ref.shift) > 0.5)
                rows_ref = contour_correspondences(ref, cam, 'numpy')
                rows_out = contour_correspondences(out, cam, 'numba')
                np.testing.assert_allclose(rows_out.lines_n, rows_ref.lines_n, rtol=0, atol=LINE_TOL)
                np.testing.assert_allclose(rows_out.lines_m, rows_ref.lines_m, rtol=0, atol=LINE_TOL)
                np.testing.assert_array_equal(rows_out.weights, rows_ref.weights)
                # The fused call (split, undistortion, lines in one kernel) gives the same rows.
                fused, rows_fused = contour_rows(sil, crop, (3, 5), dens,
                                                 ForceConfig(search_samples=k, kernels='numba', split_level=level), cam, luma)
                np.testing.assert_allclose(fused.shifted, ref.shifted, rtol=0, atol=PX_TOL)
                np.testing.assert_allclose(rows_fused.lines_n, rows_ref.lines_n, rtol=0, atol=LINE_TOL)
                np.testing.assert_allclose(rows_fused.lines_m, rows_ref.lines_m, rtol=0, atol=LINE_TOL)
                np.testing.assert_array_equal(rows_fused.segments, rows_ref.segments)
                np.testing.assert_array_equal(rows_fused.points, rows_ref.points)
                np.testing.assert_array_equal(rows_fused.weights, rows_ref.weights)
                n_forces += ref.n
    assert n_forces > 300


def test_reposed_contour_forces_are_the_reprojected_rows(model, cameras):
    """Between renders the tracker re-poses the last render's contour samples: one compiled call
    (reprojected_contour_rows) gives the rows of re-projecting the points and calling
    contour_rows, and the numpy reference's, to round-off."""
    from dataclasses import replace

    rng = np.random.default_rng(5)
    table = build_part_table(model)
    truth = model.tree.zero_pose()
    n_forces = 0
    for cam in [cameras[0], _distorted(cameras[-1])]:
        img = render(model, cam, truth, rng)
        bins = lab_bins(img, DensityConfig())
        dens = ColourDensities(len(model.segments), DensityConfig())
        wv = model.tree.transform_points(truth, table.vertex_segment, table.vertices)
        dens.update(bins, (0, 0), render_silhouette(cam, table, wv), table.part_segment)
        crop, luma = bins[5:, 3:], linear_luminance(img)[5:, 3:]
        rendered, moved = _poses(model, 2, seed=21)
        wv = model.tree.transform_points(rendered, table.vertex_segment, table.vertices)
        sil = render_silhouette(cam, table, wv, spacing_px=2.0)
        seg2world = model.tree.segment_transforms(moved)
        world = model.tree.transform_points(moved, sil.segments, sil.ref_points)
        for level in SPLIT_LEVELS:
            cfg = ForceConfig(kernels='numba', split_level=level)
            moved_sil = replace(sil, points=cam.project_with_depth(world).pixels)
            want, want_rows = contour_rows(moved_sil, crop, (3, 5), dens, cfg, cam, luma)
            got, got_rows = reprojected_contour_rows(sil, seg2world, crop, (3, 5), dens, cfg, cam, luma)
            np.testing.assert_allclose(got.points, moved_sil.points, rtol=0, atol=PX_TOL)
            # The same arithmetic from the same kernel inputs as contour_rows (its points from the
            # compiled projection, here numpy's: equal to round-off).
            for name in ('shift', 'weights', 'evidence', 'shifted'):
                np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=0, atol=PX_TOL, err_msg=name)
            np.testing.assert_allclose(got_rows.lines_n, want_rows.lines_n, rtol=0, atol=LINE_TOL)
            np.testing.assert_allclose(got_rows.lines_m, want_rows.lines_m, rtol=0, atol=LINE_TOL)
            np.testing.assert_array_equal(got_rows.segments, want_rows.segments)
            ref = contour_forces(moved_sil, crop, (3, 5), dens, replace(cfg, kernels='numpy'), luma)
            np.testing.assert_allclose(got.shifted, ref.shifted, rtol=0, atol=PX_TOL)
            assert np.any(np.abs(got.shift) > 0.5)
            n_forces += got.n
        # The numpy path and an empty contour are left to the caller.
        assert reprojected_contour_rows(sil, seg2world, crop, (3, 5), dens, ForceConfig(kernels='numpy'), cam, luma) is None
        empty = replace(sil, points=sil.points[:0], normals=sil.normals[:0], segments=sil.segments[:0],
                        ref_points=sil.ref_points[:0])
        assert reprojected_contour_rows(empty, seg2world, crop, (3, 5), dens, ForceConfig(kernels='numba'), cam, luma) is None
    assert n_forces > 200


def test_undistortion_kernel_is_opencvs_iteration(cameras):
    from constrained_mocap_ros.kernels import numba_kernels

    rng = np.random.default_rng(8)
    base = cameras[0]
    rational = Camera(base.name, base.width, base.height, base.K, distortion_model='rational_polynomial',
                      D=[-0.3, 0.12, 0.001, -0.002, -0.02, 0.05, -0.01, 0.003])
    for cam in (base, _distorted(base), rational):
        # Points inside and well outside the image, where the iteration needs all its steps.
        px = np.column_stack([rng.uniform(-0.3, 1.3, 2000) * cam.width, rng.uniform(-0.3, 1.3, 2000) * cam.height])
        _, fx, fy, cx, cy, dist, model = _projection_args(cam)
        for criteria in (UNDISTORT_CRITERIA, (UNDISTORT_CRITERIA[0], 3, 1e-3)):
            ref = cam.undistort_pixels(px, criteria=criteria)
            got = numba_kernels().undistort_normalised(px, fx, fy, cx, cy, dist, model, criteria[1], criteria[2])
            np.testing.assert_array_equal(got, ref, err_msg=f'{cam.distortion_model} {criteria}')


def test_tracker_poses_agree_between_kernels(model, cameras):
    def truth(i: int) -> Pose:
        m2w = exp_se3(np.array([0, 0, 0.01 * i, 0.004 * i, 0, 0]))
        return Pose(m2w, np.array([0.3 * np.sin(0.1 * i), 0.2 * np.sin(0.07 * i), 0.4 * np.sin(0.13 * i)]))

    rng = np.random.default_rng(3)
    frames = [{c.name: render(model, c, truth(i), rng) for c in cameras} for i in range(6)]
    results = {}
    for kernels in ('numpy', 'numba'):
        tracker = Tracker(model, cameras, TrackerConfig(use_constraints=False, workers=0, kernels=kernels), truth(0))
        results[kernels] = [tracker.process(f, i * 10_000_000).pose for i, f in enumerate(frames)]
        tracker.close()
    pts = np.array([[0, 0, 1.0], [0.45, 0, 1.2], [0.75, 0, 1.2]])
    gap = []
    for a, b in zip(results['numpy'], results['numba']):
        pa = model.tree.transform_points(a, [0, 1, 2], pts)
        pb = model.tree.transform_points(b, [0, 1, 2], pts)
        gap.append(np.max(np.linalg.norm(pa - pb, axis=1)) * 1e3)
    err = {k: [np.max(np.linalg.norm(model.tree.transform_points(p, [0, 1, 2], pts)
                                     - model.tree.transform_points(truth(i), [0, 1, 2], pts), axis=1)) * 1e3
               for i, p in enumerate(v)] for k, v in results.items()}
    # The fill's outline pixels move the estimate by a fraction of a pixel, not its accuracy.
    assert max(gap) < POSE_TOL_MM
    assert np.mean(err['numba']) < np.mean(err['numpy']) + 1.0


def test_cache_dir_falls_back_when_the_install_is_read_only(tmp_path, monkeypatch):
    blocker = tmp_path / 'file'
    blocker.write_text('not a directory')
    # set_cache_dir writes os.environ itself: an empty value first, so monkeypatch deletes the
    # variable again at teardown (a delenv of an unset variable records nothing to restore, and
    # the leaked temporary cache made every later camera worker compile the kernels afresh).
    monkeypatch.setenv('NUMBA_CACHE_DIR', '')
    monkeypatch.delenv('NUMBA_CACHE_DIR')
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'xdg'))
    # A package directory that cannot hold a __pycache__ (as a read-only colcon install).
    chosen = set_cache_dir(blocker / 'constrained_mocap_ros' / 'region')
    assert chosen == str(tmp_path / 'xdg' / 'constrained_mocap_ros' / 'numba')
    assert (tmp_path / 'xdg' / 'constrained_mocap_ros' / 'numba').is_dir()
    import os

    assert os.environ['NUMBA_CACHE_DIR'] == chosen
    # An explicit NUMBA_CACHE_DIR is kept.
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path / 'mine'))
    assert set_cache_dir(blocker / 'x') is None


def test_colour_bins_agree_with_numpy_on_every_lab_value_and_a_crop():
    rng = np.random.default_rng(5)
    # Every 8-bit RGB corner and mid value, noise, and a non-contiguous crop (a view into a frame).
    levels = np.array([0, 1, 127, 128, 129, 254, 255], np.uint8)
    grid = np.stack(np.meshgrid(levels, levels, levels, indexing='ij'), -1).reshape(7, 49, 3)
    noise = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    for cfg in (DensityConfig(), DensityConfig(density_bins=12, l_bins=5, chroma_scale=30.0)):
        for img in (grid, noise, noise[3:40, 5:51]):
            assert np.array_equal(lab_bins(img, cfg, 'numba'), lab_bins(img, cfg, 'numpy'))


def test_linear_luminance_agrees_with_numpy_on_every_colour_and_a_crop():
    # All 2**24 RGB colours (the result depends on the colour alone), then a strided crop of a frame.
    colours = np.arange(1 << 24, dtype=np.uint32)
    every = np.stack([colours >> 16, (colours >> 8) & 255, colours & 255], -1).astype(np.uint8).reshape(4096, 4096, 3)
    crop = np.random.default_rng(6).integers(0, 256, (120, 160, 3), dtype=np.uint8)[7:101, 13:150]
    frame = np.random.default_rng(7).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    frame.flags.writeable = False  # a frame in shared memory or a message buffer
    for img in (every[:1024], every[1024:2048], every[2048:3072], every[3072:], crop, frame[2:90, 5:70]):
        out, ref = linear_luminance(img, 'numba'), linear_luminance(img, 'numpy')
        assert out.dtype == np.float32 and out.shape == img.shape[:2]
        # Bit-equal on this package's x86-64 builds; a numpy whose BLAS fuses the multiply-adds
        # would differ by the one rounding (<= 1 float32 ulp of values in [0, 1]).
        np.testing.assert_allclose(out, ref, rtol=0, atol=2.0**-23)


def test_projection_agrees_with_numpy_for_each_distortion_model(cameras):
    from constrained_mocap_ros.region.silhouette import project_vertices

    cam = cameras[0]
    rational = Camera(cam.name, cam.width, cam.height, cam.K, distortion_model='rational_polynomial',
                      D=np.array([-0.2, 0.04, 0.001, -0.002, 0.01, 0.02, -0.01, 0.003]), camera2world=cam.camera2world)
    fisheye = Camera(cam.name, cam.width, cam.height, cam.K, distortion_model='equidistant',
                     D=np.array([0.01, -0.002, 0.001, 0.0]), camera2world=cam.camera2world)
    rng = np.random.default_rng(8)
    centre = cam.camera2world[:3, 3]
    # Points all around the camera: in front, behind and on its image plane.
    pts = centre + rng.normal(0, 2.0, (400, 3))
    pts[0] = centre
    for camera in (cam, _distorted(cam), rational, fisheye):
        ref = camera.project_with_depth(pts)
        pix, depth = project_vertices(camera, pts, 'numba')
        np.testing.assert_allclose(depth, ref.depth, rtol=0, atol=1e-12)
        assert np.array_equal(np.isnan(pix), np.isnan(ref.pixels)) and np.isnan(pix).any()
        np.testing.assert_allclose(pix, ref.pixels, rtol=1e-12, atol=PX_TOL)


def test_camera_view_box_is_the_inside_test_and_the_projected_box(model, cameras):
    # The frame's crop: the box of the parts in front and the camera-inside test, one compiled pass
    # (camera_group._view_box) against their numpy forms, over poses that put the model in view,
    # partly and wholly behind the camera, around the camera and off the image; with an occluder.
    from constrained_mocap_ros.kernels import numba_kernels
    from constrained_mocap_ros.region.camera_group import _inside_reason
    from constrained_mocap_ros.region.silhouette import NEAR_PLANE_M, projected_bbox

    table = build_part_table(model)
    body = table.part_segment >= 0
    occluded = type(table)(**{**vars(table), 'part_segment': np.where(np.arange(table.n_parts) == 0, -1, table.part_segment),
                              'vertex_segment': np.where(table.vertex_part == 0, -1, table.vertex_segment)})
    rng = np.random.default_rng(41)
    seen = {'box': 0, 'none': 0, 'inside': 0}
    for cam in (cameras[0], _distorted(cameras[1])):
        centre = cam.camera2world[:3, 3]
        for k, pose in enumerate(_poses(model, 24, 9)):
            wv = table.posed_vertices(model.tree.segment_transforms(pose), 'numpy')
            if k % 4 == 1:  # around the camera: the model moved onto it
                wv = wv - wv[body[table.vertex_part]].mean(axis=0) + centre + rng.normal(0, 0.02, 3)
            elif k % 4 == 2:  # behind it or far to the side
                wv = wv + (centre - wv.mean(axis=0)) * rng.uniform(1.5, 3.0) + rng.normal(0, 1.0, 3)
            for tab in (table, occluded):
                inside, nearest, status, x0, y0, w, h = numba_kernels().camera_view_box(
                    np.ascontiguousarray(wv), *_projection_args(cam), tab.offsets_i64, tab.part_segment_i64,
                    NEAR_PLANE_M, cam.width, cam.height)
                assert bool(inside) == bool(_inside_reason(cam, tab, wv))
                want = projected_bbox(cam, tab, wv, 'numpy')
                assert (tuple(int(v) for v in (x0, y0, w, h)) if status else None) == want
                seen['inside' if inside else ('box' if want else 'none')] += 1
                if inside:
                    local = wv[tab.vertex_segment >= 0] @ cam.world2camera[:3, :3].T + cam.world2camera[:3, 3]
                    assert nearest == pytest.approx(np.linalg.norm(local, axis=1).min(), abs=1e-12)
    assert min(seen.values()) > 0, seen


def test_region_energy_sum_agrees_with_numpy(model, cameras):
    from constrained_mocap_ros.kernels import numba_kernels

    rng = np.random.default_rng(8)
    table = build_part_table(model)
    truth = model.tree.zero_pose()
    seg_lut = np.full(256, -1, np.int64)
    seg_lut[: table.n_parts] = table.part_segment
    checked = 0
    for cam in cameras:
        bins = lab_bins(render(model, cam, truth, rng), DensityConfig(), 'numba')
        dens = ColourDensities(len(model.segments), DensityConfig())
        wv = model.tree.transform_points(truth, table.vertex_segment, table.vertices)
        dens.update(bins, (0, 0), render_silhouette(cam, table, wv), table.part_segment)
        crop, (ox, oy) = bins[4:, 2:], (2, 4)
        for pose in _poses(model, 3, seed=12):
            wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
            sil = render_silhouette(cam, table, wv, clip_roi=(ox, oy, crop.shape[1], crop.shape[0]), labels_only=True)
            x0, y0, w, h = sil.roi
            seg = seg_lut[sil.labels]
            inside = seg >= 0
            want = float(dens.clipped_log_ratio(seg[inside], crop[y0 - oy:y0 - oy + h, x0 - ox:x0 - ox + w][inside]).sum())
            got = numba_kernels().region_log_ratio_sum(sil.labels, seg_lut, crop, x0 - ox, y0 - oy, *dens.ratio_lookup_args())
            assert got == pytest.approx(want, rel=1e-12, abs=1e-9) and inside.sum() > 100
            checked += 1
    assert checked == 3 * len(cameras)


def test_region_energy_with_kept_hulls_is_the_fresh_render(model, cameras):
    # The limb search's energies: each camera keeps its parts' hulls between the energies of a
    # frame while a part does not move. A sequence like the search's (one joint at a time, back
    # and forth, the root moved so the ROI's origin changes, the crop clipping the model) gives
    # the labels and energies of a fresh render at every pose, and a new frame starts afresh.
    from constrained_mocap_ros.region.camera_group import CameraGroup, GroupSettings

    rng = np.random.default_rng(12)
    table = build_part_table(model)
    truth = model.tree.zero_pose()
    group = CameraGroup(cameras, table, len(model.segments), GroupSettings(
        DensityConfig(), contour_spacing_px=4.0, roi_margin_px=6, band_px=8, density_level=0, kernels='numba'))
    images = {c.name: render(model, c, truth, rng) for c in cameras}
    poses = [truth]
    for j in (0, 0, 2, 1, 2):
        for d in (0.2, -0.2, 0.0):
            theta = poses[-1].theta.copy()
            theta[j] += d
            poses.append(Pose(poses[-1].model2world, theta))
    shifted = truth.model2world.copy()
    shifted[:3, 3] += (0.07, 0.0, -0.05)
    poses += [Pose(shifted, truth.theta), Pose(shifted, poses[3].theta), truth]
    kept_parts = 0
    for search_scale in (1.0, 0.2):  # the second frame's crop is tight: the ROI is clipped
        group.prepare(images, model.tree.segment_transforms(truth), 1, search_scale)
        assert group._hulls == {} and group._energy_motion is None
        group.update_densities(model.tree.segment_transforms(truth), None)
        for pose in poses:
            seg2world = model.tree.segment_transforms(pose)
            kept_parts += sum(int(h.ok.sum()) for h in group._hulls.values())
            got = group.region_energy(seg2world)
            state = (group._hulls, group._energy_motion)
            group._hulls, group._energy_motion = {}, None
            assert group.region_energy(seg2world) == got  # every projection and hull afresh
            group._hulls, group._energy_motion = state
            wv = table.posed_vertices(seg2world, 'numba')
            for name, per_level in group._views.items():
                view = per_level[0]
                still = np.zeros(table.n_parts, bool)
                area, origin, labels = group._energy_labels(name, view, wv, still)  # everything kept
                sil = render_silhouette(view.camera, table, wv, clip_roi=view.crop, labels_only=True, kernels='numba')
                assert area == sil.area and (not area or (origin == sil.roi[:2] and np.array_equal(labels, sil.labels)))
    assert kept_parts > 0


def test_ratio_entries_are_made_where_looked_up_and_equal_the_whole_table(model, cameras):
    from constrained_mocap_ros.kernels import numba_kernels
    from constrained_mocap_ros.region.densities import LOG_RATIO_CLIP

    rng = np.random.default_rng(9)
    table = build_part_table(model)
    cam = cameras[1]
    truth = model.tree.zero_pose()
    bins = lab_bins(render(model, cam, truth, rng), DensityConfig(), 'numba')
    wv = model.tree.transform_points(truth, table.vertex_segment, table.vertices)
    dens = ColourDensities(len(model.segments), DensityConfig())
    for _ in range(2):  # the first update and a blend
        dens.update(bins, (0, 0), render_silhouette(cam, table, wv), table.part_segment, kernels='numba')
    lazy, p1, p2, w1, w2, clip = dens.ratio_lookup_args()
    assert clip == LOG_RATIO_CLIP
    whole = numba_kernels().density_ratio_table(p1, p2, w1, w2, clip)
    # The update made the entries of the bins it counted (each segment's own colours and its
    # background's), and those are the whole table's, bit for bit.
    counted = ~np.isnan(lazy)
    in_crop = np.zeros(whole.shape[1], bool)
    in_crop[np.unique(bins)] = True
    assert 0 < counted.sum() < 0.1 * counted.size and not counted[:, ~in_crop].any()
    np.testing.assert_array_equal(lazy[counted], whole[counted])
    pose = _poses(model, 1, seed=13)[0]
    sil = render_silhouette(cam, table, model.tree.transform_points(pose, table.vertex_segment, table.vertices))
    ref = contour_forces(sil, bins, (0, 0), dens, ForceConfig(kernels='numba'))
    made = ~np.isnan(lazy)
    # Then what the forces looked up, and those entries are the whole table's too.
    assert counted.sum() < made.sum() < 0.2 * made.size and made[counted].all()
    np.testing.assert_array_equal(lazy[made], whole[made])
    # The forces are the same with the table made in full first; so is the table asked for.
    full = ColourDensities(len(model.segments), DensityConfig())
    for _ in range(2):
        full.update(bins, (0, 0), render_silhouette(cam, table, wv), table.part_segment, kernels='numba')
    np.testing.assert_array_equal(full.clipped_ratio_table, whole)
    again = contour_forces(sil, bins, (0, 0), full, ForceConfig(kernels='numba'))
    np.testing.assert_array_equal(again.shifted, ref.shifted)
    np.testing.assert_array_equal(dens.clipped_ratio_table, whole)


def test_density_update_counts_agree_with_numpy(model, cameras):
    # The same integer counts, so the same tables; with an occluder part, a trusted subset,
    # a crop offset and a half-resolution scale (narrower band).
    table = build_part_table(model)
    rng = np.random.default_rng(9)
    truth = model.tree.zero_pose()
    updated = 0
    for cam in cameras:
        bins = lab_bins(render(model, cam, truth, rng), DensityConfig(), 'numba')
        dens = {k: ColourDensities(len(model.segments), DensityConfig()) for k in ('numpy', 'numba')}
        part_segment = table.part_segment.copy()
        part_segment[-1] = -1  # the last part counts as an occluder: neither object nor background
        for i, pose in enumerate([truth, *_poses(model, 3, seed=13)]):
            wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
            sil = render_silhouette(cam, table, wv, labels_only=True)
            trusted = None if i < 2 else np.array([True, False, True])
            for kernels, d in dens.items():
                d.update(bins[3:, 1:], (1, 3), sil, part_segment, 1.0 if i != 3 else 0.5, trusted=trusted, kernels=kernels)
            assert dens['numba'].updates == dens['numpy'].updates
            # The same counts; the smoothing, blend and logs agree to round-off (DENSITY_TOL).
            for name in ('log_p1', 'log_p2', 'clipped_ratio_table'):
                np.testing.assert_allclose(getattr(dens['numba'], name), getattr(dens['numpy'], name), rtol=0, atol=DENSITY_TOL)
            updated += dens['numpy'].updates > 0
    assert updated == 4 * len(cameras)


def test_posed_vertices_agree_with_numpy(model):
    """The compiled vertex posing is numpy's per-block matmul (the same fused products as its BLAS:
    bit-equal on x86-64 with FMA, round-off elsewhere)."""
    table = build_part_table(model)
    for pose in _poses(model, 4, seed=31):
        seg2world = model.tree.segment_transforms(pose)
        want = table.posed_vertices(seg2world)
        got = table.posed_vertices(seg2world, kernels='numba')
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # The kernel does not check indices: too few segment motions are refused before it runs.
    with pytest.raises(RegionError, match='seg2world'):
        table.posed_vertices(np.zeros((1, 4, 4)), kernels='numba')


def test_point_transform_agrees_with_the_tree(model):
    from constrained_mocap_ros.kernels import numba_kernels

    rng = np.random.default_rng(14)
    for pose in _poses(model, 3, seed=15):
        seg = rng.integers(0, len(model.segments), 200)
        pts = rng.normal(0, 0.3, (200, 3))
        want = model.tree.transform_points(pose, seg, pts)
        got = numba_kernels().transform_points(model.tree.segment_transforms(pose), seg.astype(np.int64), pts)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_histogram_smoothing_agrees_with_numpy_on_sparse_and_dense_tables():
    # Unequal axes (L 5, a/b 12) catch an axis mix-up; sparse rows take the kernel's zero-skipping
    # path, a dense and an all-zero row the others; two widths of the Gaussian.
    from constrained_mocap_ros.kernels import numba_kernels
    from constrained_mocap_ros.region.densities import DENSITY_FLOOR, _smooth, _smoothing_matrix

    rng = np.random.default_rng(16)
    for shape in ((5, 12, 12), (16, 16, 16)):
        n = int(np.prod(shape))
        hist = rng.poisson(0.05, (4, n)).astype(np.float64)
        hist[1] = rng.poisson(20.0, n)
        hist[2] = 0.0
        for sigma in (0.6, 1.5):
            want = _smooth(hist.copy(), shape, sigma)
            mats = [np.array(_smoothing_matrix(k, sigma)) for k in shape]
            got = numba_kernels().smooth_histograms(hist, *shape, *mats, DENSITY_FLOOR)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
            np.testing.assert_allclose(got.sum(axis=1), 1.0, rtol=1e-12)


def _gift_wrapping(x, y):
    """The gift wrapping (Jarvis' march) the compiled hull replaced, as plain Python: from the
    leftmost point (lowest y among equals), each next vertex the most clockwise point (of
    collinear ones the farthest, of repeated ones the first), until back at the start."""
    n = len(x)
    start = 0
    for i in range(1, n):
        if x[i] < x[start] or (x[i] == x[start] and y[i] < y[start]):
            start = i
    out, p = [], start
    while len(out) < n:
        out.append(p)
        q = -1
        for i in range(n):
            if x[i] == x[p] and y[i] == y[p]:
                continue
            if q < 0:
                q = i
                continue
            c = (x[q] - x[p]) * (y[i] - y[p]) - (y[q] - y[p]) * (x[i] - x[p])
            if c < 0 or (c == 0 and (x[i] - x[p]) ** 2 + (y[i] - y[p]) ** 2 > (x[q] - x[p]) ** 2 + (y[q] - y[p]) ** 2):
                q = i
        if q < 0 or q == start:
            break
        p = q
    return out


def test_density_totals_are_numpys_pairwise_sums():
    """The smoothing normalises each row by numpy's own sum of it (pairwise summation), bit for bit."""
    from constrained_mocap_ros.kernels.numba_densities import _pairwise_sum

    rng = np.random.default_rng(8)
    for n in [*range(0, 140), 255, 256, 1000, 4096, 4099]:
        a = rng.normal(size=(2, n)) * 10.0 ** rng.uniform(-6, 6, (2, n))
        want = a.sum(axis=1)
        assert [_pairwise_sum(a[0]), _pairwise_sum(a[1])] == [want[0], want[1]], n


def test_convex_hull_is_the_gift_wrapping_on_parts_and_degenerate_sets(model, cameras):
    """The compiled hull (monotone chain) gives the march's indices in its order: on the fixture's
    parts in every camera and on random, collinear, gridded and repeated points (float32 values,
    as the silhouette passes them)."""
    from constrained_mocap_ros.kernels import numba_silhouette

    def check(x, y):
        x = np.ascontiguousarray(x, np.float32).astype(np.float64)
        y = np.ascontiguousarray(y, np.float32).astype(np.float64)
        out = np.empty(2 * len(x) + 1, np.int64)
        m = numba_silhouette._convex_hull(x, y, 0, len(x), out)
        assert out[:m].tolist() == _gift_wrapping(x, y)

    rng = np.random.default_rng(40)
    for trial in range(400):
        k = int(rng.integers(1, 40))
        kind = trial % 4
        if kind == 0:
            check(rng.normal(size=k) * 50, rng.normal(size=k) * 50)
        elif kind == 1:
            check(rng.integers(0, 5, k), rng.integers(0, 5, k))
        elif kind == 2:
            t = rng.uniform(0, 1, k)
            check(3 + 7 * t, 2 + 5 * t)
        else:
            a = rng.uniform(0, 2 * np.pi, k)
            check(np.r_[40 * np.cos(a), 40 * np.cos(a[:3])], np.r_[20 * np.sin(a), 20 * np.sin(a[:3])])
    table = build_part_table(model)
    for pose in _poses(model, 3, seed=41):
        wv = table.posed_vertices(model.tree.segment_transforms(pose))
        for cam in cameras:
            pix = cam.project(wv)
            for p in range(table.n_parts):
                lo, hi = table.offsets[p], table.offsets[p + 1]
                check(pix[lo:hi, 0] - np.floor(pix[:, 0].min()), pix[lo:hi, 1] - np.floor(pix[:, 1].min()))
