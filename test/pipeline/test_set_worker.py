"""The tracker's decode and core threads: newest set first when live, every set in order on replay."""
from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass

from constrained_mocap_ros.pipeline.live import EffortLadder, KeepUp
from constrained_mocap_ros.pipeline.set_worker import SetWorker


@dataclass(frozen=True)
class Item:
    stamp_ns: int


class Log:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, msg: str) -> None:
        self.lines.append(msg)

    def error(self, msg: str) -> None:
        self.lines.append(msg)


def wait_until(condition, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, 'condition not reached'
        time.sleep(0.005)


class Harness:
    """A SetWorker whose core blocks on the first set until released."""

    def __init__(self, live: bool, fail_decode: set[int] = frozenset()) -> None:
        self.tracked: list[int] = []
        self.dropped: list[int] = []
        self.started = threading.Event()
        self.release = threading.Event()
        self.counters: collections.Counter = collections.Counter()
        self.log = Log()

        def decode(item: Item) -> dict[str, int]:
            if item.stamp_ns in fail_decode:
                raise ValueError('bad bytes')
            return {'cam0': item.stamp_ns}

        def process(item: Item, queued_at: float, images: dict[str, int]) -> None:
            assert images == {'cam0': item.stamp_ns}
            self.started.set()
            self.release.wait(10.0)
            self.tracked.append(item.stamp_ns)

        self.worker = SetWorker(decode, process, lambda item: self.dropped.append(item.stamp_ns), live=live,
                                queue_size=1, counters=self.counters, log=self.log)
        self.worker.start()

    def close(self) -> None:
        self.worker.close()


def test_live_tracks_the_newest_set_and_drops_the_ones_it_could_not_track():
    h = Harness(live=True)
    try:
        h.worker.submit(Item(1))
        assert h.started.wait(10.0)
        for stamp in (2, 3, 4, 5):
            h.worker.submit(Item(stamp))
        # Everything decoded: one set waits for the busy core, the others were dropped.
        wait_until(lambda: h.worker.queue_depth == 1 and len(h.dropped) == 3)
        h.release.set()
        wait_until(lambda: len(h.tracked) == 2)
    finally:
        h.close()
    assert h.tracked == [1, 5]
    assert sorted(h.dropped) == [2, 3, 4] and h.counters['sets_dropped'] == 3


def test_replay_tracks_every_set_in_order():
    h = Harness(live=False)
    try:
        for stamp in range(1, 7):
            h.worker.submit(Item(stamp))
        assert h.started.wait(10.0)
        h.release.set()
        wait_until(lambda: len(h.tracked) == 6)
    finally:
        h.close()
    assert h.tracked == [1, 2, 3, 4, 5, 6] and h.dropped == [] and h.counters['sets_dropped'] == 0


def test_a_set_that_cannot_be_decoded_is_counted_logged_and_dropped_and_the_next_is_tracked():
    h = Harness(live=False, fail_decode={2})
    h.release.set()
    try:
        for stamp in (1, 2, 3):
            h.worker.submit(Item(stamp))
        wait_until(lambda: len(h.tracked) == 2)
    finally:
        h.close()
    assert h.tracked == [1, 3] and h.dropped == [2]
    assert h.counters['processing_errors'] == 1
    assert any('frame set 2 not decodable' in line and 'bad bytes' in line for line in h.log.lines)


def test_a_source_that_decodes_itself_replaces_the_waiting_set_when_live():
    h = Harness(live=True)
    try:
        assert h.worker.submit_decoded(Item(1), {'cam0': 1})
        assert h.started.wait(10.0)
        for stamp in (2, 3):
            h.worker.submit_decoded(Item(stamp), {'cam0': stamp})
        h.release.set()
        wait_until(lambda: len(h.tracked) == 2)
    finally:
        h.close()
    assert h.tracked == [1, 3] and h.dropped == [2]
    assert not h.worker.submit_decoded(Item(4), {'cam0': 4})  # closed: the source stops


def test_a_stop_finishes_the_set_in_progress_and_drops_and_reports_the_waiting_ones():
    # A stop by hand (the tracker's close on SIGINT) while set 1 is being tracked and 2, 3 wait.
    h = Harness(live=False)
    h.worker.submit(Item(1))
    assert h.started.wait(10.0) and h.worker.busy
    for stamp in (2, 3):
        h.worker.submit(Item(stamp))
    wait_until(lambda: h.worker.queue_depth == 2)
    threading.Timer(0.3, h.release.set).start()  # the core finishes set 1 only after close() began
    summary = h.worker.close(timeout=10.0)
    assert summary.in_progress == Item(1) and summary.finished
    assert h.tracked == [1]
    assert summary.dropped == 2 and sorted(h.dropped) == [2, 3] and h.counters['sets_dropped'] == 2
    assert h.worker.close(timeout=1.0).dropped == 0  # idempotent: nothing counted twice
    assert h.counters['sets_dropped'] == 2


def test_a_second_stop_signal_leaves_the_set_in_progress_unfinished():
    h = Harness(live=True)
    try:
        h.worker.submit(Item(1))
        assert h.started.wait(10.0)
        give_up = threading.Event()
        give_up.set()
        start = time.monotonic()
        summary = h.worker.close(timeout=60.0, give_up=give_up)
        assert time.monotonic() - start < 30.0  # did not wait for the 60 s
        assert summary.in_progress == Item(1) and not summary.finished and h.tracked == []
        # Not published: dropped, acknowledged as such and counted.
        assert h.dropped == [1] and h.counters['sets_dropped'] == 1 and h.counters['sets_unfinished_at_stop'] == 1
    finally:
        h.release.set()


def test_a_stop_while_idle_has_nothing_in_progress():
    h = Harness(live=True)
    h.release.set()
    h.worker.submit(Item(1))
    wait_until(lambda: h.tracked == [1] and not h.worker.busy)
    summary = h.worker.close()
    assert summary.in_progress is None and summary.dropped == 0 and h.dropped == []


def test_keep_up_counts_steps_and_estimates_the_period_over_dropped_sets():
    keep = KeepUp(EffortLadder(behind_after=1, recover_after=2))
    counters: collections.Counter = collections.Counter()
    assert keep.tracked(0, 0.001, counters) is None  # no period yet
    counters['sets_dropped'] += 1  # one set dropped between the two tracked ones: period 10 ms, not 20
    change = keep.tracked(20_000_000, 0.015, counters)
    assert abs(keep.period_s - 0.010) < 1e-12
    assert change is not None and change.down and (change.before, change.after) == ('full', 'render_once')
    assert 'effort full -> render_once: 15 ms per set, input period 10 ms, 1 set(s) dropped' == change.message()
    assert keep.tracked(30_000_000, 0.001, counters) is None
    up = keep.tracked(40_000_000, 0.001, counters)
    assert up is not None and not up.down and keep.step == 'full'
    assert counters['effort_step_down'] == 1 and counters['effort_step_up'] == 1
    assert counters['sets_at_full'] == 2 and counters['sets_at_render_once'] == 2
    # Sets an in-process source went past unread are input frames too: two of them, period 10 ms.
    counters['source_sets_skipped'] += 2
    keep.tracked(70_000_000, 0.001, counters)
    assert abs(keep.period_s - 0.010) < 1e-12
    # A known input rate (an in-process file source) is used as it is, whatever the stamps say.
    known = KeepUp(known_period_s=1 / 30)
    known.tracked(0, 0.001, counters)
    known.tracked(500_000_000, 0.001, counters)
    assert known.period_s == 1 / 30
