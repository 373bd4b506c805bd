from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import Pose, exp_se3
from constrained_mocap_ros.region import RegionError, Tracker, TrackerConfig
from constrained_mocap_ros.region.pixel_scale import prior_weight_factor

from .conftest import render


def _truth(i: int) -> Pose:
    m2w = exp_se3(np.array([0, 0, 0.01 * i, 0.004 * i, 0, 0]))
    return Pose(m2w, np.array([0.3 * np.sin(0.1 * i), 0.2 * np.sin(0.07 * i), 0.4 * np.sin(0.13 * i)]))


def _err_mm(model, a: Pose, b: Pose) -> float:
    pts = np.array([[0, 0, 1.0], [0.45, 0, 1.2], [0.75, 0, 1.2]])
    return float(np.mean(np.linalg.norm(
        model.tree.transform_points(a, [0, 1, 2], pts) - model.tree.transform_points(b, [0, 1, 2], pts), axis=1)) * 1e3)


def test_tracks_rendered_sequence_within_bound(model, cameras):
    rng = np.random.default_rng(3)
    tracker = Tracker(model, cameras, TrackerConfig(use_constraints=False), _truth(0))
    errors = []
    for i in range(10):
        frame = {c.name: render(model, c, _truth(i), rng) for c in cameras}
        res = tracker.process(frame, i * 10_000_000)
        errors.append(_err_mm(model, res.pose, _truth(i)))
        assert not res.lost and res.confidence > 0.5
        assert res.cameras_used == tuple(c.name for c in cameras)
    # 160x120 px images, ~1 px = 2.5 mm at 3 m: stay within 15 mm (prediction alone drifts > 30 mm).
    assert max(errors) < 15.0
    assert _err_mm(model, _truth(0), _truth(9)) > 30.0
    assert tracker.counters['frames'] == 10 and tracker.counters['frames_lost'] == 0


def test_bad_frames_are_counted_not_fatal(model, cameras):
    rng = np.random.default_rng(4)
    tracker = Tracker(model, cameras, TrackerConfig(use_constraints=False), _truth(0))
    good = {c.name: render(model, c, _truth(0), rng) for c in cameras}
    names = [c.name for c in cameras]
    black = dict(good, **{names[0]: np.zeros_like(good[names[0]])})
    wrong = dict(good, **{names[1]: good[names[1]][:50]})
    missing = {k: v for k, v in good.items() if k != names[2]}
    res = tracker.process(black, 1)
    assert names[0] in res.cameras_missing and any('all_black' in r for r in res.reasons)
    res = tracker.process(wrong, 2)
    assert names[1] in res.cameras_missing and any('wrong_size' in r for r in res.reasons)
    res = tracker.process(missing, 3)
    assert names[2] in res.cameras_missing and not res.lost
    res = tracker.process({}, 4)
    assert res.lost and res.iterations == 0 and 'no usable camera image' in res.reasons
    res = tracker.process({n: np.zeros((120, 160, 3), np.uint8) for n in names}, 5)
    assert res.cameras_used == ()
    c = tracker.counters
    assert (c['all_black'], c['wrong_size'], c['missing_camera'], c['frames_no_data']) == (4, 1, 4, 2)
    # The pose survived the bad frames. (The degraded sets 1-3 leave a velocity of a few mm per
    # stamp unit; set 6 comes 3 units after the last tracked one, so the prediction extrapolates
    # it 3 times: 10.1 mm here, 6.8 per processed frame.)
    res = tracker.process(good, 6)
    assert _err_mm(model, res.pose, _truth(0)) < 12.0 and not res.lost


def test_lost_frame_triggers_recovery_from_last_good_pose(model, cameras):
    rng = np.random.default_rng(5)
    cfg = TrackerConfig(use_constraints=False, confidence_threshold=0.5)
    tracker = Tracker(model, cameras, cfg, _truth(0))
    frame = {c.name: render(model, c, _truth(0), rng) for c in cameras}
    assert not tracker.process(frame, 1).lost
    good_pose = tracker.last_good.copy()
    # Uniform noise images: nothing agrees with the silhouette.
    noise = {c.name: rng.integers(0, 255, (c.height, c.width, 3), dtype=np.uint8) for c in cameras}
    res = tracker.process(noise, 2)
    assert res.lost and res.confidence < 0.5
    np.testing.assert_allclose(tracker.pose.model2world, good_pose.model2world)
    res = tracker.process(frame, 3)
    assert res.recovering and not res.lost
    assert tracker.counters['recoveries'] == 1 and tracker.counters['frames_lost'] == 1


