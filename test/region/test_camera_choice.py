"""The cameras a tracker uses with ``camera_subset`` (region/camera_choice.py, Tracker.process)."""
from __future__ import annotations

import numpy as np

from constrained_mocap_ros.region import Tracker, TrackerConfig
from constrained_mocap_ros.region.camera_choice import spread_cameras

from .conftest import make_cameras, render


def _ring(n: int) -> dict[str, np.ndarray]:
    """n cameras on a circle around the origin, 1.5 m up, in order."""
    ang = 2 * np.pi * np.arange(n) / n
    return {f'cam{i}': np.array([4 * np.cos(a), 4 * np.sin(a), 1.5]) for i, a in enumerate(ang)}


def _mean_direction(centres: dict[str, np.ndarray], chosen: list[str]) -> float:
    pts = np.array(list(centres.values()))
    dirs = {n: (c - pts.mean(0)) / np.linalg.norm(c - pts.mean(0)) for n, c in centres.items()}
    return float(np.linalg.norm(np.mean([dirs[n] for n in chosen], axis=0)))


def test_the_subset_surrounds_the_athlete_and_is_shared_between_the_groups():
    centres = _ring(8)
    names = list(centres)
    # One group: every other camera of the ring (no two neighbours, views all around).
    chosen = spread_cameras(names, centres, 4)
    idx = [names.index(n) for n in chosen]
    assert len(chosen) == 4 and all((b - a) % 8 >= 2 for a, b in zip(idx, idx[1:] + idx[:1]))
    assert _mean_direction(centres, chosen) < 1e-9
    # Two processes: two cameras each, still all around.
    groups = [names[0::2], names[1::2]]
    chosen = spread_cameras(names, centres, 4, groups)
    assert sorted(sum(n in g for n in chosen) for g in groups) == [2, 2]
    assert _mean_direction(centres, chosen) < 1e-9
    # The same answer every time (the tracker keeps its subset), in rig order; all when not more.
    assert spread_cameras(names, centres, 4, groups) == chosen == sorted(chosen, key=names.index)
    assert spread_cameras(names[:3], centres, 4) == names[:3]
    assert spread_cameras(names, centres, 0) == names
    # A lost camera is replaced from the others, not by its neighbour twice.
    without = [n for n in names if n != chosen[0]]
    assert len(set(spread_cameras(without, centres, 4))) == 4


def test_the_tracker_uses_the_subset_and_says_so_without_calling_the_others_missing(model):
    cameras = make_cameras(n=5)
    truth = model.tree.zero_pose()
    rng = np.random.default_rng(3)
    images = {c.name: render(model, c, truth, rng) for c in cameras}
    tracker = Tracker(model, cameras, TrackerConfig(use_constraints=False, camera_subset=3, workers=0), truth)
    try:
        res = tracker.process(images, 1)
        assert len(res.cameras_used) == 3 and res.cameras_missing == ()
        rested = sorted(set(images) - set(res.cameras_used))
        assert any(f'tracked with 3 of 5 cameras (camera_subset 3): {", ".join(rested)} not used' in r
                   for r in res.reasons)
        assert tracker.counters['frames_camera_subset'] == 1 and not res.lost
        # Back to every camera: the config is read per frame (the live effort steps change it).
        from dataclasses import replace

        tracker.config = replace(tracker.config, camera_subset=0)
        res = tracker.process(images, 2)
        assert len(res.cameras_used) == 5 and tracker.counters['frames_camera_subset'] == 1
    finally:
        tracker.close()
