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


def test_a_refilled_buffer_is_flagged_only_when_its_frame_repeats() -> None:
    """A driver that writes every frame into the same buffer: new frames are not repeats (the
    tracker keeps a copy of every 7th row, not of the image), the same frame written again is one;
    a new array equal to the previous image but in a row the copy does not hold is compared in full."""
    rig = load_rig('lab4').scaled_to(80, 60)
    model = load_model('cyclist')
    cfg = TrackerConfig(iterations=1, min_iterations=1, limb_search=False, workers=0, frozen_after_frames=0)
    tracker = Tracker(model, list(rig.cameras), cfg)
    rng = np.random.default_rng(6)
    buffers = {c.name: np.zeros((60, 80, 3), np.uint8) for c in rig.cameras}
    repeated = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)

    def identical(frame: dict, k: int) -> list[str]:
        return [r for r in tracker.process(frame, 1_000 + k).reasons if 'identical' in r]

    try:
        flagged = []
        for k in range(5):
            for name, buf in buffers.items():
                buf[...] = repeated if (name == 'cam1' and k in (2, 3)) else rng.integers(0, 256, buf.shape, dtype=np.uint8)
            flagged.append(identical(dict(buffers), k))
        assert flagged == [[], [], [], ['cam1: image identical to the previous one (1 in a row)'], []]
        last = buffers['cam3'].copy()
        changed = last.copy()
        changed[1] += 1  # row 1: not one of every 7th
        fresh = {c.name: rng.integers(0, 256, (60, 80, 3), dtype=np.uint8) for c in rig.cameras}
        assert identical({**fresh, 'cam3': changed}, 5) == []
        fresh = {c.name: rng.integers(0, 256, (60, 80, 3), dtype=np.uint8) for c in rig.cameras}
        assert identical({**fresh, 'cam3': changed.copy()}, 6) == ['cam3: image identical to the previous one (1 in a row)']
    finally:
        tracker.close()