def _hand_off_the_bar(model, cameras):
    """The zero pose and images of the body 5 cm off it in x, which moves the hand off its bar point."""
    rng = np.random.default_rng(6)
    truth = Pose(np.eye(4), np.array([0.0, 0.0, 0.0]))
    shifted = Pose(exp_se3(np.array([0, 0, 0, 0.05, 0, 0])), truth.theta)
    return truth, {c.name: render(model, c, shifted, rng) for c in cameras}


def _hand_bar_mm(model, cameras, truth, frame, config):
    """Hand-bar distance (mm) of the first frame's result, and the tracker and result."""
    tracker = Tracker(model, cameras, config, truth)
    res = tracker.process(frame, 1)
    return res.constraint_distances_mm['hand_bar'], tracker, res


def test_constraints_pull_toward_world_point(model, cameras):
    # Truth violates the hand_bar constraint by 5 cm in x: with a strong constraint the estimate
    # keeps the hand near the bar point, without it the hand follows the image.
    truth, frame = _hand_off_the_bar(model, cameras)
    dist = {on: _hand_bar_mm(model, cameras, truth, frame, TrackerConfig(use_constraints=on, constraint_weight_scale=1000.0))[0]
            for on in (True, False)}
    assert dist[True] < 0.5 * dist[False]
    assert dist[False] > 30.0


def test_a_lost_frame_keeps_the_constraints(model, cameras):
    # A tracked frame with a weak constraint follows the images part of the way; a lost frame
    # (threshold 1: every frame is lost) reports its estimate with the constraint held, and the
    # tracker still restarts from the last good pose.
    truth, frame = _hand_off_the_bar(model, cameras)
    dist = {}
    for threshold in (0.0, 1.0):
        cfg = TrackerConfig(confidence_threshold=threshold, constraint_weight_scale=0.01)
        dist[threshold], tracker, res = _hand_bar_mm(model, cameras, truth, frame, cfg)
        assert res.lost == (threshold == 1.0)
        if res.lost:
            np.testing.assert_allclose(tracker.pose.model2world, truth.model2world)
    assert dist[0.0] > 5.0 and dist[1.0] < 1.0


@pytest.mark.parametrize('offset_m', [0.1, 0.2])
def test_a_wrong_pose_is_lost_and_the_right_one_is_not(model, cameras, offset_m):
    rng = np.random.default_rng(8)
    truth = _truth(0)
    moved = Pose(exp_se3(np.array([0, 0, 0, offset_m, 0, 0.5 * offset_m])) @ truth.model2world, truth.theta)
    # One tiny step per frame: a frame is scored (almost) at the pose it starts from.
    cfg = TrackerConfig(use_constraints=False, limb_search=False, iterations=1, min_iterations=1, max_step_m=1e-4)
    tracker = Tracker(model, cameras, cfg, truth)
    res = tracker.process({c.name: render(model, c, truth, rng) for c in cameras}, 1)
    assert not res.lost
    # The next images show the body moved by offset_m; the tracker stays at the old pose.
    res = tracker.process({c.name: render(model, c, moved, rng) for c in cameras}, 2)
    assert res.lost and res.confidence < cfg.confidence_threshold


def test_config_validation_and_yaml(tmp_path, model, cameras):
    with pytest.raises(RegionError, match='epsilon'):
        TrackerConfig(epsilon=0)
    with pytest.raises(RegionError, match='unknown tracker parameter'):
        TrackerConfig.from_mapping({'iterationz': 3})
    with pytest.raises(RegionError, match='not a int'):
        TrackerConfig.from_mapping({'iterations': 'many'})
    path = tmp_path / 'tracker.yaml'
    path.write_text('tracker:\n  ros__parameters:\n    iterations: 3\n    disabled_constraints: [hand_bar]\n')
    cfg = TrackerConfig.from_yaml(str(path))
    assert cfg.iterations == 3 and cfg.disabled_constraints == ('hand_bar',)
    assert Tracker(model, cameras, cfg).constraint_sets == []
    with pytest.raises(RegionError, match='unknown sets'):
        Tracker(model, cameras, replace(cfg, disabled_constraints=('nope',)))


