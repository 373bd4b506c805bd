"""Approximate-time grouping of per-camera messages into frame sets (no rclpy).

This is the one grouping of the package: the tracker node feeds it the images as they
arrive, the offline ``track`` (:meth:`constrained_mocap_ros.bag.BagReader.iter_frame_sets`)
feeds it a bag's images in bag (receive) time order, with the bag time as the clock, so
both make the same frame sets out of the same messages. :class:`FrameGrouper` is that feed:
the per-input order check of :func:`stamp_order` in front of an
:class:`ApproximateTimeSynchronizer`. The grouping defaults (:data:`DEFAULT_SLOP_S`,
:data:`DEFAULT_QUEUE_SIZE`, :data:`DEFAULT_PARTIAL_TIMEOUT_S`, :data:`RESTART_JUMP_NS`)
live here and nowhere else.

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
message_filters. Additions, all off by default, serve the tracker:

* ``partial_timeout_ns``: a message that waited that long (receive time, given by the
  caller as ``now_ns``) without being part of a complete set seeds a *partial* set
  with the closest message of each other queue that fits within the slop; inputs
  without one are listed in :attr:`FrameSet.missing`. :meth:`ApproximateTimeSynchronizer.poll`
  emits those sets; the tracker then tracks with the cameras it has and reports the
  missing ones.
* in partial mode, before a set is emitted, every queued message with a stamp below the
  set's smallest stamp seeds a partial set of the queued messages below that stamp (oldest
  seed first), instead of being dropped as stale after it. Before a complete set this
  loses nothing: it holds a message of every input, and with each input arriving in stamp
  order (:class:`FrameGrouper`) no input can still send one that fits those older messages.
  A frame with a dropped camera image is so tracked with the other cameras as soon as the
  next frame is complete.
* in partial mode, an input whose queue overflows does not drop its oldest message: that
  message seeds a partial set at once (as if its wait were over), since waiting longer is
  no longer possible. A dead camera on a fast rig (100 Hz: ten images are 0.1 s, shorter
  than the 0.3 s partial wait) so costs no frame set of the other cameras.
* in partial mode, an input missing from the last partial set emitted is *absent* (a camera
  that stopped: its first missing frame waited the partial timeout, or overflow): a set of
  the other inputs' messages is emitted as soon as it is complete among the present inputs,
  without waiting again; the input is present again with its next message. Inputs that all
  pause together are not absent (no partial set was emitted).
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
from dataclasses import dataclass, field, replace
from typing import Any, Generic, TypeVar

from constrained_mocap_ros.errors import MocapError

__all__ = [
    'DEFAULT_PARTIAL_TIMEOUT_S',
    'DEFAULT_QUEUE_SIZE',
    'DEFAULT_SLOP_S',
    'RESTART_JUMP_NS',
    'ApproximateTimeSynchronizer',
    'FrameGrouper',
    'FrameSet',
    'SyncError',
    'CompanionStats',
    'SyncStats',
    'stamp_order',
]

K = TypeVar('K', bound=Hashable)

#: A stamp this far (ns) below an input's previous stamp (or below the last emitted set)
#: restarts the stream (a looping bag or a camera reset) instead of counting as out of order.
RESTART_JUMP_NS = 1_000_000_000
#: Largest stamp spread inside a frame set (s): the tracker node's ``slop``, ``track --slop``
#: and what ``run`` gives the player's ``flow_slop``. 5 ms: a software-synchronised rig's
#: jitter, well below a frame period.
DEFAULT_SLOP_S = 0.005
#: Messages kept per input (message_filters' ``queue_size``): the tracker node's ``queue_size``
#: and the offline grouping's.
DEFAULT_QUEUE_SIZE = 10
#: Wait (s) for a late camera before a frame set is tracked without it: the tracker node's
#: ``partial_timeout`` and the offline grouping's (on the bag clock).
DEFAULT_PARTIAL_TIMEOUT_S = 0.3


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
        camera_infos: Per input, the latest sensor_msgs/CameraInfo seen when the set was
            made (the bag reader fills it in; the tracker node gets them on their topics).
        companions: Per input, the companion message (e.g. the image's 2D keypoints) that
            :class:`FrameGrouper` matched to the input's message by stamp (companion mode).
        companions_missing: Inputs of the set whose companion did not come in time.
    """

    stamps: dict[K, int]
    messages: dict[K, Any]
    missing: tuple[K, ...] = ()
    camera_infos: dict[K, Any] = field(default_factory=dict)
    companions: dict[K, Any] = field(default_factory=dict)
    companions_missing: tuple[K, ...] = ()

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
class CompanionStats(Generic[K]):
    """Counters of :class:`FrameGrouper`'s companion messages, per input.

    Attributes:
        received: Companion messages added.
        matched: Companions released with their frame set.
        timed_out: Frame sets released without the input's companion (``companion_timeout``
            passed, or a later companion of the input came first).
        late: Companions that came after their frame set was released (dropped).
        out_of_order: Companions not after the input's previous companion (dropped).
        dropped: Companions that matched no frame set (queue overflow, or older than a
            released set).
    """

    received: dict[K, int] = field(default_factory=dict)
    matched: dict[K, int] = field(default_factory=dict)
    timed_out: dict[K, int] = field(default_factory=dict)
    late: dict[K, int] = field(default_factory=dict)
    out_of_order: dict[K, int] = field(default_factory=dict)
    dropped: dict[K, int] = field(default_factory=dict)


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
        # Partial mode: inputs missing from the last partial set and silent since.
        self._absent: set[K] = set()

    def absent(self) -> tuple[K, ...]:
        """Partial mode: the inputs missing from the last partial set emitted and silent since,
        in key order (sets no longer wait for them)."""
        return tuple(key for key in self.keys if key in self._absent)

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
            self._absent.discard(key)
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
            if self.partial_timeout_ns is not None:  # its wait is over: a partial set now
                out.extend(self._emit_seed(key, min(queue)))
                continue
            del queue[min(queue)]
            self.stats.dropped[key] += 1
        if stamp_ns not in queue:  # the new message itself had the smallest stamp
            return out
        found = self._complete_with(key, stamp_ns)
        missing: tuple[K, ...] = ()
        if found is None and self.partial_timeout_ns is not None:
            absent = self.absent()
            if absent and key not in absent and len(self.keys) - len(absent) >= self.min_inputs:
                found = self._complete_with(key, stamp_ns, among=[k for k in self.keys if k not in absent])
                missing = absent
        if found is not None:
            out.extend(self._emit_older_partials(min(found.values())))
            out.append(self._emit(found, missing))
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
            out.extend(self._emit_seed(seed_key, seed_stamp))

    # ------------------------------------------------------------------ policy
    def _emit_seed(self, seed_key: K, seed_stamp: int) -> list[FrameSet[K]]:
        """The partial set seeded by a queued message whose wait is over (after the older
        partial sets it must follow), or nothing when it has fewer than ``min_inputs`` members
        (the seed is dropped and counted)."""
        chosen = self._partial_around(seed_key, seed_stamp)
        if len(chosen) < self.min_inputs:
            del self._queues[seed_key][seed_stamp]
            self.stats.dropped[seed_key] += 1
            return []
        out = self._emit_older_partials(min(chosen.values()))
        out.append(self._emit(chosen, tuple(key for key in self.keys if key not in chosen)))
        return out

    def _complete_with(self, key: K, stamp_ns: int, among: Sequence[K] | None = None) -> dict[K, int] | None:
        """message_filters' search: a set of every input (or of the inputs ``among``)
        containing ``(key, stamp_ns)``, or None."""
        candidates: list[list[int]] = []
        others = [other for other in (self.keys if among is None else among) if other != key]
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

    def flush(self) -> list[FrameSet[K]]:
        """End of the input: in partial mode emit every queued message in partial sets.

        The sets are those the timeouts would give once every message has waited
        (oldest seed first); outside partial mode nothing is emitted.

        Returns:
            The emitted partial sets, oldest first.
        """
        return self._emit_older_partials(None)

    def _emit_older_partials(self, below_ns: int | None) -> list[FrameSet[K]]:
        """Partial mode: emit the queued messages stamped below ``below_ns`` (None: all) as partial sets.

        Seeds are taken oldest first (ties in key order) and take companions stamped below
        ``below_ns`` only; seeds with fewer than ``min_inputs`` members are dropped.
        """
        out: list[FrameSet[K]] = []
        if self.partial_timeout_ns is None:
            return out
        while True:
            seeds = [
                (stamp, key)
                for key, queue in self._queues.items()
                for stamp in queue
                if below_ns is None or stamp < below_ns
            ]
            if not seeds:
                return out
            seed_stamp, seed_key = min(seeds, key=lambda item: (item[0], self.keys.index(item[1])))
            chosen = self._partial_around(seed_key, seed_stamp, below_ns=below_ns)
            if len(chosen) < self.min_inputs:
                del self._queues[seed_key][seed_stamp]
                self.stats.dropped[seed_key] += 1
                continue
            out.append(self._emit(chosen, tuple(key for key in self.keys if key not in chosen)))

    def _partial_around(self, seed_key: K, seed_stamp: int, *, below_ns: int | None = None) -> dict[K, int]:
        chosen = {seed_key: seed_stamp}
        lo = hi = seed_stamp
        for other in self.keys:
            if other == seed_key:
                continue
            best: tuple[int, int] | None = None
            for s in self._queues[other]:
                if below_ns is not None and s >= below_ns:
                    continue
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
        self._absent.difference_update(ordered)
        self._absent.update(missing)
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


