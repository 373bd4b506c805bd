"""Frame schedule (equal stamps, jitter, drops) and the light changes' effect on background subtraction."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.camera import Camera, look_at
from constrained_mocap_ros.synth.backgrounds import box_segment, make_environment
from constrained_mocap_ros.synth.errors import SynthError
from constrained_mocap_ros.synth.render import MeshSet
from constrained_mocap_ros.synth.scene import SCENES, CameraView, frame_schedule


def test_equal_stamps_across_cameras_by_default():
    nominal, events = frame_schedule(5, 3, 100.0)
    assert len(events) == 15
    assert np.all(np.diff(nominal) == 10_000_000)
    for ev in events:
        assert ev.stamp_ns == nominal[ev.frame]


def test_jitter_moves_stamps_per_camera_within_half_a_frame():
    nominal, events = frame_schedule(50, 4, 100.0, seed=1, jitter_ms=2.0)
    offsets = np.array([ev.stamp_ns - nominal[ev.frame] for ev in events])
    assert np.abs(offsets).max() <= 4_500_000
    assert offsets.std() > 1e6  # about 2 ms
    assert len({ev.stamp_ns for ev in events if ev.frame == 0}) == 4


def test_drop_rate_drops_about_that_fraction_and_is_seeded():
    _, events = frame_schedule(200, 7, 100.0, seed=3, drop_rate=0.2)
    kept = len(events) / (200 * 7)
    assert 0.75 < kept < 0.85
    _, again = frame_schedule(200, 7, 100.0, seed=3, drop_rate=0.2)
    assert events == again
    _, other = frame_schedule(200, 7, 100.0, seed=4, drop_rate=0.2)
    assert events != other


def test_bad_schedule_options_raise():
    with pytest.raises(SynthError, match='drop_rate'):
        frame_schedule(3, 2, 100.0, drop_rate=1.0)
    with pytest.raises(SynthError, match='jitter_ms'):
        frame_schedule(3, 2, 100.0, jitter_ms=-1.0)


def _view(scene: str) -> CameraView:
    k = np.array([[80.0, 0.0, 39.5], [0.0, 80.0, 29.5], [0.0, 0.0, 1.0]])
    cam = Camera('cam', 80, 60, k, camera2world=look_at((3.5, 1.0, 1.6), (0.0, 0.0, 0.9)))
    spec = SCENES[scene]
    env = make_environment(spec.environment, seed=0, clothes=[(200, 40, 40)])
    athlete = MeshSet.from_segments([box_segment('athlete', (0.0, 0.0, 0.9), (0.3, 0.4, 1.8), (200, 40, 40))])
    return CameraView(cam, env, athlete, spec.illumination)


@pytest.mark.parametrize(('scene', 'fraction'), [('snowboard', 0.3), ('cyclist', 0.2)])
def test_light_changes_defeat_a_fixed_background_model(scene, fraction):
    """Background subtraction against frame 0 flags many true background pixels later on."""
    view = _view(scene)
    posed = [(view.meshes.vertices, view.meshes.normals)]
    reference, sil0 = view.radiance(posed, 0.0)
    ref = view.render(posed, 0.0, np.random.default_rng(0)).astype(np.int16)
    fractions = []
    for k in range(1, 31):
        t = k / 100.0
        img = view.render(posed, t, np.random.default_rng(k)).astype(np.int16)
        _, sil = view.radiance(posed, t)
        background = ~(sil | sil0)
        changed = np.abs(img - ref).max(axis=2) > 25
        fractions.append(changed[background].mean())
    # Within 0.3 s (30 frames at 100 fps) a fixed background model (threshold 25 DN) flags more
    # than `fraction` of the true background as foreground (outdoors: sun, clouds; lab: lamps, passers-by).
    assert max(fractions) > fraction
    # And the static scene alone, without light change, would be stable: noise is below the threshold.
    again = view.render(posed, 0.0, np.random.default_rng(99)).astype(np.int16)
    assert (np.abs(again - ref).max(axis=2) > 25)[~sil0].mean() < 0.02