def test_limb_search_recovers_a_limb_far_off(model, cameras):
    rng = np.random.default_rng(9)
    truth = Pose(np.eye(4), np.array([0.0, 0.0, 0.9]))
    frame = {c.name: render(model, c, truth, rng) for c in cameras}
    errors = {}
    for search in (True, False):
        # The settings as tuned, at the fixture cameras' focal length (176 px): scaled to them from
        # the 460 px reference, the normal search is 3 px instead of 5, and the one refinement
        # after the search closed the last of the 0.9 rad to 0.17 rad, not below 0.1 (measured).
        cfg = TrackerConfig(use_constraints=False, limb_search=search, reference_focal_px=176.0)
        tracker = Tracker(model, cameras, cfg, truth)
        tracker.process(frame, 0)  # colour densities from the true segmentation
        # The elbow is 0.9 rad off (far beyond the contour search range), no velocity.
        tracker.pose = Pose(np.eye(4), np.zeros(3))
        tracker._previous = None
        res = tracker.process(frame, 1)
        errors[search] = abs(res.pose.theta[2] - 0.9)
        assert ('limb search moved elbow' in res.reasons) == search
    assert errors[True] < 0.1 and errors[False] > 0.5


def test_a_gap_between_frames_adds_a_pyramid_level(model, cameras):
    rng = np.random.default_rng(21)
    frames = [{c.name: render(model, c, _truth(i), rng) for c in cameras} for i in range(4)]
    ms = 1_000_000
    with Tracker(model, cameras, TrackerConfig(use_constraints=False), _truth(0)) as tracker:
        levels = [tracker.process(frames[i], stamp).levels for i, stamp in enumerate((0, 10 * ms, 20 * ms, 60 * ms))]
    assert levels == [1, 1, 1, 2]  # 40 ms > gap_level_ms (25): one more level, like the recovery path
    with Tracker(model, cameras, TrackerConfig(use_constraints=False, gap_level_ms=0.0), _truth(0)) as tracker:
        levels = [tracker.process(frames[i], stamp).levels for i, stamp in enumerate((0, 10 * ms, 20 * ms, 60 * ms))]
    assert levels == [1, 1, 1, 1]


def test_the_cameras_take_turns_updating_their_colour_densities(model):
    """Every camera's densities are updated every density_interval confident frames, and the
    cameras take turns, so each frame updates the same share of them (no frame carries them all)."""
    from .conftest import make_cameras

    cameras = make_cameras(n=4)
    rng = np.random.default_rng(22)
    frames = [{c.name: render(model, c, _truth(i), rng) for c in cameras} for i in range(7)]
    with Tracker(model, cameras, TrackerConfig(use_constraints=False, density_interval=2), _truth(0)) as tracker:
        group = tracker._groups[0].group
        counts = []
        for i, frame in enumerate(frames):
            assert not tracker.process(frame, i * 10_000_000).lost
            tracker.wait_background()  # the frame's density update (background_densities)
            counts.append([group.densities[c.name].updates for c in cameras])
    steps = np.diff(np.array(counts), axis=0)  # updates per camera and frame after the first
    assert steps.sum(axis=1).tolist() == [2] * 6  # half the cameras each frame
    assert steps.sum(axis=0).tolist() == [3] * 4  # each camera every second frame
    assert all(row.tolist() in ([1, 0, 1, 0], [0, 1, 0, 1]) for row in steps)  # in turns around the rig


def _qvga_take(model, seed: int, n: int):
    """Four 320x240 cameras and ``n`` frames of the :func:`_truth` motion rendered for them."""
    from .conftest import make_cameras

    cameras = make_cameras(320, 240)
    rng = np.random.default_rng(seed)
    return cameras, [{c.name: render(model, c, _truth(i), rng) for c in cameras} for i in range(n)]


def _track_at_100_hz(model, cameras, cfg, frames):
    """Every frame set's result, one set per 10 ms, from the true first pose."""
    with Tracker(model, cameras, cfg, _truth(0)) as tracker:
        return [tracker.process(f, i * 10_000_000) for i, f in enumerate(frames)]


