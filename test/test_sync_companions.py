"""FrameGrouper companion mode: a camera's keypoints join its frame set by stamp, never holding it forever."""
from __future__ import annotations

import pytest

from constrained_mocap_ros.sync import FrameGrouper, SyncError

MS = 1_000_000
CAMS = ('a', 'b')


def grouper(timeout_ms: float = 100.0) -> FrameGrouper[str]:
    return FrameGrouper(CAMS, slop_ns=5 * MS, companion_timeout_ns=int(timeout_ms * MS))


def images(g: FrameGrouper[str], stamp: int, now: int) -> list:
    out = []
    for cam in CAMS:
        out += g.add(cam, stamp, f'{cam}{stamp}', now_ns=now)[1]
    return out


def test_a_set_waits_for_its_keypoints_and_carries_them():
    g = grouper()
    assert images(g, 1000 * MS, 0) == []  # complete, held for the keypoints
    assert g.held == 1
    assert g.add_companion('a', 1000 * MS, 'kp_a', now_ns=10 * MS) == ('next', [])
    verdict, sets = g.add_companion('b', 1000 * MS, 'kp_b', now_ns=20 * MS)
    assert verdict == 'next'
    [fs] = sets
    assert fs.messages == {'a': 'a1000000000', 'b': 'b1000000000'}
    assert fs.companions == {'a': 'kp_a', 'b': 'kp_b'}
    assert fs.companions_missing == ()
    assert g.companion_stats.matched == {'a': 1, 'b': 1}


def test_keypoints_that_come_first_wait_for_their_images():
    g = grouper()
    g.add_companion('a', 1000 * MS + 2 * MS, 'kp_a', now_ns=0)  # within the slop of the image stamp
    g.add_companion('b', 1000 * MS, 'kp_b', now_ns=0)
    [fs] = images(g, 1000 * MS, 1 * MS)
    assert fs.companions == {'a': 'kp_a', 'b': 'kp_b'}


def test_missing_keypoints_release_the_set_after_the_timeout_and_are_counted():
    g = grouper(timeout_ms=100)
    assert images(g, 1000 * MS, 0) == []
    g.add_companion('a', 1000 * MS, 'kp_a', now_ns=1 * MS)
    assert g.poll(99 * MS) == []  # still waiting for b's keypoints
    [fs] = g.poll(100 * MS)
    assert fs.companions == {'a': 'kp_a'}
    assert fs.companions_missing == ('b',)
    assert g.companion_stats.timed_out == {'a': 0, 'b': 1}
    # b's keypoints come after their set was tracked: dropped, counted late.
    assert g.add_companion('b', 1000 * MS, 'kp_b', now_ns=150 * MS) == ('late', [])
    assert g.companion_stats.late['b'] == 1


def test_a_later_keypoint_message_settles_the_earlier_set_without_waiting():
    g = grouper(timeout_ms=10_000)
    images(g, 1000 * MS, 0)
    images(g, 1040 * MS, 1 * MS)
    assert g.held == 2
    g.add_companion('a', 1000 * MS, 'kp_a0', now_ns=2 * MS)
    # b skipped frame 1000 (its detector was busy) and answers frame 1040: 1000 will not come.
    verdict, sets = g.add_companion('b', 1040 * MS, 'kp_b1', now_ns=3 * MS)
    assert verdict == 'next'
    assert [fs.companions for fs in sets] == [{'a': 'kp_a0'}]
    assert sets[0].companions_missing == ('b',)
    _, sets = g.add_companion('a', 1040 * MS, 'kp_a1', now_ns=4 * MS)
    assert [fs.companions for fs in sets] == [{'a': 'kp_a1', 'b': 'kp_b1'}]
    assert g.held == 0


def test_sets_are_released_in_order_even_when_a_later_one_is_complete_first():
    g = grouper()
    images(g, 1000 * MS, 0)
    images(g, 1040 * MS, 40 * MS)
    g.add_companion('a', 1000 * MS, 'x', now_ns=41 * MS)
    g.add_companion('a', 1040 * MS, 'y', now_ns=42 * MS)
    # b's keypoints of frame 1000 are still on their way: nothing may overtake that set.
    assert g.poll(50 * MS) == []
    sets = g.poll(100 * MS)
    assert [min(fs.stamps.values()) for fs in sets] == [1000 * MS]  # the first timed out; the second waits on
    assert g.held == 1


def test_without_companion_mode_sets_pass_through_and_add_companion_refuses():
    g = FrameGrouper(CAMS, slop_ns=5 * MS)
    [fs] = images(g, 1000 * MS, 0)
    assert fs.companions == {} and fs.companions_missing == ()
    with pytest.raises(SyncError, match='companion mode'):
        g.add_companion('a', 1000 * MS, 'kp', now_ns=0)


def test_finish_releases_held_sets_with_their_missing_companions():
    g = grouper(timeout_ms=10_000)
    images(g, 1000 * MS, 0)
    [fs] = g.finish()
    assert fs.companions_missing == ('a', 'b')
