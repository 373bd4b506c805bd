"""The tracker's two worker threads: decode frame sets, then track them, newest first when live.

Frame sets reach the tracker faster than it may track them. :class:`SetWorker` owns what happens
between their arrival (the image callbacks of the tracker node, or an in-process source) and the
core:

* :meth:`SetWorker.submit` puts a set on the *work queue*. In replay mode it is unbounded (the
  bag_player paces itself on the acks, so nothing is lost); live it holds ``queue_size`` sets
  (the node's ``work_queue_size``, default 1: only the newest set waits) and the oldest is
  dropped and counted (``sets_dropped``) when full;
* the *decode thread* turns a set into images (the ``decode`` callable: CDR -> RGB, validated)
  and hands it to the core thread through a one-set slot. Live, a newer decoded set replaces a
  waiting one (counted as dropped); in replay it waits for the slot. A source that decodes itself
  (:meth:`SetWorker.submit_decoded`) puts its sets straight into that slot;
* the *core thread* calls ``process`` with each set, its arrival time and its images.

Every dropped set is reported through ``on_drop`` (the node acknowledges it as ``dropped``). A set
that raises in ``decode`` or ``process`` is counted (``processing_errors``), logged and dropped;
the threads go on. :meth:`SetWorker.close` lets the set in progress on the core thread finish
(a stop by hand must not lose it) and counts the sets still waiting as dropped. Nothing here knows
ROS: the node passes its logger and callbacks.
"""
from __future__ import annotations

import collections
import dataclasses
import threading
import time
import traceback
from typing import Any, Callable, Generic, MutableMapping, Protocol, TypeVar

__all__ = ['SetWorker', 'StopSummary', 'Throttle']

ItemT = TypeVar('ItemT')


class _Logger(Protocol):
    def warning(self, msg: str) -> Any: ...

    def error(self, msg: str) -> Any: ...


class Throttle:
    """At most one log line per key and period (s): ``if throttle('drop'): log(...)``."""

    def __init__(self, period: float = 2.0) -> None:
        self.period = period
        self._last: dict[str, float] = {}

    def __call__(self, key: str) -> bool:
        now = time.monotonic()
        if now - self._last.get(key, -1e9) >= self.period:
            self._last[key] = now
            return True
        return False


@dataclasses.dataclass(frozen=True)
class StopSummary:
    """What :meth:`SetWorker.close` did with the sets it had.

    Attributes:
        in_progress: The set the core thread was processing when the stop came (None: idle).
        finished: Whether that set's ``process`` returned before the threads were left.
        dropped: Sets still waiting (work queue and slot) that were dropped.
    """

    in_progress: Any = None
    finished: bool = False
    dropped: int = 0