def test_tracking_one_level_coarser_halves_the_samples_and_stays_on_the_model(model):
    cameras, frames = _qvga_take(model, 5, 8)
    samples, errors = {}, {}
    for finest in (0, 1):
        results = _track_at_100_hz(model, cameras, TrackerConfig(use_constraints=False, finest_level=finest, workers=0),
                                   frames)
        assert not any(r.lost for r in results)
        samples[finest] = np.mean([r.n_correspondences for r in results])
        errors[finest] = max(_err_mm(model, r.pose, _truth(i)) for i, r in enumerate(results))
    # Half-size images: fewer contour samples (spacing in level pixels, at least one per hull
    # edge: 0.65 of them here); 160x120 px effective,
    # where the full-resolution test above stays within 15 mm.
    assert 0.4 < samples[1] / samples[0] < 0.75
    assert errors[0] < 15.0 and errors[1] < 15.0
    with pytest.raises(RegionError, match='finest_level'):
        TrackerConfig(finest_level=4)


def _stops(i: int) -> Pose:
    """Moving 22 mm a frame until frame 5, then standing still."""
    k = min(i, 5)
    return Pose(exp_se3(np.array([0, 0, 0, 0.02 * k, 0.01 * k, 0])), np.array([0.1, 0.2, 0.3]))


def test_a_frame_whose_prediction_overshoots_gets_more_iterations(model, cameras):
    # At an abrupt stop the constant-velocity prediction is a frame's motion (22 mm) past the body:
    # the first step moves a segment more than far_step_m, and the frame may run `iterations`
    # more, which ends it nearer the body than the fixed budget does. (The temporal prior at its
    # reference weight: these 160x120 cameras, pixel scale 0.375, would weigh it 2.7 times, and
    # its pull toward the overshooting prediction keeps the first step below far_step_m.)
    rng = np.random.default_rng(3)
    frames = [{c.name: render(model, c, _stops(i), rng) for c in cameras} for i in range(7)]
    errors, iterations = {}, {}
    prior = TrackerConfig().prior_weight * prior_weight_factor([1.0]) / prior_weight_factor([0.375])
    for far in (TrackerConfig().far_step_m, 0.0):
        tracker = Tracker(model, cameras, TrackerConfig(use_constraints=False, far_step_m=far, workers=0, prior_weight=prior),
                          _stops(0))
        results = [tracker.process(f, i * 10_000_000) for i, f in enumerate(frames)]
        errors[far] = _err_mm(model, results[6].pose, _stops(6))
        iterations[far] = [r.iterations for r in results]
    far = TrackerConfig().far_step_m
    assert far > 0
    assert iterations[far][6] > TrackerConfig().iterations >= max(iterations[0.0])
    # While it moves steadily the prediction is near: no more iterations than the budget.
    assert max(iterations[far][2:6]) <= TrackerConfig().iterations
    assert errors[far] < 0.95 * errors[0.0]


def test_a_coarse_level_stops_at_its_own_looser_tolerance(model):
    # Two levels a frame. The coarse level stops at epsilon * epsilon_level_factor: with a factor
    # so large that any step passes, it ends at min_iterations, and the fine level still brings
    # the pose to the accuracy of a full coarse budget. With factor 1 both levels share epsilon.
    cameras, frames = _qvga_take(model, 8, 6)
    iterations, errors = {}, {}
    for factor in (1.0, 1e6):
        cfg = TrackerConfig(use_constraints=False, pyramid_levels=2, epsilon_level_factor=factor, workers=0)
        results = _track_at_100_hz(model, cameras, cfg, frames)
        assert not any(r.lost for r in results)
        iterations[factor] = [r.iterations for r in results]
        errors[factor] = max(_err_mm(model, r.pose, _truth(i)) for i, r in enumerate(results))
    cfg = TrackerConfig()
    fine_most = 2 * cfg.iterations  # the fine level's budget, doubled after a far first step
    assert all(n <= cfg.min_iterations + fine_most for n in iterations[1e6])
    assert sum(iterations[1e6]) < sum(iterations[1.0])
    assert errors[1e6] < 10.0 and errors[1.0] < 10.0  # 7.2 and 6.2 mm here
    assert TrackerConfig().epsilon_level_factor == 2.0
    with pytest.raises(RegionError, match='epsilon_level_factor'):
        TrackerConfig(epsilon_level_factor=0.5)
