"""Renderer: z-buffer occlusion, shading, shadows, illumination, sensor."""
from __future__ import annotations

import numpy as np

from constrained_mocap_ros.camera import Camera, look_at
from constrained_mocap_ros.synth.backgrounds import box_segment, make_environment
from constrained_mocap_ros.synth.render import (
    Illumination,
    Light,
    MeshSet,
    apply_sensor,
    rasterize,
    render_meshes,
    shadow_mask,
)


def _camera(width: int = 80, height: int = 60) -> Camera:
    k = np.array([[70.0, 0.0, (width - 1) / 2], [0.0, 70.0, (height - 1) / 2], [0.0, 0.0, 1.0]])
    return Camera('cam', width, height, k, camera2world=look_at((4.0, 0.0, 1.0), (0.0, 0.0, 1.0)))


def test_near_box_hides_far_box_whatever_the_drawing_order():
    cam = _camera()
    near = box_segment('near', (1.0, 0.0, 1.0), (0.4, 0.4, 0.4), (255, 0, 0))
    far = box_segment('far', (-1.0, 0.0, 1.0), (1.0, 1.0, 1.0), (0, 0, 255))
    light = Light((1.0, 0.0, 0.0), ambient=0.5, diffuse=0.5)
    for order in ((near, far), (far, near)):
        meshes = MeshSet.from_segments(order)
        layer = render_meshes(cam, meshes, meshes.vertices, meshes.normals, light, roi=(0, 0, 80, 60))
        seg = np.where(layer.mask, meshes.vertex_segment[meshes.faces[np.maximum(layer.face, 0), 0]], -1)
        near_id = [s.name for s in order].index('near')
        centre = seg[25:35, 35:45]
        assert np.all(centre == near_id)  # the small near box covers the image centre
        # The far box is larger on screen: visible around the near one.
        assert np.any(seg == 1 - near_id)
        assert layer.direct[30, 40, 0] > 0 and layer.direct[30, 40, 2] == 0


def test_rasterize_covers_pixel_centres_inside_a_triangle():
    px = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    ras = rasterize(px, np.ones(3), np.array([[0, 1, 2]]), (0, 0, 12, 12))
    covered = ras.face >= 0
    yy, xx = np.mgrid[0:12, 0:12]
    assert np.array_equal(covered, (xx + yy <= 10))
    assert np.allclose(ras.inv_depth[covered], 1.0)
    assert np.allclose(ras.bary[covered].sum(axis=1), 1.0, atol=1e-5)


def test_background_geometry_occludes_meshes():
    px = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    init = np.zeros((12, 12), np.float32)
    init[:, :3] = 2.0  # a surface at 0.5 m in the three left columns, triangle at 1 m
    ras = rasterize(px, np.ones(3), np.array([[0, 1, 2]]), (0, 0, 12, 12), inv_depth_init=init)
    assert np.all(ras.face[:, :3] == -1)
    assert ras.face[0, 5] == 0


def test_cast_shadow_lies_on_the_ground_below_the_sun_side():
    cam = Camera('cam', 120, 90, np.array([[60.0, 0, 59.5], [0, 60.0, 44.5], [0, 0, 1]]),
                 camera2world=look_at((0.0, -5.0, 4.0), (0.0, 0.0, 0.0)))
    box = box_segment('b', (0.0, 0.0, 1.0), (0.3, 0.3, 0.3), (200, 200, 200))
    meshes = MeshSet.from_segments([box])
    light = Light((0.0, 0.0, 1.0))
    mask = shadow_mask(cam, meshes, meshes.vertices, light)
    centre = cam.project(np.array([[0.0, 0.0, 0.0]]))[0]
    assert mask[int(round(centre[1])), int(round(centre[0]))] == 1
    assert 0 < mask.sum() < 0.2 * mask.size


def test_illumination_changes_gain_tint_and_band():
    ill = Illumination()
    gains = [ill.gain(t) for t in np.linspace(0, 1, 11)]
    assert max(gains) - min(gains) > 0.2
    assert not np.allclose(ill.tint(0.3), ill.tint(1.1))
    xy = np.stack(np.meshgrid(np.linspace(-5, 5, 50), np.linspace(-5, 5, 50)), axis=-1)
    vis = ill.band_visibility(xy, 0.5)
    assert vis.min() < 0.5 and vis.max() == 1.0


def test_sensor_is_seeded_and_noisy():
    rad = np.full((10, 10, 3), 0.2, np.float32)
    a = apply_sensor(rad, np.random.default_rng(3))
    b = apply_sensor(rad, np.random.default_rng(3))
    assert np.array_equal(a, b)
    assert a.std() > 1.0


def test_environments_are_textured_not_flat():
    k = np.array([[50.0, 0.0, 31.5], [0.0, 50.0, 23.5], [0.0, 0.0, 1.0]])
    cam = Camera('cam', 64, 48, k, camera2world=look_at((3.0, 0.5, 1.5), (0.0, 0.0, 0.6)))
    for kind in ('outdoor', 'lab'):
        env = make_environment(kind, seed=2, clothes=[(200, 40, 40)])
        bg = env.render(cam)
        img = apply_sensor(bg.ambient + bg.direct + bg.emissive, np.random.default_rng(0), noise_sigma=0)
        assert bg.ground.any()
        assert img.reshape(-1, 3).std(axis=0).min() > 10.0  # texture, not a flat colour
        assert len(np.unique(img.reshape(-1, 3) // 16, axis=0)) > 20


def test_points_far_outside_the_view_are_not_folded_back_by_distortion():
    from constrained_mocap_ros.synth.render import safe_projection

    k = np.array([[100.0, 0.0, 49.5], [0.0, 100.0, 39.5], [0.0, 0.0, 1.0]])
    cam = Camera('cam', 100, 80, k, 'plumb_bob', np.array([-0.3, 0.05, 0.0, 0.0, 0.0]),
                 camera2world=look_at((0.0, 0.0, 0.0), (0.0, 1.0, 0.0)))
    # 80 degrees off axis the lens polynomial is meaningless (it folds back or explodes): dropped.
    far_side = np.array([[np.sin(1.4) * 5, np.cos(1.4) * 5, 0.0]])
    assert np.all(np.isfinite(cam.project(far_side)))
    assert np.all(np.isnan(safe_projection(cam, far_side)[0]))
    centre = np.array([[0.0, 3.0, 0.0]])
    assert np.allclose(safe_projection(cam, centre)[0], cam.project(centre))
