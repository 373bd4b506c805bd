from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.region import (
    ColourDensities,
    DensityConfig,
    ForceConfig,
    build_part_table,
    contour_forces,
    lab_bins,
    render_silhouette,
)

from .conftest import render


def _setup(model, cam, rng, pose):
    table = build_part_table(model)
    img = render(model, cam, pose, rng)
    cfg = DensityConfig()
    bins = lab_bins(img, cfg)
    return table, img, cfg, bins


def _trained(model, cam, rng, pose):
    """Part table, posed vertices, bins and densities estimated from the true segmentation at ``pose``."""
    table, img, cfg, bins = _setup(model, cam, rng, pose)
    wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
    dens = ColourDensities(len(model.segments), cfg)
    dens.update(bins, (0, 0), render_silhouette(cam, table, wv), table.part_segment)
    return table, wv, bins, dens


def test_densities_separate_object_from_background(model, cameras):
    rng = np.random.default_rng(1)
    cam = cameras[1]
    pose = model.tree.zero_pose()
    table, img, cfg, bins = _setup(model, cam, rng, pose)
    wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
    sil = render_silhouette(cam, table, wv)
    dens = ColourDensities(len(model.segments), cfg)
    assert not dens.ready
    dens.update(bins, (0, 0), sil, table.part_segment)
    assert dens.ready
    # The colour of each segment is more likely under its own p1 than under p2.
    for s, seg in enumerate(model.segments):
        b = lab_bins(np.array([[seg.color]], np.uint8), cfg)[0, 0]
        assert dens.log_ratio(np.array([s]), np.array([b]))[0] > 1.0
    bg = lab_bins(np.array([[(90, 110, 90)]], np.uint8), cfg)[0, 0]
    assert dens.log_ratio(np.array([0]), np.array([bg]))[0] < -1.0


def test_forces_point_outward_when_model_is_too_small(model, cameras):
    rng = np.random.default_rng(2)
    cam = cameras[1]
    truth = model.tree.zero_pose()
    table, wv, bins, dens = _trained(model, cam, rng, truth)
    # Move the model away from the camera: its silhouette shrinks, forces must push outward.
    m2w = np.eye(4)
    m2w[:3, 3] = 0.3 * cam.optical_axis
    far = Pose(m2w, truth.theta)
    wv = model.tree.transform_points(far, table.vertex_segment, table.vertices)
    sil = render_silhouette(cam, table, wv, spacing_px=2.0)
    fc = contour_forces(sil, bins, (0, 0), dens, ForceConfig(search_samples=6))
    assert fc.n > 20
    # (Inward: more than a quarter pixel; the edge's sub-pixel position leaves some samples
    # that sit on it a few hundredths of a pixel either side.)
    assert np.mean(fc.shift > 0) > 0.6 and np.mean(fc.shift < -0.25) < 0.1
    # At the true pose the forces (nearly) cancel.
    wv = model.tree.transform_points(truth, table.vertex_segment, table.vertices)
    fc0 = contour_forces(render_silhouette(cam, table, wv, spacing_px=2.0), bins, (0, 0), dens, ForceConfig())
    assert np.mean(np.abs(fc0.shift)) < 1.0
    assert np.mean(fc.shift) > np.mean(fc0.shift) + 0.4


def test_contour_correspondences_are_the_rays_of_the_shifted_points(model, cameras):
    from constrained_mocap_ros.region.forces import contour_correspondences
    from constrained_mocap_ros.solver import Correspondences

    rng = np.random.default_rng(5)
    cam = cameras[0]
    table, wv, bins, dens = _trained(model, cam, rng, model.tree.zero_pose())
    fc = contour_forces(render_silhouette(cam, table, wv, spacing_px=3.0), bins, (0, 0), dens, ForceConfig())
    rows = contour_correspondences(fc, cam)
    assert isinstance(rows, Correspondences) and len(rows) == fc.n > 20
    np.testing.assert_array_equal(rows.segments, fc.segments)
    np.testing.assert_array_equal(rows.points, fc.ref_points)
    np.testing.assert_array_equal(rows.weights, fc.weights)
    np.testing.assert_allclose(np.linalg.norm(rows.lines_n, axis=1), 1.0)
    # n x m + (c . n) n is the camera centre c; 2 m further along each line projects to q'.
    on_line = np.cross(rows.lines_n, rows.lines_m) + ((rows.lines_n @ cam.center) + 2.0)[:, None] * rows.lines_n
    np.testing.assert_allclose(cam.project(on_line), fc.shifted, atol=1e-6)