class SetWorker(Generic[ItemT]):
    """Decode thread and core thread of the tracker (see the module docstring).

    Args:
        decode: a work-queue item -> its images (runs on the decode thread).
        process: ``(item, queued_at, images)``: track and publish (runs on the core thread);
            ``queued_at`` is the ``time.monotonic()`` of :meth:`submit`.
        on_drop: called with every item dropped (live queue full, replaced in the slot, failed).
        live: live mode (newest sets win) rather than replay (every set is tracked).
        queue_size: live work-queue length (sets waiting for the decode thread).
        counters: where ``sets_dropped`` and ``processing_errors`` are counted.
        log: the node's logger.
        throttle: limits repeated log lines.
        running: False while the process shuts down (an error then is not reported).
        name: thread name prefix.
    """

    def __init__(
        self,
        decode: Callable[[ItemT], Any],
        process: Callable[[ItemT, float, Any], None],
        on_drop: Callable[[ItemT], None],
        *,
        live: bool,
        queue_size: int,
        counters: MutableMapping[str, int],
        log: _Logger,
        throttle: Throttle | None = None,
        running: Callable[[], bool] = lambda: True,
        name: str = 'tracker',
    ) -> None:
        self._decode = decode
        self._process = process
        self._on_drop = on_drop
        self.live = live
        self.queue_size = max(1, int(queue_size))
        self.counters = counters
        self._log = log
        self._throttle = throttle or Throttle()
        self._running = running
        self._work: collections.deque[tuple[ItemT, float]] = collections.deque()
        self._work_cv = threading.Condition()
        #: Decoded sets waiting for the core thread (at most one): (item, queued at, images).
        self._decoded: collections.deque[tuple[ItemT, float, Any]] = collections.deque()
        self._decoded_cv = threading.Condition()
        self._stop = threading.Event()
        #: The item the core thread is processing (None between sets); guarded by ``_decoded_cv``.
        self._current: ItemT | None = None
        #: The last item whose ``process`` returned.
        self._finished: ItemT | None = None
        self._decoder = threading.Thread(target=self._decode_loop, name=f'{name}_decode', daemon=True)
        self._worker = threading.Thread(target=self._work_loop, name=f'{name}_worker', daemon=True)

    def start(self) -> None:
        """Start both threads."""
        self._decoder.start()
        self._worker.start()

    @property
    def stopping(self) -> bool:
        """True once :meth:`close` was called."""
        return self._stop.is_set()

    @property
    def busy(self) -> bool:
        """True while the core thread is processing a set."""
        return self._current is not None

    @property
    def queue_depth(self) -> int:
        """Frame sets waiting for the decode and core threads."""
        return len(self._work) + len(self._decoded)

    def _drop(self, item: ItemT) -> None:
        self.counters['sets_dropped'] += 1
        self._on_drop(item)

    def submit(self, item: ItemT, now: float | None = None) -> None:
        """Queue ``item`` for decoding (never blocks; live, the oldest waiting set is dropped when full)."""
        now = time.monotonic() if now is None else now
        with self._work_cv:
            if self.live and len(self._work) >= self.queue_size:
                old, _ = self._work.popleft()
                self._drop(old)
                if self._throttle('drop'):
                    self._log.warning(f'worker behind: dropped the oldest frame set ({self.counters["sets_dropped"]} so far)')
            self._work.append((item, now))
            self._work_cv.notify()

    def submit_decoded(self, item: ItemT, images: Any, queued_at: float | None = None) -> bool:
        """Hand an already decoded set to the core thread (an in-process source).

        Live, a set still waiting in the slot is replaced (dropped); in replay this waits until
        the core thread took the previous one. Returns False when the worker is stopping.
        """
        self._put_decoded(item, time.monotonic() if queued_at is None else queued_at, images)
        return not self._stop.is_set()

    def _put_decoded(self, item: ItemT, queued_at: float, images: Any) -> None:
        with self._decoded_cv:
            if self.live:
                while self._decoded:  # the core thread is busy: the newer set replaces the waiting one
                    self._drop(self._decoded.popleft()[0])
            else:
                while self._decoded and not self._stop.is_set():
                    self._decoded_cv.wait(timeout=0.1)
            self._decoded.append((item, queued_at, images))
            self._decoded_cv.notify_all()

    def _take(self, cv: threading.Condition, queue: collections.deque, *, current: bool = False) -> Any:
        """The oldest item of ``queue`` (guarded by ``cv``) once there is one; None when stopping.

        ``current``: the taken entry's item becomes :attr:`_current` (the core thread's set in progress).
        """
        with cv:
            while not queue and not self._stop.is_set():
                cv.wait(timeout=0.1)
            if self._stop.is_set():
                return None
            item = queue.popleft()
            if current:
                self._current = item[0]
            cv.notify_all()
            return item

    def _failed(self, item: ItemT, err: Exception, what: str, *, trace: bool) -> bool:
        """Count and log a set that raised; False when shutting down (the thread should end)."""
        if self._stop.is_set() or not self._running():
            return False  # shutting down: publishing fails, nothing to report
        self.counters['processing_errors'] += 1
        detail = traceback.format_exc() if trace and self._throttle('traceback') else ''
        self._log.error(f'frame set {getattr(item, "stamp_ns", item)} {what}: {err!r}\n{detail}'.rstrip())
        self._on_drop(item)
        return True

    def _decode_loop(self) -> None:
        """Decode thread: work queue -> decoded images -> the core thread's one-set slot."""
        while not self._stop.is_set():
            entry = self._take(self._work_cv, self._work)
            if entry is None:
                return
            item, queued_at = entry
            try:
                images = self._decode(item)
            except Exception as err:  # noqa: BLE001 - survive anything one frame set does
                if not self._failed(item, err, 'not decodable', trace=False):
                    return
                continue
            self._put_decoded(item, queued_at, images)

    def _work_loop(self) -> None:
        """Core thread: the slot -> ``process``."""
        while not self._stop.is_set():
            entry = self._take(self._decoded_cv, self._decoded, current=True)
            if entry is None:
                return
            item, queued_at, images = entry
            try:
                self._process(item, queued_at, images)
                self._finished = item
            except Exception as err:  # noqa: BLE001 - survive anything one frame set does
                if not self._failed(item, err, 'failed', trace=True):
                    return
            finally:
                with self._decoded_cv:
                    self._current = None

    def close(self, timeout: float = 5.0, give_up: threading.Event | None = None) -> StopSummary:
        """Stop both threads: the set in progress finishes, the waiting ones are dropped.

        No new set is started. The core thread's set in progress may finish and publish (it is
        waited for up to ``timeout`` s, or until ``give_up`` is set: a second Ctrl-C); if it does
        not, it is dropped too (also counted ``sets_unfinished_at_stop``). The sets still in the
        work queue and the slot are counted ``sets_dropped`` and reported through ``on_drop``
        while ``running()`` (the node can still acknowledge them). Idempotent.
        """
        with self._decoded_cv:
            in_progress = self._current
            self._stop.set()
        for cv in (self._work_cv, self._decoded_cv):
            with cv:
                cv.notify_all()
        deadline = time.monotonic() + timeout
        for thread in (self._decoder, self._worker):
            while thread.is_alive() and time.monotonic() < deadline and not (give_up is not None and give_up.is_set()):
                thread.join(timeout=min(0.1, max(0.0, deadline - time.monotonic())))
        with self._work_cv, self._decoded_cv:
            finished = in_progress is not None and self._finished is in_progress
            waiting = [item for item, _ in self._work] + [item for item, _, _ in self._decoded]
            self._work.clear()
            self._decoded.clear()
        summary = StopSummary(in_progress, finished, len(waiting))
        if in_progress is not None and not finished:
            self.counters['sets_unfinished_at_stop'] += 1
            waiting.insert(0, in_progress)
        for item in waiting:
            self.counters['sets_dropped'] += 1
            if self._running():
                self._on_drop(item)
        return summary
