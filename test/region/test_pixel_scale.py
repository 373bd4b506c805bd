"""Pixel settings given at a reference focal length mean the same in every camera."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.region import TrackerConfig, build_part_table
from constrained_mocap_ros.region.camera_group import CameraGroup
from constrained_mocap_ros.region.densities import DensityConfig
from constrained_mocap_ros.region.pixel_scale import (
    camera_pixel_scale,
    prior_weight_factor,
    scaled_density_config,
    scaled_search_samples,
    scaled_spacing_px,
)

from .conftest import make_cameras, render


def test_pixel_scale_is_the_focal_ratio_and_off_at_zero():
    assert camera_pixel_scale(230.0, 460.0) == 0.5
    assert camera_pixel_scale(920.0, 460.0) == 2.0
    assert camera_pixel_scale(230.0, 0.0) == 1.0
    # The shipped rigs at 640x480 (fx 454-467 px) keep exactly the tuned values.
    assert camera_pixel_scale(454.2, 460.0) == camera_pixel_scale(467.3, 460.0) == 1.0
    half = scaled_density_config(DensityConfig(), 0.5)
    # Lengths scale with the focal length, the minimum pixel count with its square.
    assert (half.band_px, half.boundary_px, half.min_segment_pixels) == (10, 1, 10)
    # A quarter of the pixels per segment: half the chroma bins on each of a and b, L kept.
    assert (half.density_bins, half.l_bins) == (8, 16)
    assert scaled_density_config(DensityConfig(), 0.125).density_bins == 4
    assert scaled_density_config(DensityConfig(), 1.0) == DensityConfig()


def _samples_per_segment(model, width, reference_focal_px):
    cams = make_cameras(width, width * 3 // 4)[1:2]
    pose = model.tree.zero_pose()
    cfg = TrackerConfig(reference_focal_px=reference_focal_px, workers=0)
    group = CameraGroup(cams, build_part_table(model), len(model.segments), cfg.group_settings())
    seg2world = model.tree.segment_transforms(pose)
    group.prepare({cams[0].name: render(model, cams[0], pose, np.random.default_rng(3))}, seg2world, 1, 1.0)
    (out,) = group.forces(0, seg2world, True, cfg.force_config())
    return np.bincount(out.forces.segments, minlength=len(model.segments)), group


def test_a_half_size_camera_gets_twice_the_contour_samples_per_segment(model):
    """Each sample's shift is read from whole pixels, which are twice as large on the body in a
    half-size camera: it gives every segment twice the contour samples of the reference camera
    (1.25 px instead of 5 px apart), which average the coarser shifts down."""
    # make_cameras' focal length is 1.1 x width: the reference is the 320 px camera.
    full, _ = _samples_per_segment(model, 320, 352.0)
    half, group = _samples_per_segment(model, 160, 352.0)
    assert group.pixel_scale == {'cam1': 0.5}
    assert group.densities['cam1'].config.band_px == 10
    # (Short hull edges get a sample each at any spacing: a little under twice.)
    assert np.all(half > 1.4 * full) and 1.5 * full.sum() < half.sum() < 2.2 * full.sum()
    # Without scaling, the same spacing in pixels gives the half-size camera about half the samples.
    unscaled, _ = _samples_per_segment(model, 160, 0.0)
    assert unscaled.sum() < 0.7 * full.sum()
    # At and above the reference the spacing follows the image; never below one pixel.
    assert scaled_spacing_px(5.0, 1.0) == 5.0 and scaled_spacing_px(5.0, 2.0) == 10.0
    assert scaled_spacing_px(5.0, 0.5) == 1.25 and scaled_spacing_px(5.0, 0.25) == 1.0


def test_a_half_size_camera_bins_its_images_for_its_own_coarser_density(model):
    _, group = _samples_per_segment(model, 160, 352.0)
    dens = group.densities['cam1']
    assert dens.config.density_bins == 8 and dens.n_bins == 16 * 8 * 8
    # The view's bin image indexes that camera's table (binned with the 16-bin reference settings,
    # indices would run past its 1024 bins).
    (view,) = group._views['cam1']
    assert 0 <= view.bins.min() and view.bins.max() < dens.n_bins
    assert dens.ready and dens.clipped_ratio_table.shape == (group.n_segments + 1, dens.n_bins)
    full, ref_group = _samples_per_segment(model, 320, 352.0)
    assert ref_group.densities['cam1'].n_bins == 16 * 16 * 16


def _max_shift(model, width, reference_focal_px):
    """Largest |shift| of one camera's forces when the model is rendered 0.3 m beside the image's person."""
    cams = make_cameras(width, width * 3 // 4)[1:2]
    true_pose = model.tree.zero_pose()
    cfg = TrackerConfig(reference_focal_px=reference_focal_px, workers=0)
    group = CameraGroup(cams, build_part_table(model), len(model.segments), cfg.group_settings())
    image = render(model, cams[0], true_pose, np.random.default_rng(3))
    group.prepare({cams[0].name: image}, model.tree.segment_transforms(true_pose), 1, 1.0)
    off = true_pose.copy()
    off.model2world[:3, 3] += (0.0, 0.0, 0.3)
    (out,) = group.forces(0, model.tree.segment_transforms(off), True, cfg.force_config())
    return float(np.max(np.abs(out.forces.shift)))


def test_the_normal_search_spans_the_same_distance_on_the_body_at_half_size(model):
    # search_samples 5 at the reference (the 320 px camera): far from the person, the splits
    # run to the end of the search, 5 px there and 2.5 -> 3 px in the 160 px camera.
    assert _max_shift(model, 320, 352.0) == pytest.approx(5.0)
    assert _max_shift(model, 160, 352.0) == pytest.approx(3.0)
    # Without scaling the half-size camera searches 5 of its pixels, twice as far on the body.
    assert _max_shift(model, 160, 0.0) == pytest.approx(5.0)
    # Never so short that a disagreeing sample could stay within the confidence's 2.5 px.
    assert scaled_search_samples(5, 0.125) == 3 and scaled_search_samples(5, 1.0) == 5
    assert scaled_search_samples(10, 0.5) == 5  # the recovery path's doubled search


def test_a_rig_of_half_size_cameras_weighs_the_temporal_prior_twice(model):
    # Its contour rows are read from pixels twice as coarse on the body; at or above the
    # reference the prior keeps its weight.
    from constrained_mocap_ros.region import Tracker
    from constrained_mocap_ros.solver import Correspondences

    assert prior_weight_factor([0.5, 0.5, 0.5, 0.5]) == 2.0
    assert prior_weight_factor([1.0, 1.0]) == prior_weight_factor([2.0]) == prior_weight_factor([]) == 1.0
    rows = Correspondences(np.zeros(4, np.intp), np.zeros((4, 3)), np.tile([1.0, 0.0, 0.0], (4, 1)), np.zeros((4, 3)),
                           np.full(4, 0.5))
    weights = {}
    for width in (418, 209):  # fx 460 (the reference) and 230 px
        cams = make_cameras(width, width * 3 // 4)
        with Tracker(model, cams, TrackerConfig(workers=0)) as tracker:
            targets = np.zeros((tracker._prior_points.shape[0], 3))
            weights[width] = tracker._prior(rows, targets).weights
    np.testing.assert_allclose(weights[418], 0.05 * 2.0 / weights[418].size)
    np.testing.assert_allclose(weights[209], 2.0 * weights[418])
