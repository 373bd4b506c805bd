"""Fault injection, a frozen camera is noticed (issue 17).

A camera repeating its last image (a stalled driver) used to be tracked as if live: no reason, no
counter, and the stale view pulled the pose (MPJPE 22.9 vs 16.9 mm). Each repeat is now flagged,
and after ``frozen_after_frames`` identical images the camera gets weight 0 until it changes.
"""
from __future__ import annotations

import numpy as np

from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.model import load_model
from constrained_mocap_ros.region import Tracker, TrackerConfig


def test_repeated_images_are_flagged_and_the_frozen_camera_is_left_out() -> None:
    rig = load_rig('lab4').scaled_to(80, 60)
    model = load_model('cyclist')
    cfg = TrackerConfig(iterations=2, min_iterations=1, limb_search=False, workers=0, frozen_after_frames=2)
    tracker = Tracker(model, list(rig.cameras), cfg)
    rng = np.random.default_rng(5)
    frozen = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    try:
        results = []
        for k in range(5):
            frame = {c.name: rng.integers(0, 256, (60, 80, 3), dtype=np.uint8) for c in rig.cameras}
            frame['cam2'] = frozen.copy() if k < 4 else rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
            results.append(tracker.process(frame, 1_000 + k))
        reasons = [[r for r in res.reasons if r.startswith('cam2')] for res in results]
        assert reasons[0] == []
        assert reasons[1] == ['cam2: image identical to the previous one (1 in a row)']
        assert reasons[2] == ['cam2: frozen camera (2 identical images in a row); not used']
        assert reasons[3] == ['cam2: frozen camera (3 identical images in a row); not used']
        assert reasons[4] == []  # a new image: live again
        assert [('cam2' in res.cameras_missing) for res in results] == [False, False, True, True, False]
        assert tracker.counters['repeated_images'] == 3 and tracker.counters['frozen_camera'] == 2
        assert not any(r for res in results for r in res.reasons if r.startswith(('cam0', 'cam1', 'cam3')) and 'identical' in r)
    finally:
        tracker.close()