def stamp_order(previous_ns: int | None, stamp_ns: int) -> str:
    """How a message's stamp follows its input's previous one.

    Args:
        previous_ns: The input's previous accepted stamp (ns), None before the first.
        stamp_ns: The new message's stamp (ns).

    Returns:
        ``'next'`` (the first stamp or a later one), ``'restart'`` (more than
        :data:`RESTART_JUMP_NS` earlier: a looping bag or a camera reset, accepted) or
        ``'late'`` (not after the previous stamp: out of order, to be dropped).
    """
    if previous_ns is None or stamp_ns > previous_ns:
        return 'next'
    if previous_ns - stamp_ns > RESTART_JUMP_NS:
        return 'restart'
    return 'late'


class FrameGrouper(Generic[K]):
    """Frame sets of messages in arrival order: the tracker node's feed, also used offline.

    Each input's messages must come in stamp order (:func:`stamp_order`); a late one is
    dropped and counted in :attr:`late`, a restart is counted in :attr:`restarts`. The
    accepted ones go to an :class:`ApproximateTimeSynchronizer`. Not thread-safe.

    Companion mode (``companion_timeout_ns`` given; off by default): each input may have a
    second, optional stream of *companion* messages (the tracker: a camera's 2D keypoints on
    ``/<camera>/keypoints``), added with :meth:`add_companion`. A companion belongs to the input's
    message of a set whose stamp is within the slop (or equal for slop 0); it never makes or
    splits a set. A set the synchronizer emits is *held* until every present input has its
    companion, or a later companion of that input came (the input's companions arrive in
    stamp order, so this one will not come), or ``companion_timeout_ns`` has passed since the
    set was emitted (on the ``now_ns`` clock; :meth:`poll` releases it). Held sets are released
    in emission order, with :attr:`FrameSet.companions` and :attr:`FrameSet.companions_missing`.
    A companion arriving after its set was released is dropped and counted (``late``); every
    companion counter is in :attr:`companion_stats`. A set therefore waits at most
    ``companion_timeout_ns`` for companions that come late or never.

    Args:
        keys: One key per input (camera names), in set order.
        slop_ns: Largest stamp spread inside a set (ns, exclusive), >= 0.
        queue_size: Messages kept per input, >= 1 (also companions kept per input).
        partial_timeout_ns: Enable partial sets after this wait (ns of the ``now_ns``
            clock: the receive time in the node, the bag time offline); None = complete
            sets only (message_filters).
        min_inputs: Fewest inputs of a partial set.
        companion_timeout_ns: Enable companion mode with this longest hold (ns), >= 0;
            None = off (sets are returned as the synchronizer emits them).
    """

    def __init__(
        self,
        keys: Sequence[K],
        *,
        slop_ns: int,
        queue_size: int = DEFAULT_QUEUE_SIZE,
        partial_timeout_ns: int | None = None,
        min_inputs: int = 1,
        companion_timeout_ns: int | None = None,
    ) -> None:
        self.sync: ApproximateTimeSynchronizer[K] = ApproximateTimeSynchronizer(
            keys, queue_size=queue_size, slop_ns=slop_ns, partial_timeout_ns=partial_timeout_ns, min_inputs=min_inputs
        )
        self._previous: dict[K, int | None] = dict.fromkeys(self.sync.keys)
        #: Messages dropped for coming after a later stamp of their input, per input.
        self.late: dict[K, int] = dict.fromkeys(self.sync.keys, 0)
        #: Backward jumps by more than :data:`RESTART_JUMP_NS` (streams restarted), per input.
        self.restarts: dict[K, int] = dict.fromkeys(self.sync.keys, 0)
        if companion_timeout_ns is not None and int(companion_timeout_ns) < 0:
            msg = f'FrameGrouper: companion_timeout_ns must be >= 0, got {companion_timeout_ns!r}'
            raise SyncError(msg)
        self.companion_timeout_ns = None if companion_timeout_ns is None else int(companion_timeout_ns)
        zero = dict.fromkeys(self.sync.keys, 0)
        #: Companion counters (companion mode).
        self.companion_stats: CompanionStats[K] = CompanionStats(
            received=dict(zero), matched=dict(zero), timed_out=dict(zero), late=dict(zero),
            out_of_order=dict(zero), dropped=dict(zero))
        self._companions: dict[K, dict[int, Any]] = {key: {} for key in self.sync.keys}
        self._companion_previous: dict[K, int | None] = dict.fromkeys(self.sync.keys)
        #: Per input, its stamp in the last released set (companions up to it are late).
        self._released: dict[K, int | None] = dict.fromkeys(self.sync.keys)
        self._held: list[tuple[FrameSet[K], int]] = []
        self._now_ns = 0

    @property
    def keys(self) -> tuple[K, ...]:
        """The inputs, in set order."""
        return self.sync.keys

    @property
    def stats(self) -> SyncStats[K]:
        """The synchronizer's counters."""
        return self.sync.stats

    @property
    def held(self) -> int:
        """Frame sets waiting for companions (companion mode)."""
        return len(self._held)

    def previous_stamp_ns(self, key: K) -> int | None:
        """The last accepted stamp (ns) of an input, None before its first."""
        self.sync.queued(key)  # SyncError for an unknown input
        return self._previous[key]

    def add(self, key: K, stamp_ns: int, msg: Any, *, now_ns: int) -> tuple[str, list[FrameSet[K]]]:
        """Take one message as it arrives.

        Args:
            key: Its input.
            stamp_ns: Its header stamp (ns).
            msg: The message (returned in its set).
            now_ns: Its arrival time (ns).

        Returns:
            ``(order, sets)``: the :func:`stamp_order` verdict (a ``'late'`` message is
            dropped) and the sets emitted, oldest first.
        """
        order = stamp_order(self.previous_stamp_ns(key), int(stamp_ns))
        if order == 'late':
            self.late[key] += 1
            return order, self._through(self.sync.poll(now_ns) if self.sync.partial_timeout_ns is not None else [], now_ns)
        if order == 'restart':
            self.restarts[key] += 1
            self._restart_companions(key)
        self._previous[key] = int(stamp_ns)
        return order, self._through(self.sync.add(key, stamp_ns, msg, now_ns=now_ns), now_ns)

    def add_companion(self, key: K, stamp_ns: int, msg: Any, *, now_ns: int) -> tuple[str, list[FrameSet[K]]]:
        """Take one companion message (companion mode) as it arrives.

        Returns:
            ``(verdict, sets)``: ``'next'`` (queued or matched), ``'restart'``, ``'out_of_order'``
            (not after the input's previous companion; dropped) or ``'late'`` (its set was
            already released; dropped), and the sets released now, oldest first.

        Raises:
            SyncError: companion mode is off, or an unknown input.
        """
        if self.companion_timeout_ns is None:
            raise SyncError('FrameGrouper: add_companion needs companion mode (companion_timeout_ns)')
        self.sync.queued(key)  # SyncError for an unknown input
        stamp_ns = int(stamp_ns)
        stats = self.companion_stats
        stats.received[key] += 1
        order = stamp_order(self._companion_previous[key], stamp_ns)
        verdict = order
        if order == 'late':
            stats.out_of_order[key] += 1
            verdict = 'out_of_order'
        else:
            if order == 'restart':
                self._released[key] = None
            self._companion_previous[key] = stamp_ns
            released = self._released[key]
            if released is not None and (stamp_ns <= released or self._matches(stamp_ns, released)):
                stats.late[key] += 1
                verdict = 'late'
            else:
                queue = self._companions[key]
                queue[stamp_ns] = msg
                while len(queue) > self.sync.queue_size:
                    del queue[min(queue)]
                    stats.dropped[key] += 1
        return verdict, self._release(now_ns)

    def poll(self, now_ns: int) -> list[FrameSet[K]]:
        """The partial sets whose seed waited the partial timeout by ``now_ns``
        (:meth:`ApproximateTimeSynchronizer.poll`) and, in companion mode, the held sets due by then."""
        return self._through(self.sync.poll(now_ns), now_ns)

    def finish(self) -> list[FrameSet[K]]:
        """End of the input: in partial mode every message still queued, as partial sets; every held set."""
        sets = self._through(self.sync.flush(), self._now_ns)
        return sets + self._release(self._now_ns, flush=True)

    # ------------------------------------------------------------------ companions
    def _matches(self, companion_ns: int, stamp_ns: int) -> bool:
        return companion_ns == stamp_ns or abs(companion_ns - stamp_ns) < self.sync.slop_ns

    def _restart_companions(self, key: K) -> None:
        self._released[key] = None

    def _through(self, sets: list[FrameSet[K]], now_ns: int) -> list[FrameSet[K]]:
        """Sets as emitted (companion mode off), or held and the ones due released."""
        if self.companion_timeout_ns is None:
            return sets
        self._held.extend((fs, int(now_ns) + self.companion_timeout_ns) for fs in sets)
        return self._release(now_ns)

    def _find(self, key: K, stamp_ns: int) -> int | None:
        """The queued companion stamp of ``key`` matching ``stamp_ns`` (the closest), or None."""
        close = [(abs(s - stamp_ns), s) for s in self._companions[key] if self._matches(s, stamp_ns)]
        return min(close)[1] if close else None

    def _release(self, now_ns: int, *, flush: bool = False) -> list[FrameSet[K]]:
        self._now_ns = max(self._now_ns, int(now_ns))
        out: list[FrameSet[K]] = []
        stats = self.companion_stats
        while self._held:
            fs, deadline = self._held[0]
            found: dict[K, int] = {}
            waiting = False
            for key, stamp in fs.stamps.items():
                match = self._find(key, stamp)
                if match is not None:
                    found[key] = match
                    continue
                newest = self._companion_previous[key]
                settled = newest is not None and newest > stamp and not self._matches(newest, stamp)
                if not settled:
                    waiting = True
            if waiting and not flush and self._now_ns < deadline:
                return out
            self._held.pop(0)
            companions = {key: self._companions[key].pop(s) for key, s in found.items()}
            missing = tuple(key for key in fs.stamps if key not in found)
            for key in companions:
                stats.matched[key] += 1
            for key in missing:
                stats.timed_out[key] += 1
            for key, stamp in fs.stamps.items():
                self._released[key] = stamp
                queue = self._companions[key]
                for s in [s for s in queue if s <= stamp]:
                    del queue[s]
                    stats.dropped[key] += 1
            out.append(replace(fs, companions=companions, companions_missing=missing))
        return out
