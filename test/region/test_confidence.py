"""The one agreement test and what is counted with it."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.region.confidence import (
    AGREEMENT_SHIFT_PX,
    DECIDED_WEIGHT,
    agreement_fraction,
    frame_score,
    sample_agreement,
    segment_agreement,
    segment_agreement_counts,
)
from constrained_mocap_ros.region.forces import ContourForces


def _forces(shift, weights, segments) -> ContourForces:
    n = len(shift)
    return ContourForces(np.zeros((n, 2)), np.zeros((n, 2)), np.asarray(shift, float), np.asarray(weights, float),
                         np.asarray(segments, np.intp), np.zeros((n, 3)), np.zeros(n))


def test_a_sample_agrees_when_near_the_contour_and_decided():
    fc = _forces([0.0, AGREEMENT_SHIFT_PX, -AGREEMENT_SHIFT_PX - 0.01, 0.2, -1.0],
                 [1.0, 0.9, 1.0, DECIDED_WEIGHT, 0.6], [0, 0, 0, 0, 0])
    assert sample_agreement(fc).tolist() == [True, True, False, False, True]


def test_counts_per_segment_and_over_all_cameras():
    forces = {
        'a': _forces([0.0, 3.0, 0.5], [1.0, 1.0, 1.0], [0, 1, 1]),
        'b': _forces([0.0, 0.0], [1.0, 0.1], [1, 2]),
        'empty': _forces([], [], []),
    }
    agree, count = segment_agreement_counts(forces, 4)
    assert agree.tolist() == [1, 2, 0, 0] and count.tolist() == [1, 3, 1, 0]
    np.testing.assert_allclose(segment_agreement(forces, 4, min_samples=2), [1.0, 2 / 3, 1.0, 1.0])
    np.testing.assert_allclose(segment_agreement(forces, 4, min_samples=1), [1.0, 2 / 3, 0.0, 1.0])
    assert agreement_fraction(forces) == pytest.approx(3 / 5)
    assert agreement_fraction({}) == 0.0


def test_frame_score_multiplies_agreement_by_the_worst_used_constraint():
    forces = {'a': _forces([0.0, 2.0, -1.0, 0.5], [1.0, 1.0, 1.0, 0.2], [0, 0, 0, 0])}
    dists = {'used': np.array([0.01, 0.05]), 'unused': np.array([9.0]), 'empty': np.zeros(0)}
    score = frame_score(forces, dists, ['used', 'empty'], tolerance_m=0.05)
    assert score.n_samples == 4 and score.residual_px == pytest.approx(3.5 / 4)
    assert score.confidence == pytest.approx(0.5 * np.exp(-1.0))
    assert frame_score(forces, dists, [], 0.05).confidence == pytest.approx(0.5)
    assert frame_score({}, dists, [], 0.05).confidence == 0.0


def test_the_frame_score_takes_its_own_agreement_tolerance():
    # The frame's confidence tolerates a model outline 2-3 px off a real body (agreement_px 2.5);
    # the default is the per-segment 1.5 px.
    forces = {'a': _forces([0.0, 2.0, -2.4, 3.0], [1.0, 1.0, 1.0, 1.0], [0, 0, 0, 0])}
    assert frame_score(forces, {}, [], 0.05).confidence == pytest.approx(0.25)
    assert frame_score(forces, {}, [], 0.05, agreement_px=2.5).confidence == pytest.approx(0.75)
