"""Approximate-time grouping against hand-made cases (message_filters semantics)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from constrained_mocap_ros.sync import RESTART_JUMP_NS, ApproximateTimeSynchronizer, FrameGrouper, SyncError, stamp_order

MS = 1_000_000


def reference_message_filters(keys, events, queue_size, slop_ns):
    """Literal port of message_filters.ApproximateTimeSynchronizer.add (integer stamps).

    Returns the emitted sets as lists of (key, stamp).
    """
    queues = [{} for _ in keys]
    out = []
    for key, stamp in events:
        index = keys.index(key)
        my_queue = queues[index]
        my_queue[stamp] = (key, stamp)
        while len(my_queue) > queue_size:
            del my_queue[min(my_queue)]
        search_queues = queues[:index] + queues[index + 1 :]
        stamps = []
        empty = False
        for queue in search_queues:
            topic_stamps = []
            for s in queue:
                delta = abs(s - stamp)
                if delta > slop_ns:
                    continue
                topic_stamps.append((s, delta))
            if not topic_stamps:
                empty = True
                break
            topic_stamps = sorted(topic_stamps, key=lambda x: x[1])
            stamps.append(topic_stamps)
        if empty:
            continue
        for vv in itertools.product(*[list(zip(*s, strict=True))[0] for s in stamps]):
            vv = list(vv)
            vv.insert(index, stamp)
            qt = list(zip(queues, vv, strict=True))
            if (max(vv) - min(vv)) < slop_ns and all(t in q for q, t in qt):
                out.append([q[t] for q, t in qt])
                for q, t in qt:
                    del q[t]
                break
    return out


def run(sync, events):
    sets = []
    for key, stamp in events:
        sets.extend(sync.add(key, stamp, (key, stamp)))
    return sets


def test_exact_stamps_group_in_key_order():
    sync = ApproximateTimeSynchronizer(['a', 'b', 'c'], queue_size=5, slop_ns=0)
    sets = run(sync, [('c', 10), ('a', 10), ('b', 10), ('a', 20), ('b', 20)])
    assert len(sets) == 1
    assert list(sets[0].stamps) == ['a', 'b', 'c']
    assert sets[0].messages == {'a': ('a', 10), 'b': ('b', 10), 'c': ('c', 10)}
    assert sets[0].complete and sets[0].stamp_ns == 10 and sets[0].spread_ns == 0
    assert sync.queued('a') == [20] and sync.queued('b') == [20] and sync.queued('c') == []


def test_jitter_within_slop_groups_and_beyond_slop_does_not():
    sync = ApproximateTimeSynchronizer(['a', 'b'], queue_size=10, slop_ns=5 * MS)
    sets = run(sync, [('a', 100 * MS), ('b', 104 * MS)])
    assert [s.stamps for s in sets] == [{'a': 100 * MS, 'b': 104 * MS}]
    assert sets[0].spread_ns == 4 * MS and sets[0].stamp_ns == 104 * MS
    # Exactly the slop: message_filters requires spread < slop.
    assert run(sync, [('a', 200 * MS), ('b', 205 * MS)]) == []
    assert run(sync, [('a', 300 * MS), ('b', 306 * MS)]) == []
    assert sync.stats.complete_sets == 1


def test_dropped_frame_skips_that_set_and_keeps_the_rest():
    sync = ApproximateTimeSynchronizer(['a', 'b'], queue_size=3, slop_ns=2 * MS)
    period = 10 * MS
    events = []
    for i in range(6):
        events.append(('a', i * period))
        if i != 2:  # camera b dropped frame 2
            events.append(('b', i * period + MS))
    sets = run(sync, events)
    assert [s.stamps['a'] for s in sets] == [0, 10 * MS, 30 * MS, 40 * MS, 50 * MS]
    # The orphan a@20 ms waits in the queue until overflow pushes it out (message_filters).
    assert sync.queued('a') == [20 * MS]
    run(sync, [('a', 60 * MS), ('a', 70 * MS), ('a', 80 * MS)])
    assert sync.queued('a') == [60 * MS, 70 * MS, 80 * MS]
    assert sync.stats.dropped['a'] == 1


def test_out_of_order_arrival_still_pairs_by_stamp():
    sync = ApproximateTimeSynchronizer(['a', 'b'], queue_size=5, slop_ns=3 * MS)
    sets = run(sync, [('a', 20 * MS), ('a', 10 * MS), ('b', 11 * MS), ('b', 21 * MS)])
    assert [s.stamps for s in sets] == [{'a': 10 * MS, 'b': 11 * MS}, {'a': 20 * MS, 'b': 21 * MS}]


def test_closest_candidate_wins():
    sync = ApproximateTimeSynchronizer(['a', 'b'], queue_size=5, slop_ns=10 * MS)
    sets = run(sync, [('b', 92 * MS), ('b', 99 * MS), ('b', 108 * MS), ('a', 100 * MS)])
    assert sets[0].stamps == {'a': 100 * MS, 'b': 99 * MS}


def test_queue_overflow_drops_smallest_stamp_not_oldest_arrival():
    sync = ApproximateTimeSynchronizer(['a', 'b'], queue_size=2, slop_ns=5)
    run(sync, [('a', 30), ('a', 10), ('a', 20)])
    assert sync.queued('a') == [20, 30]
    assert sync.stats.dropped['a'] == 1
    sets = run(sync, [('b', 10)])
    assert sets == []
    assert sync.stats.received == {'a': 3, 'b': 1}


def test_same_stamp_replaces_queued_message():
    sync = ApproximateTimeSynchronizer(['a', 'b'], queue_size=4, slop_ns=0)
    sync.add('a', 5, 'first')
    sync.add('a', 5, 'second')
    (frame_set,) = sync.add('b', 5, 'b')
    assert frame_set.messages['a'] == 'second'
    assert sync.stats.dropped['a'] == 1


def test_matches_literal_message_filters_port_on_random_streams():
    rng = np.random.default_rng(7)
    keys = ['c0', 'c1', 'c2']
    for trial in range(20):
        events = []
        for i in range(40):
            for key in keys:
                if rng.random() < 0.15:
                    continue  # dropped frame
                events.append((key, int(i * 10 * MS + rng.integers(-3 * MS, 3 * MS))))
        # Shuffle locally: out-of-order arrival within a window of a few messages.
        order = np.argsort(np.arange(len(events)) + rng.uniform(0, 4, len(events)))
        events = [events[j] for j in order]
        queue_size = int(rng.integers(1, 6))
        slop = int(rng.integers(1, 8)) * MS
        sync = ApproximateTimeSynchronizer(keys, queue_size=queue_size, slop_ns=slop)
        ours = [[s.messages[k] for k in keys] for s in run(sync, events)]
        expected = reference_message_filters(keys, events, queue_size, slop)
        assert ours == expected, f'trial {trial}'


def test_partial_timeout_tracks_with_the_other_cameras_and_reports_the_missing_one():
    sync = ApproximateTimeSynchronizer(['a', 'b', 'c'], queue_size=5, slop_ns=2 * MS, partial_timeout_ns=50 * MS)
    sets = []
    for i in range(4):
        t = i * 10 * MS
        now = t + MS
        sets += sync.add('a', t, ('a', t), now_ns=now)
        sets += sync.add('b', t + MS // 2, ('b', t), now_ns=now)
        if i < 2:
            sets += sync.add('c', t, ('c', t), now_ns=now)
    assert [s.complete for s in sets] == [True, True]
    # Camera c stopped: nothing until the 50 ms timeout of the set at 20 ms.
    assert sync.poll(69 * MS) == []
    partial = sync.poll(71 * MS)
    assert len(partial) == 1
    assert partial[0].missing == ('c',)
    assert partial[0].stamps == {'a': 20 * MS, 'b': 20 * MS + MS // 2}
    partial += sync.poll(200 * MS)
    assert [s.stamps['a'] for s in partial] == [20 * MS, 30 * MS]
    assert sync.stats.partial_sets == 2 and sync.stats.missing == {'a': 0, 'b': 0, 'c': 2}
    # c, missing from the partial sets and silent since, is absent: a and b make a set without waiting for it.
    assert sync.absent() == ('c',)
    sets = sync.add('a', 40 * MS, 'a', now_ns=201 * MS) + sync.add('b', 40 * MS, 'b', now_ns=201 * MS)
    assert [(s.stamps, s.missing) for s in sets] == [({'a': 40 * MS, 'b': 40 * MS}, ('c',))]
    # c comes back: its image of that frame is too late (dropped); from the next frame on, complete sets.
    assert sync.add('c', 40 * MS, 'c', now_ns=202 * MS) == [] and sync.stats.dropped['c'] == 1
    assert sync.absent() == ()
    sets = sync.add('a', 50 * MS, 'a', now_ns=211 * MS) + sync.add('b', 50 * MS, 'b', now_ns=211 * MS)
    assert sets == []
    sets += sync.add('c', 50 * MS, 'c', now_ns=212 * MS)
    assert [s.complete for s in sets] == [True]


def test_a_dead_camera_on_a_fast_rig_costs_no_frame_set_of_the_others():
    # 100 Hz, queue 10 (0.1 s) against the 0.3 s partial wait: camera c dies after frame 4.
    # Overflowing queues seed partial sets instead of dropping images, and once c has been
    # silent for the partial wait, sets go out as soon as a and b are there.
    sync = ApproximateTimeSynchronizer(['a', 'b', 'c'], queue_size=10, slop_ns=2 * MS, partial_timeout_ns=300 * MS)
    sets = []
    for i in range(100):
        t = i * 10 * MS
        sets += sync.add('a', t, i, now_ns=t + MS) + sync.add('b', t, i, now_ns=t + 2 * MS)
        if i < 5:
            sets += sync.add('c', t, i, now_ns=t + 3 * MS)
    assert [s.messages['a'] for s in sets] == list(range(100))
    assert all(s.missing == ('c',) for s in sets[5:]) and sync.stats.dropped == {'a': 0, 'b': 0, 'c': 0}
    assert sync.absent() == ('c',)


def test_sets_leave_without_an_absent_camera_as_soon_as_the_others_are_there():
    sync = ApproximateTimeSynchronizer(['a', 'b', 'c'], queue_size=10, slop_ns=2 * MS, partial_timeout_ns=300 * MS)
    left_at = {}  # frame -> now (ms) when its set was emitted
    for i in range(60):
        t = i * 10 * MS
        for k, key in enumerate(('a', 'b', 'c')):
            if key == 'c' and i >= 5:
                continue
            for s in sync.add(key, t, i, now_ns=t + (k + 1) * MS):
                left_at[s.messages['a']] = t // MS + k + 1
    assert sorted(left_at) == list(range(60))
    # Frames 5-14 waited for c until a's queue overflowed (frame 15 came); from then on each
    # frame leaves with its b image, 2 ms after its stamp.
    assert left_at[5] == 151 and left_at[14] == 152
    assert all(left_at[i] == 10 * i + 2 for i in range(15, 60))
    # All inputs pausing together marks none absent: the next frame waits for every camera.
    sync = ApproximateTimeSynchronizer(['a', 'b'], queue_size=10, slop_ns=2 * MS, partial_timeout_ns=300 * MS)
    assert [s.complete for s in sync.add('a', 0, 0, now_ns=0) + sync.add('b', 0, 0, now_ns=1)] == [True]
    assert sync.add('a', 10**9, 1, now_ns=10**9) == [] and sync.absent() == ()
    assert [s.complete for s in sync.add('b', 10**9, 1, now_ns=10**9 + 1)] == [True]


def test_partial_mode_never_goes_back_in_time():
    sync = ApproximateTimeSynchronizer(['a', 'b'], queue_size=5, slop_ns=MS, partial_timeout_ns=10 * MS)
    sync.add('a', 0, 'a0', now_ns=0)
    (late,) = sync.poll(20 * MS)
    assert late.missing == ('b',) and late.stamps == {'a': 0}
    # b's frame at 0 arrives too late: its set was already emitted partially; it is dropped.
    assert sync.add('b', 0, 'b0', now_ns=20 * MS) == [] and sync.stats.dropped['b'] == 1
    sync.add('a', 100 * MS, 'a1', now_ns=20 * MS)
    sync.add('b', 200 * MS, 'b2', now_ns=21 * MS)
    sets = sync.add('b', 100 * MS, 'b1', now_ns=22 * MS)
    assert [s.stamps for s in sets] == [{'a': 100 * MS, 'b': 100 * MS}]
    assert sync.queued('b') == [200 * MS]
    sets = sync.add('b', -5, 'b-old', now_ns=23 * MS)
    assert sets == []


def test_camera_arriving_after_its_partial_set_does_not_make_a_second_set():
    # Under load one camera's image of a frame comes after the partial timeout: the frame was
    # tracked without it, so the late image must not seed a set of its own for the same frame
    # (a replayed 8-frame bag once gave 9 results that way).
    sync = ApproximateTimeSynchronizer(['a', 'b'], queue_size=5, slop_ns=2 * MS, partial_timeout_ns=10 * MS)
    sets = sync.add('a', 0, 'a0', now_ns=0)
    sets += sync.poll(11 * MS)
    assert [s.missing for s in sets] == [('b',)]
    assert sync.add('b', MS, 'b0-late', now_ns=12 * MS) == []
    assert sync.poll(100 * MS) == []
    assert sync.stats.dropped['b'] == 1
    # The next frame pairs normally, and a looping bag (stamps back by > 1 s) starts over.
    assert [s.complete for s in sync.add('a', 10 * MS, 'a1', now_ns=101 * MS) + sync.add('b', 10 * MS, 'b1', now_ns=101 * MS)] == [True]
    sync.add('a', 5 * 10**9, 'a2', now_ns=102 * MS)
    sync.add('b', 5 * 10**9, 'b2', now_ns=102 * MS)
    looped = sync.add('a', 0, 'a0-again', now_ns=103 * MS) + sync.add('b', 0, 'b0-again', now_ns=103 * MS)
    assert [s.complete for s in looped] == [True]


def test_min_inputs_drops_lonely_seeds():
    sync = ApproximateTimeSynchronizer(['a', 'b', 'c'], queue_size=5, slop_ns=MS, partial_timeout_ns=5, min_inputs=2)
    sync.add('a', 0, 'a', now_ns=0)
    assert sync.poll(10) == []
    assert sync.stats.dropped['a'] == 1 and sync.queued('a') == []


@pytest.mark.parametrize(
    ('kwargs', 'text'),
    [
        ({'keys': [], 'queue_size': 1, 'slop_ns': 0}, 'keys is empty'),
        ({'keys': ['a', 'a'], 'queue_size': 1, 'slop_ns': 0}, 'duplicates'),
        ({'keys': ['a'], 'queue_size': 0, 'slop_ns': 0}, 'queue_size'),
        ({'keys': ['a'], 'queue_size': 1, 'slop_ns': -1}, 'slop_ns'),
        ({'keys': ['a'], 'queue_size': 1, 'slop_ns': 0, 'partial_timeout_ns': 0}, 'partial_timeout_ns'),
        ({'keys': ['a'], 'queue_size': 1, 'slop_ns': 0, 'min_inputs': 2}, 'min_inputs'),
    ],
)
def test_bad_configuration_is_rejected(kwargs, text):
    with pytest.raises(SyncError, match=text):
        ApproximateTimeSynchronizer(**kwargs)


def test_unknown_input_is_rejected():
    sync = ApproximateTimeSynchronizer(['a'], queue_size=1, slop_ns=0)
    with pytest.raises(SyncError, match="unknown input 'z'"):
        sync.add('z', 0, None)


def test_a_frame_missing_a_camera_is_tracked_partially_once_the_next_frame_is_complete():
    sync = ApproximateTimeSynchronizer(['a', 'b', 'c'], queue_size=5, slop_ns=2 * MS, partial_timeout_ns=300 * MS)
    assert sync.add('a', 0, 'a0', now_ns=0) + sync.add('c', MS, 'c0', now_ns=1 * MS) == []  # b0 was lost
    sets = sync.add('a', 33 * MS, 'a1', now_ns=33 * MS) + sync.add('b', 33 * MS, 'b1', now_ns=34 * MS)
    assert sets == []
    sets = sync.add('c', 34 * MS, 'c1', now_ns=35 * MS)  # frame 1 complete: frame 0 can never be
    assert [(s.stamps, s.missing) for s in sets] == [
        ({'a': 0, 'c': MS}, ('b',)),
        ({'a': 33 * MS, 'b': 33 * MS, 'c': 34 * MS}, ()),
    ]
    assert sync.stats.partial_sets == 1 and sync.stats.complete_sets == 1 and sync.stats.dropped['a'] == 0
    # Without partial mode (message_filters) the lonely frame 0 is never emitted.
    plain = ApproximateTimeSynchronizer(['a', 'b'], queue_size=5, slop_ns=2 * MS)
    plain.add('a', 0, 'a0')
    assert [s.stamps for s in plain.add('a', 33 * MS, 'a1') + plain.add('b', 33 * MS, 'b1')] == [{'a': 33 * MS, 'b': 33 * MS}]
    assert plain.flush() == [] and plain.queued('a') == [0]


def test_stamp_order_accepts_later_stamps_and_restarts_and_refuses_late_ones():
    assert stamp_order(None, 5) == 'next'
    assert stamp_order(5, 6) == 'next'
    assert stamp_order(5, 5) == 'late' and stamp_order(5, 4) == 'late'
    assert stamp_order(RESTART_JUMP_NS + 10, 10) == 'late'  # exactly the jump: not yet a restart
    assert stamp_order(RESTART_JUMP_NS + 10, 9) == 'restart'


def test_frame_grouper_drops_an_image_older_than_its_cameras_previous_one():
    grouper = FrameGrouper(['a', 'b'], slop_ns=2 * MS, partial_timeout_ns=100 * MS)
    assert grouper.add('a', 10 * MS, 'a1', now_ns=0) == ('next', [])
    assert grouper.add('a', 0, 'a0-late', now_ns=1 * MS) == ('late', [])
    order, sets = grouper.add('b', 10 * MS, 'b1', now_ns=2 * MS)
    assert order == 'next' and [s.messages for s in sets] == [{'a': 'a1', 'b': 'b1'}]
    assert grouper.late == {'a': 1, 'b': 0} and grouper.previous_stamp_ns('a') == 10 * MS
    # A looping bag starts over: accepted, counted, grouped again.
    order, _ = grouper.add('a', 10 * MS - 2 * RESTART_JUMP_NS, 'a-loop', now_ns=3 * MS)
    assert order == 'restart' and grouper.restarts == {'a': 1, 'b': 0}
    assert [s.missing for s in grouper.finish()] == [('b',)]
    with pytest.raises(SyncError, match="unknown input 'z'"):
        grouper.add('z', 0, None, now_ns=0)