def test_histogram_smoothing_is_scipys_gaussian_filter():
    from scipy.ndimage import gaussian_filter

    from constrained_mocap_ros.region.densities import DENSITY_FLOOR, _smooth

    hist = np.random.default_rng(2).poisson(2.0, (5, 4 * 6 * 6)).astype(np.float64)
    hist[1] = 0.0  # an empty row
    hist[2, 7] = 500.0  # a peak next to the table's border
    for sigma in (0.0, 0.6, 1.5):
        ref = hist.reshape(5, 4, 6, 6)
        if sigma > 0:
            ref = gaussian_filter(ref, sigma=(0, sigma, sigma, sigma), mode='nearest')
        ref = ref.reshape(5, -1) + DENSITY_FLOOR
        ref = ref / ref.sum(axis=1, keepdims=True)
        np.testing.assert_allclose(_smooth(hist, (4, 6, 6), sigma), ref, rtol=1e-12, atol=0)


@pytest.mark.parametrize('kernels', ['numpy', 'numba'])
@pytest.mark.parametrize('boundary_px', [1, 2])
def test_the_density_boundary_leaves_out_as_much_object_as_background(kernels, boundary_px):
    # A straight vertical contour; every image column has its own colour bin, so the densities
    # show which columns were counted. The label image's edge pixels straddle the model's contour
    # (silhouette.FILL_GROW_PX), so the last labelled column stands for the contour: the nearest
    # object and background pixels counted must be equally far from it. (Background counted from
    # one pixel farther out made blurred edge colours look like the object and pushed the contours
    # of thin limbs outward in small images.)
    from constrained_mocap_ros.region.silhouette import BACKGROUND_LABEL, Silhouette

    h, w, edge = 24, 40, 19
    labels = np.full((h, w), BACKGROUND_LABEL, np.uint8)
    labels[:, : edge + 1] = 0
    sil = Silhouette(roi=(0, 0, w, h), labels=labels, points=np.zeros((0, 2)), normals=np.zeros((0, 2)),
                     segments=np.zeros(0, np.intp), ref_points=np.zeros((0, 3)), parts=np.zeros(0, np.intp),
                     area=int((labels == 0).sum()))
    bins = np.broadcast_to(np.arange(w, dtype=np.int32), (h, w)).copy()
    cfg = DensityConfig(boundary_px=boundary_px, band_px=12, smoothing=0.0, forgetting=1.0, min_segment_pixels=8)
    dens = ColourDensities(1, cfg)
    dens.update(bins, (0, 0), sil, np.array([0]), kernels=kernels)
    object_cols = np.flatnonzero(dens.log_p1[0, :w] > np.log(1e-3))
    background_cols = np.flatnonzero(dens.log_p2[0, :w] > np.log(1e-3))
    assert object_cols.size and background_cols.size
    assert edge - object_cols.max() == background_cols.min() - edge == boundary_px


class _RatioTable:
    """Colour evidence given directly: the clipped log-ratio of every (segment, bin) (what
    :class:`ColourDensities` hands the force split, complete)."""

    def __init__(self, table):
        self.clipped_ratio_table = np.ascontiguousarray(table, np.float64)

    def clipped_log_ratio(self, segments, bins):
        return self.clipped_ratio_table[segments, bins]

    def ratio_lookup_args(self):
        none_weak = np.zeros(self.clipped_ratio_table.shape[0] - 1, np.uint8)
        table = self.clipped_ratio_table
        return table, table, table, none_weak, none_weak, 3.0


@pytest.mark.parametrize('kernels', ['numpy', 'numba'])
@pytest.mark.parametrize('blur', ['two columns', 'four columns'])
@pytest.mark.parametrize(('inside', 'outside'), [(3.0, -1.5), (1.5, -3.0), (3.0, -0.5)])
def test_the_split_finds_a_blurred_edge_halfway_whichever_side_is_more_distinct(kernels, blur, inside, outside):
    # A straight vertical edge between columns 19 and 20, blurred over the columns next to it (a
    # lens blurs the object's and the background's colours into each other there: three quarters
    # object in column 19, a quarter in column 20; over four columns also 95 % and 5 % in the next
    # ones). Every column has its own colour bin and the evidence of a mixed column is the mix of
    # the two sides'. One side's colour is more distinct than the other's (a bright head on a pale
    # fence; a dark boot on snow): the evidence is not symmetric about 0, so its zero crossing lies
    # toward the weaker side (a third of a pixel and more), and samples on the true contour were
    # pushed out (or in) there. The split finds the edge halfway between the two sides' levels: at
    # the true contour, no force.
    from constrained_mocap_ros.region.silhouette import Silhouette

    h, w, edge = 12, 40, 19
    coverage = (np.arange(w) < edge).astype(float)
    coverage[edge], coverage[edge + 1] = 0.75, 0.25
    if blur == 'four columns':
        coverage[edge - 1], coverage[edge + 2] = 0.95, 0.05
    ratio = np.stack([outside + (inside - outside) * coverage] * 2)  # segment 0 and the pooled row
    ys = np.arange(3.0, h - 3.0)
    points = np.stack([np.full_like(ys, edge + 0.5), ys], axis=1)
    sil = Silhouette(roi=(0, 0, w, h), labels=np.zeros((h, w), np.uint8), points=points,
                     normals=np.tile([1.0, 0.0], (ys.size, 1)), segments=np.zeros(ys.size, np.intp),
                     ref_points=np.zeros((ys.size, 3)), parts=np.zeros(ys.size, np.intp), area=h * (edge + 1))
    bins = np.broadcast_to(np.arange(w, dtype=np.int32), (h, w)).copy()
    for k in (3, 5):
        fc = contour_forces(sil, bins, (0, 0), _RatioTable(ratio), ForceConfig(search_samples=k, kernels=kernels))
        np.testing.assert_allclose(fc.shift, 0.0, atol=0.05)
        # A model contour a pixel inside is moved out onto the edge.
        inside_by_one = replace(sil, points=points - [[1.0, 0.0]])
        fc = contour_forces(inside_by_one, bins, (0, 0), _RatioTable(ratio), ForceConfig(search_samples=k, kernels=kernels))
        np.testing.assert_allclose(fc.shift, 1.0, atol=0.05)


