"""Approximate-time grouping of per-camera messages into frame sets (no rclpy).

The complete-set policy is the one of message_filters' Python
``ApproximateTimeSynchronizer`` (``message_filters/__init__.py``), restated on
integer-nanosecond stamps:

* every input (camera) has a queue keyed by header stamp; a message whose stamp is
  already queued on that input replaces the queued one;
* when a queue holds more than ``queue_size`` messages, the one with the *smallest
  stamp* is dropped (not the oldest arrival), so out-of-order arrival is handled;
* on each new message with stamp ``t``, the other queues' stamps within ``slop`` of
  ``t`` are candidates, each queue's sorted by ``|s - t|``; the combinations are
  tried in ``itertools.product`` order and the first whose spread
  ``max - min`` is strictly below ``slop`` is emitted and its messages removed. If
  some queue has no candidate, nothing is emitted.

Older unmatched messages stay queued until overflow pushes them out, exactly like
message_filters. Two additions, both off by default, serve a live tracker:

* ``partial_timeout_ns``: a message that waited that long (receive time, given by the
  caller as ``now_ns``) without being part of a complete set seeds a *partial* set
  with the closest message of each other queue that fits within the slop; inputs
  without one are listed in :attr:`FrameSet.missing`. :meth:`ApproximateTimeSynchronizer.poll`
  emits those sets; the tracker then tracks with the cameras it has and reports the
  missing ones.
* ``drop_stale``: after a set is emitted, queued messages with a stamp below the
  set's smallest stamp are dropped (and counted), and so is every later message that
  would have fitted an emitted set (stamp within the slop of its smallest stamp, or not
  after its largest): emitted sets never go back in time, and a camera that arrives after
  its partial set was emitted does not seed a second set for the same frame. A jump back
  by more than :data:`RESTART_JUMP_NS` is a restart (a looping bag), not a stale message.
  Partial mode turns this on.

Every dropped message is counted per input in :attr:`SyncStats.dropped`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from constrained_mocap_ros.errors import MocapError

__all__ = ['RESTART_JUMP_NS', 'ApproximateTimeSynchronizer', 'FrameSet', 'SyncError', 'SyncStats']

K = TypeVar('K', bound=Hashable)

#: A stamp this far (ns) below the last emitted set restarts the stream (a looping bag or a
#: camera reset) instead of counting as stale; the tracker node uses the same one second.
RESTART_JUMP_NS = 1_000_000_000


class SyncError(MocapError):
    """Invalid synchronizer configuration or an unknown input key."""


@dataclass(frozen=True)
class FrameSet(Generic[K]):
    """A group of messages, at most one per input, with close stamps.

    Attributes:
        stamps: Header stamp (ns) of each present input's message.
        messages: The message of each present input.
        missing: Inputs without a message in this set (empty for complete sets), in
            the synchronizer's key order.
    """

    stamps: dict[K, int]
    messages: dict[K, Any]
    missing: tuple[K, ...] = ()

    @property
    def complete(self) -> bool:
        """Whether every input has a message in this set."""
        return not self.missing

    @property
    def stamp_ns(self) -> int:
        """The set's stamp (ns): the newest member stamp, the time the set is complete."""
        return max(self.stamps.values())

    @property
    def spread_ns(self) -> int:
        """Largest minus smallest member stamp (ns)."""
        return max(self.stamps.values()) - min(self.stamps.values())


@dataclass
class SyncStats(Generic[K]):
    """Counters of a synchronizer (mutable, read them any time).

    Attributes:
        received: Messages added, per input.
        dropped: Messages discarded without being part of a set (queue overflow, a
            same-stamp replacement, or stale after a newer set), per input.
        complete_sets: Complete sets emitted.
        partial_sets: Partial sets emitted (partial mode only).
        missing: Partial sets in which each input was missing, per input.
    """

    received: dict[K, int] = field(default_factory=dict)
    dropped: dict[K, int] = field(default_factory=dict)
    complete_sets: int = 0
    partial_sets: int = 0
    missing: dict[K, int] = field(default_factory=dict)


@dataclass
class _Entry:
    msg: Any
    arrival_ns: int


