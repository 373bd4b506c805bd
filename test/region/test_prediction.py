"""The tracker's prediction per unit time (region/prediction.py) and the levels a gap adds."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import Pose, exp_se3
from constrained_mocap_ros.region import Tracker, TrackerConfig
from constrained_mocap_ros.region.pixel_scale import prior_weight_factor
from constrained_mocap_ros.region.prediction import extrapolate, gap_levels, velocity_scale

from .conftest import render
from .test_tracker import _err_mm

MS = 1_000_000


def _steady(t_ms: float) -> Pose:
    """A motion at constant velocity in pose space: root twist and joint angles linear in time."""
    t = t_ms / 10.0
    return Pose(exp_se3(np.array([0.0, 0.0, 0.01, 0.012, 0.004, 0.0]) * t), np.array([0.2, 0.1, 0.3]) + 0.03 * t)


def _close(a: Pose, b: Pose) -> bool:
    return bool(np.allclose(a.model2world, b.model2world, atol=1e-9) and np.allclose(a.theta, b.theta, atol=1e-9))


@pytest.mark.parametrize(('previous', 'current', 'following', 'scale'), [
    (0, 10 * MS, 20 * MS, 1.0),     # every frame at 100 Hz: the last change once more
    (0, 10 * MS, 30 * MS, 2.0),     # one set dropped: twice the per-frame change
    (0, 40 * MS, 50 * MS, 0.25),    # a set after a gap: the velocity, not the gap's whole change
    (0, 10 * MS, 140 * MS, 4.0),    # 130 ms later: extrapolated over the 40 ms horizon only
    (0, 0, 0, 1.0),                 # stamp 0 everywhere (callers without stamps): per frame
    (5 * MS, 5 * MS, 15 * MS, 1.0),  # equal stamps: per frame
    (20 * MS, 10 * MS, 30 * MS, 1.0),  # out of order: per frame
    (None, 10 * MS, 20 * MS, 1.0),  # no older stamp
])
def test_velocity_scale_follows_the_stamps(previous, current, following, scale):
    assert velocity_scale(previous, current, following, 40.0) == pytest.approx(scale)
    assert velocity_scale(previous, current, following, 0.0) == 1.0  # horizon 0: per processed frame


def test_extrapolate_lands_on_a_steady_motion_after_any_gap():
    # The tracked poses at 30 and 40 ms; the next set comes 10, 20 or 40 ms later.
    for gap_ms in (10, 20, 40):
        scale = velocity_scale(30 * MS, 40 * MS, (40 + gap_ms) * MS, 40.0)
        assert _close(extrapolate(_steady(30), _steady(40), scale), _steady(40 + gap_ms))
    # Past the horizon the prediction stops at 40 ms of motion.
    scale = velocity_scale(30 * MS, 40 * MS, 170 * MS, 40.0)
    assert _close(extrapolate(_steady(30), _steady(40), scale), _steady(80))


def test_more_levels_after_a_long_gap_stop_at_80_px(model, cameras):
    # gap_max_levels 3: a 130 ms gap asks for 3 more levels, the 160x120 cameras have room for one
    # (the coarsest level 80 px wide); at 320x240 for two.
    from .conftest import make_cameras

    rng = np.random.default_rng(22)
    for cams, added in ((cameras, 1), (make_cameras(320, 240), 2)):
        frames = [{c.name: render(model, c, _steady(t), rng) for c in cams} for t in (0, 10, 140)]
        cfg = TrackerConfig(use_constraints=False, workers=0, gap_max_levels=3)
        with Tracker(model, cams, cfg, _steady(0)) as tracker:
            levels = [tracker.process(f, t * MS).levels for f, t in zip(frames, (0, 10, 140))]
        assert levels == [1, 1, 1 + added]


def test_gap_levels_double_with_the_gap():
    levels = [gap_levels(0, gap * MS, 25.0, 3) for gap in (10, 25, 30, 40, 55, 90, 130, 400)]
    assert levels == [0, 0, 1, 1, 2, 2, 3, 3]
    assert gap_levels(None, 130 * MS, 25.0, 3) == 0
    assert gap_levels(0, 130 * MS, 0.0, 3) == 0
    assert gap_levels(0, 130 * MS, 25.0, 1) == 1


def test_the_tracker_keeps_a_steady_motion_across_a_long_gap(model, cameras):
    # Sets at 0, 10, 20 ms, then 130 ms later (26 cm of motion, far beyond the contour search), then
    # every 10 ms again: the frame after the gap gets one more level, its start is the velocity over
    # the 130 ms (within the 200 ms horizon), and the sets after it start from the velocity across
    # the gap. Per processed frame (horizon 0) the gap's set starts 12 frames of motion short and
    # the next one 13 frames ahead: the track drifts off. (The temporal prior at its reference
    # weight, as in test_tracker's overshoot test: these 160x120 cameras would weigh it 2.7 times,
    # and its pull toward the first sets' lagging predictions is not what this test is about.)
    rng = np.random.default_rng(21)
    stamps = [0, 10, 20, 150, 160, 170]
    frames = [{c.name: render(model, c, _steady(t), rng) for c in cameras} for t in stamps]
    errors = {}
    prior = TrackerConfig().prior_weight * prior_weight_factor([1.0]) / prior_weight_factor([0.375])
    for horizon in (200.0, 0.0):
        cfg = TrackerConfig(use_constraints=False, workers=0, prediction_horizon_ms=horizon, prior_weight=prior)
        with Tracker(model, cameras, cfg, _steady(0)) as tracker:
            results = [tracker.process(f, t * MS) for f, t in zip(frames, stamps)]
        assert [r.levels for r in results] == [1, 1, 1, 2, 1, 1]
        errors[horizon] = [_err_mm(model, r.pose, _steady(t)) for r, t in zip(results, stamps)]
    assert _err_mm(model, _steady(20), _steady(150)) > 200.0
    assert max(errors[200.0]) < 15.0
    assert min(errors[0.0][4:]) > 40.0
