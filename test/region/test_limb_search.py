"""The limb search on its own: which segments it searches, when, and what it keeps."""
from __future__ import annotations

import numpy as np

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.region import TrackerConfig
from constrained_mocap_ros.region.forces import ContourForces
from constrained_mocap_ros.region.limb_search import LimbSearch


def _forces(agreeing: list[int], disagreeing: list[int]) -> dict[str, ContourForces]:
    """Ten samples per listed segment; agreeing ones on the contour, the others 3 px off."""
    segs = np.repeat(agreeing + disagreeing, 10).astype(np.intp)
    shift = np.where(np.isin(segs, disagreeing), 3.0, 0.0)
    n = len(segs)
    return {'cam': ContourForces(np.zeros((n, 2)), np.zeros((n, 2)), shift, np.ones(n), segs,
                                 np.zeros((n, 3)), np.zeros(n))}


def test_a_disagreeing_limb_moves_to_the_energy_peak(model):
    target = np.array([-0.4, 0.0, 0.4])
    calls = []

    def energy(pose: Pose) -> float:
        calls.append(pose.theta.copy())
        return -1e3 * float(np.sum((pose.theta - target) ** 2))

    search = LimbSearch(model.tree, np.zeros(3), TrackerConfig(limb_search_deltas=(0.4,)).limb_search_config())
    found = search.search(Pose(np.eye(4), np.zeros(3)), _forces([0, 1], [2]), 1, energy)
    assert found is not None
    pose, moved = found
    # One coordinate step per joint of the chain (upper arm, forearm), each to the better trial.
    np.testing.assert_allclose(pose.theta, target)
    assert moved == 'shoulder_y, elbow'
    # Agreeing everywhere: nothing is searched and no energy is evaluated.
    calls.clear()
    assert search.search(Pose(np.eye(4), np.zeros(3)), _forces([0, 1, 2], []), 2, energy) is None
    assert not calls


def test_a_chronically_disagreeing_segment_is_retried_only_every_interval(model):
    evaluations = []

    def energy(pose: Pose) -> float:
        evaluations.append(1)
        return 0.0  # no hypothesis ever gains: nothing moves

    cfg = TrackerConfig(limb_retry_interval=3, limb_retry_max_interval=3).limb_search_config()
    search = LimbSearch(model.tree, np.zeros(3), cfg)
    searched = []
    for frame in range(1, 8):
        evaluations.clear()
        assert search.search(Pose(np.eye(4), np.zeros(3)), _forces([0, 1], [2]), frame, energy) is None
        searched.append(bool(evaluations))
    assert searched == [True, False, False, True, False, False, True]


def test_a_segment_whose_searches_move_nothing_is_searched_ever_less_often_until_one_moves_it(model):
    gaining = set()  # frames whose energy has a peak away from the current angles
    evaluations = []

    def energy(pose: Pose) -> float:
        evaluations.append(1)
        if frame in gaining:
            return -1e3 * float(np.sum((pose.theta - np.array([0.0, 0.0, 0.4])) ** 2))
        return 0.0

    cfg = TrackerConfig(limb_retry_interval=1, limb_retry_max_interval=4).limb_search_config()
    search = LimbSearch(model.tree, np.zeros(3), cfg)
    searched = []
    for frame in range(1, 20):
        evaluations.clear()
        if frame == 15:
            gaining.add(frame)
        # Agreement recovers at frame 9 only: its drop at 10 does not search before the interval is up.
        agreeing, disagreeing = ([0, 1, 2], []) if frame == 9 else ([0, 1], [2])
        found = search.search(Pose(np.eye(4), np.zeros(3)), _forces(agreeing, disagreeing), frame, energy)
        assert (found is not None) == (frame == 15)
        if evaluations:
            searched.append(frame)
    # Intervals 2, 4, 4 (the cap), ... after searches that move nothing; 1 after frame 15's, which moves it.
    assert searched == [1, 3, 7, 11, 15, 16, 18]


def test_the_root_segment_is_never_searched(model):
    search = LimbSearch(model.tree, np.zeros(3), TrackerConfig().limb_search_config())
    assert search.search(Pose(np.eye(4), np.zeros(3)), _forces([1, 2], [0]), 1, lambda pose: 0.0) is None