class ApproximateTimeSynchronizer(Generic[K]):
    """message_filters' ApproximateTimeSynchronizer on integer-ns stamps, plus a partial mode.

    Not thread-safe: call it from one thread (the tracker node calls it under a lock).

    Args:
        keys: One key per input (e.g. camera names), in set order.
        queue_size: Messages kept per input (message_filters' ``queue_size``), >= 1.
        slop_ns: Largest stamp spread inside a set (ns, exclusive as in
            message_filters), >= 0; 0 means identical stamps (message_filters would
            never emit with a zero slop).
        partial_timeout_ns: If given, enable partial sets after this wait (ns of the
            caller's ``now_ns`` clock), > 0.
        min_inputs: Fewest inputs a partial set must have; seeds with fewer
            companions are dropped when they time out. Default 1.
        drop_stale: Drop queued messages older than an emitted set; defaults to
            on in partial mode and off otherwise (message_filters behaviour).
        callback: Called with each emitted :class:`FrameSet` (they are returned too).
    """

    def __init__(
        self,
        keys: Sequence[K],
        *,
        queue_size: int,
        slop_ns: int,
        partial_timeout_ns: int | None = None,
        min_inputs: int = 1,
        drop_stale: bool | None = None,
        callback: Callable[[FrameSet[K]], None] | None = None,
    ) -> None:
        keys = tuple(keys)
        if not keys:
            raise SyncError('ApproximateTimeSynchronizer: keys is empty')
        if len(set(keys)) != len(keys):
            msg = f'ApproximateTimeSynchronizer: keys {keys!r} has duplicates'
            raise SyncError(msg)
        if int(queue_size) < 1:
            msg = f'ApproximateTimeSynchronizer: queue_size must be >= 1, got {queue_size!r}'
            raise SyncError(msg)
        if int(slop_ns) < 0:
            msg = f'ApproximateTimeSynchronizer: slop_ns must be >= 0, got {slop_ns!r}'
            raise SyncError(msg)
        if partial_timeout_ns is not None and int(partial_timeout_ns) <= 0:
            msg = f'ApproximateTimeSynchronizer: partial_timeout_ns must be > 0, got {partial_timeout_ns!r}'
            raise SyncError(msg)
        if not 1 <= int(min_inputs) <= len(keys):
            msg = f'ApproximateTimeSynchronizer: min_inputs must be in [1, {len(keys)}], got {min_inputs!r}'
            raise SyncError(msg)
        self.keys: tuple[K, ...] = keys
        self.queue_size = int(queue_size)
        self.slop_ns = int(slop_ns)
        self.partial_timeout_ns = None if partial_timeout_ns is None else int(partial_timeout_ns)
        self.min_inputs = int(min_inputs)
        self.drop_stale = (self.partial_timeout_ns is not None) if drop_stale is None else bool(drop_stale)
        self.callback = callback
        self._queues: dict[K, dict[int, _Entry]] = {key: {} for key in keys}
        self.stats: SyncStats[K] = SyncStats(
            received=dict.fromkeys(keys, 0), dropped=dict.fromkeys(keys, 0), missing=dict.fromkeys(keys, 0)
        )
        self._now_ns = 0
        # (smallest, largest) stamp of the last emitted set, for drop_stale.
        self._emitted: tuple[int, int] | None = None

    # ------------------------------------------------------------------ queries
    def queued(self, key: K) -> list[int]:
        """Return the queued stamps (ns) of one input, ascending."""
        return sorted(self._queue(key))

    def _queue(self, key: K) -> dict[int, _Entry]:
        try:
            return self._queues[key]
        except KeyError:
            msg = f'ApproximateTimeSynchronizer: unknown input {key!r} (inputs: {self.keys!r})'
            raise SyncError(msg) from None

    # ------------------------------------------------------------------ input
    def add(self, key: K, stamp_ns: int, msg: Any, *, now_ns: int | None = None) -> list[FrameSet[K]]:
        """Add one message and return the sets it completes (zero or one; more in partial mode).

        Args:
            key: The input the message came from.
            stamp_ns: Its header stamp (ns).
            msg: The message (any object; returned in the set).
            now_ns: Receive time (ns, any monotonic clock); needed in partial mode,
                where expired seeds are emitted first (as :meth:`poll` does).

        Returns:
            The emitted sets in emission order.
        """
        queue = self._queue(key)
        stamp_ns = int(stamp_ns)
        if now_ns is not None:
            self._now_ns = int(now_ns)
        self.stats.received[key] += 1
        out: list[FrameSet[K]] = []
        if self.partial_timeout_ns is not None:
            out.extend(self.poll(self._now_ns))
        if self.drop_stale and self._emitted is not None:
            lo, hi = self._emitted
            if stamp_ns < lo - RESTART_JUMP_NS:
                self._emitted = None
            elif stamp_ns <= hi or stamp_ns - lo < self.slop_ns:
                self.stats.dropped[key] += 1
                return out
        if stamp_ns in queue:
            self.stats.dropped[key] += 1
        queue[stamp_ns] = _Entry(msg, self._now_ns)
        while len(queue) > self.queue_size:
            del queue[min(queue)]
            self.stats.dropped[key] += 1
        if stamp_ns not in queue:  # the new message itself had the smallest stamp
            return out
        found = self._complete_with(key, stamp_ns)
        if found is not None:
            out.append(self._emit(found, ()))
        return out

    def poll(self, now_ns: int) -> list[FrameSet[K]]:
        """Emit the partial sets whose seed message has waited ``partial_timeout_ns``.

        Seeds are taken in stamp order; each takes, from every other input, the
        queued message closest to it such that the set's spread stays below the
        slop. Does nothing outside partial mode.

        Args:
            now_ns: Current time on the clock of ``add``'s ``now_ns`` (ns).

        Returns:
            The emitted partial sets, oldest first.
        """
        self._now_ns = int(now_ns)
        out: list[FrameSet[K]] = []
        if self.partial_timeout_ns is None:
            return out
        deadline = self._now_ns - self.partial_timeout_ns
        while True:
            seeds = [
                (stamp, key)
                for key, queue in self._queues.items()
                for stamp, entry in queue.items()
                if entry.arrival_ns <= deadline
            ]
            if not seeds:
                return out
            seed_stamp, seed_key = min(seeds, key=lambda item: (item[0], self.keys.index(item[1])))
            chosen = self._partial_around(seed_key, seed_stamp)
            if len(chosen) < self.min_inputs:
                del self._queues[seed_key][seed_stamp]
                self.stats.dropped[seed_key] += 1
                continue
            missing = tuple(key for key in self.keys if key not in chosen)
            out.append(self._emit(chosen, missing))

    # ------------------------------------------------------------------ policy
    def _complete_with(self, key: K, stamp_ns: int) -> dict[K, int] | None:
        """message_filters' search: a complete set containing ``(key, stamp_ns)``, or None."""
        candidates: list[list[int]] = []
        others = [other for other in self.keys if other != key]
        for other in others:
            close = [(abs(s - stamp_ns), s) for s in self._queues[other] if abs(s - stamp_ns) <= self.slop_ns]
            if not close:
                return None
            # sorted() on (delta, stamp) is message_filters' stable sort on delta for
            # distinct stamps, with a deterministic tie-break.
            candidates.append([s for _, s in sorted(close)])
        for combo in itertools.product(*candidates):
            stamps = (*combo, stamp_ns)
            if max(stamps) - min(stamps) < self.slop_ns or (self.slop_ns == 0 and max(stamps) == min(stamps)):
                chosen = dict(zip(others, combo, strict=True))
                chosen[key] = stamp_ns
                return chosen
        return None

    def _partial_around(self, seed_key: K, seed_stamp: int) -> dict[K, int]:
        chosen = {seed_key: seed_stamp}
        lo = hi = seed_stamp
        for other in self.keys:
            if other == seed_key:
                continue
            best: tuple[int, int] | None = None
            for s in self._queues[other]:
                new_lo, new_hi = min(lo, s), max(hi, s)
                if new_hi - new_lo < self.slop_ns or new_hi == new_lo:
                    cand = (abs(s - seed_stamp), s)
                    if best is None or cand < best:
                        best = cand
            if best is not None:
                chosen[other] = best[1]
                lo, hi = min(lo, best[1]), max(hi, best[1])
        return chosen

    def _emit(self, chosen: dict[K, int], missing: tuple[K, ...]) -> FrameSet[K]:
        ordered = {key: chosen[key] for key in self.keys if key in chosen}
        messages = {key: self._queues[key].pop(stamp).msg for key, stamp in ordered.items()}
        frame_set = FrameSet(stamps=ordered, messages=messages, missing=missing)
        if missing:
            self.stats.partial_sets += 1
            for key in missing:
                self.stats.missing[key] += 1
        else:
            self.stats.complete_sets += 1
        if self.drop_stale:
            oldest = min(ordered.values())
            self._emitted = (oldest, max(ordered.values()))
            for key, queue in self._queues.items():
                for stamp in [s for s in queue if s < oldest]:
                    del queue[stamp]
                    self.stats.dropped[key] += 1
        if self.callback is not None:
            self.callback(frame_set)
        return frame_set