@pytest.mark.parametrize('kernels', ['numpy', 'numba'])
@pytest.mark.parametrize(('object_radiance', 'background_radiance'), [(0.8, 0.04), (0.04, 0.8)])
def test_the_luma_split_finds_an_edge_blurred_in_linear_light_where_display_values_put_it_off(
        kernels, object_radiance, background_radiance):
    # A camera's lens blurs radiance; its gamma is applied after. A straight vertical edge at
    # x = 19.5 between a bright (or dark) object and a dark (or bright) background, blurred by a
    # Gaussian of 0.6 px in linear light, then through the display gamma to 8 bits. The colour
    # evidence of a column follows its display value (the bins are read from it): the halfway
    # crossing of the display values lies toward the darker side, so at the true contour a bright
    # segment's samples were pushed out and a dark one's in, by a fifth of a pixel or more ('mid')
    # -- the stretched body of the 320x240 snowboarder. Read in linear light ('luma'), the
    # crossing is the edge.
    from scipy.stats import norm

    from constrained_mocap_ros.region.forces import DISPLAY_GAMMA, linear_luminance
    from constrained_mocap_ros.region.silhouette import Silhouette

    h, w, edge = 12, 40, 19.5
    coverage = norm.cdf((edge - np.arange(w)) / 0.6)
    radiance = background_radiance + (object_radiance - background_radiance) * coverage
    display = np.round(255.0 * radiance ** (1.0 / DISPLAY_GAMMA))
    img = np.broadcast_to(display[None, :, None], (h, w, 3)).astype(np.uint8).copy()
    d_obj, d_bg = display[0], display[-1]
    inside, outside = 3.0, -3.0
    mix = (display - d_bg) / (d_obj - d_bg)  # what the colour bins see: the display-value mix
    ratio = np.stack([outside + (inside - outside) * mix] * 2)
    ys = np.arange(3.0, h - 3.0)
    points = np.stack([np.full_like(ys, edge), ys], axis=1)
    sil = Silhouette(roi=(0, 0, w, h), labels=np.zeros((h, w), np.uint8), points=points,
                     normals=np.tile([1.0, 0.0], (ys.size, 1)), segments=np.zeros(ys.size, np.intp),
                     ref_points=np.zeros((ys.size, 3)), parts=np.zeros(ys.size, np.intp), area=h * 20)
    bins = np.broadcast_to(np.arange(w, dtype=np.int32), (h, w)).copy()
    luma = linear_luminance(img)
    outward = 1.0 if object_radiance > background_radiance else -1.0  # the darker side
    for k in (3, 5):
        mid = contour_forces(sil, bins, (0, 0), _RatioTable(ratio),
                             ForceConfig(search_samples=k, kernels=kernels, split_level='mid'), luma)
        assert np.all(outward * mid.shift > 0.15)
        fc = contour_forces(sil, bins, (0, 0), _RatioTable(ratio),
                            ForceConfig(search_samples=k, kernels=kernels, split_level='luma'), luma)
        np.testing.assert_allclose(fc.shift, 0.0, atol=0.05)
        # Without the luminance the split is the 'mid' one.
        no_luma = contour_forces(sil, bins, (0, 0), _RatioTable(ratio),
                                 ForceConfig(search_samples=k, kernels=kernels, split_level='luma'))
        np.testing.assert_array_equal(no_luma.shift, mid.shift)
        # A model contour a pixel inside is moved out onto the edge.
        in_by_one = replace(sil, points=points - [[1.0, 0.0]])
        fc = contour_forces(in_by_one, bins, (0, 0), _RatioTable(ratio),
                            ForceConfig(search_samples=k, kernels=kernels, split_level='luma'), luma)
        np.testing.assert_allclose(fc.shift, 1.0, atol=0.05)
