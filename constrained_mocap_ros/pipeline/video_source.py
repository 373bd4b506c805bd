"""The tracker's in-process source: cameras or videos read in the tracker's own process, no DDS.

One Python DDS subscriber takes ~250-300 VGA frames/s on the 2-core machine (DESIGN.md 8), below
the 700/s of 7 cameras at 100 Hz. With the tracker node's ``sources`` parameter the node reads the
cameras itself (:class:`InProcessSource`, the sources of ``camera_ingest``:
:mod:`constrained_mocap_ros.video.sources`) and publishes only the results; the images never
cross a process boundary.

Frames are read in lockstep, one from every source per set, and stamped as ``camera_ingest``
stamps them: by video time after the wall clock at the first set for files and folders (a looped
source continues one frame period after its last frame), by the wall clock for devices. Live
(``pace``), a set is handed over when it is due at the source's frame rate, as a camera would
deliver it, and :class:`~.set_worker.SetWorker` keeps only the newest; in replay every set is
handed over as soon as the core took the previous one. A live file source that falls behind its
frame rate (decoding 7 images a set competes with the tracker for the cores) goes past the sets
already overdue without converting them (an image folder's files are not even read), as a camera
would have delivered and dropped them, so its stamps stay with the wall clock; they are counted
(``skipped``) and reported.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import cv2
import numpy as np

from constrained_mocap_ros.video import VideoError, video_time_ns
from constrained_mocap_ros.video.sources import FrameSource, open_source

__all__ = ['InProcessSource', 'SourceSet']


@dataclass(frozen=True)
class SourceSet:
    """One lockstep frame set of an :class:`InProcessSource` (what the node's worker tracks).

    Attributes:
        stamp_ns: the set's stamp (ns).
        index: the set's place in the sources from 0 (sets skipped while behind count; a looped
            source goes on counting).
        complete: every camera has an image (a device without a frame leaves the set incomplete).
        missing: the cameras without one.
        clock_ns: files: the set's time on the take's own clock, frame 0's stamp plus the frame's
            video time (the stamp without the wait for the first result, ``start_shift_ns``):
            what the tracker predicts the motion with; None: the stamp (devices).
    """

    stamp_ns: int
    index: int
    complete: bool = True
    missing: tuple[str, ...] = ()
    clock_ns: int | None = None


class InProcessSource:
    """Lockstep frame sets from one source per camera, as RGB uint8 images.

    Args:
        names: camera names (the tracker's cameras, in order).
        specs: one source per camera: a V4L2 index or device, a video file, an image folder or glob.
        sizes: per camera ``(width, height)`` of the calibrated camera, which the frames must have
            (None: not checked).
        resize: per camera ``(width, height)`` the tracker tracks at (None: the frame's own size);
            each frame is resized to it (``cv2.INTER_AREA``, as ``ingest --scale`` resizes) after
            the size check, on the source's thread.
        fps: frame rate of image folders (Hz); videos have their own.
        loop: start again at the end of the files.

    Raises:
        VideoError: a source cannot be opened, or the counts disagree.
    """

    def __init__(self, names: Sequence[str], specs: Sequence[str], *, sizes: Sequence[tuple[int, int] | None] | None = None,
                 resize: Sequence[tuple[int, int] | None] | None = None, fps: float = 30.0, loop: bool = False) -> None:
        if len(names) != len(specs):
            msg = f'{len(names)} cameras {list(names)} but {len(specs)} sources {list(specs)}'
            raise VideoError(msg)
        self.names = list(names)
        self.sizes = list(sizes) if sizes is not None else [None] * len(self.names)
        self.resize = list(resize) if resize is not None else [None] * len(self.names)
        self.loop = loop
        self.sources: list[FrameSource] = []
        try:
            for name, spec in zip(self.names, specs):
                self.sources.append(open_source(spec, where=f'camera {name}', fps=float(fps)))
        except VideoError:
            self.close()
            raise
        self.fps = self.sources[0].fps if self.sources else float(fps)
        self.video_time = all(s.kind != 'device' for s in self.sources)
        self.sets = 0
        #: Sets gone past unread because a live (paced) run was behind their due time.
        self.skipped = 0
        self._base_ns: int | None = None
        #: How much later than frame 0's stamp the frame clock started (``run``'s ``started``; ns).
        self.start_shift_ns = 0

    def close(self) -> None:
        """Release every source."""
        for src in self.sources:
            src.close()

    def _rgb(self, i: int, frame: np.ndarray) -> np.ndarray:
        """Camera ``i``'s frame checked against its calibrated size, resized to :attr:`resize`, as RGB
        (resized first: the colour conversion then has fewer pixels; per channel, so the same)."""
        width, height = frame.shape[1], frame.shape[0]
        size = self.sizes[i]
        if size is not None and (width, height) != tuple(size):
            msg = (f'camera {self.names[i]}: source {self.sources[i].spec!r} gives {width}x{height} '
                   f'frames, the rig camera is {size[0]}x{size[1]}')
            raise VideoError(msg)
        target = self.resize[i]
        if target is not None and (width, height) != tuple(target):
            frame = cv2.resize(frame, tuple(target), interpolation=cv2.INTER_AREA)
        return cv2.cvtColor(frame, cv2.COLOR_GRAY2RGB if frame.ndim == 2 else cv2.COLOR_BGR2RGB)

    def _advance(self, take: Callable[[FrameSource], Any]) -> list[Any] | None:
        """Every source one frame on through ``take`` (read or skip); None when the files ended.

        At the end of the files a looped run starts them again, one frame period after the last.
        """
        def ended(got: list[Any]) -> bool:
            return any((g is None or g is False) and s.kind != 'device' for g, s in zip(got, self.sources))

        got = [take(src) for src in self.sources]
        if ended(got):
            if not self.loop:
                return None
            first = self.sources[0]
            if self._base_ns is not None:
                self._base_ns += first.time_ns + video_time_ns(1, first.fps)
            for src in self.sources:
                src.rewind()
            got = [take(src) for src in self.sources]
            if ended(got):
                return None
        return got

    def skip(self, count: int) -> int:
        """Go past ``count`` sets without using them (:meth:`FrameSource.skip`: a folder's files are not
        read, a video's frames are read past); returns how many (fewer at the end)."""
        done = 0
        while done < count and self._advance(FrameSource.skip) is not None:
            done += 1
        self.skipped += done
        return done

    def read(self) -> tuple[SourceSet, dict[str, np.ndarray]] | None:
        """The next set, or None when the files ended (and ``loop`` is off).

        Raises:
            VideoError: a frame's size is not the rig camera's.
        """
        frames = self._advance(FrameSource.read)
        if frames is None:
            return None
        now = time.time_ns()
        if self.video_time:
            if self._base_ns is None:
                self._base_ns = now
            stamp = self._base_ns + self.sources[0].time_ns
        else:
            stamp = now
        images = {self.names[i]: self._rgb(i, f) for i, f in enumerate(frames) if f is not None}
        missing = tuple(n for n in self.names if n not in images)
        clock = int(stamp) - self.start_shift_ns if self.video_time else None
        item = SourceSet(int(stamp), self.sets + self.skipped, not missing, missing, clock)
        self.sets += 1
        return item, images

    def run(self, submit: Callable[[SourceSet, dict[str, np.ndarray]], Any], stop: threading.Event, *,
            pace: bool, skipped: Callable[[int], Any] | None = None, started: threading.Event | None = None,
            start_timeout_s: float = 60.0, note: Callable[[str], Any] | None = None) -> int:
        """Read sets until the files end or ``stop`` is set; hand each to ``submit``. Returns the sets read.

        Args:
            submit: called with each set and its images (the worker's ``submit_decoded``).
            stop: set to end the loop.
            pace: hand a set over when it is due at the source's frame rate (live); otherwise at once.
                A paced file source behind its rate goes past the overdue sets (:meth:`skip`) and
                reads the newest one due.
            skipped: called with the number of sets each such catch-up went past.
            started: paced files: after the first set, wait for this (the tracker's first result,
                at most ``start_timeout_s``) and start the frame clock then, so the take plays
                from the tracker's first pose. The first set costs a tracker several frame periods
                (it estimates the colour densities): without the wait a 30 Hz take went past frames
                1-8 and the tracker lost the athlete in the 300 ms between frames 0 and 9. The
                stamps of the frames after the first move on by the wait (:attr:`start_shift_ns`),
                so they stay the wall-clock times the frames are due; their ``clock_ns`` does not
                (the tracker predicts with it: a wait of 122 ms seen as time between frames 0 and 1
                of a 100 Hz take makes it expect a thirteenth of the motion). A device does not wait
                (a camera does not pause).
            note: called with the lines that map a stamp back to its frame (frame 0's stamp, the
                clock's shift): files only, e.g. the node's logger.
        """
        if self.video_time and self._base_ns is None:
            # Frame k is due at t0 + its video time: stamped so, not from when frame 0 was read
            # (opening and decoding the first frames can take tens of ms, which made the stamps
            # that much later than the sets' due times and the measured latency that much shorter).
            self._base_ns = time.time_ns()
        t0 = time.monotonic()
        period = 1.0 / self.fps if self.fps > 0 else 0.0
        wait_first = pace and period > 0 and self.video_time and started is not None
        while not stop.is_set():
            if pace and period > 0 and self.video_time:
                # The newest set due now; the ones before it are overdue (a camera would have dropped them).
                late = int((time.monotonic() - t0) / period) - (self.sets + self.skipped)
                if late > 0:
                    done = self.skip(late)
                    if done and skipped is not None:
                        skipped(done)
            got = self.read()
            if got is None:
                break
            if pace:
                due = t0 + got[0].index * period
                wait = due - time.monotonic()
                if wait > 0 and stop.wait(wait):
                    break
            submit(*got)
            if note is not None and self.video_time and got[0].index == 0:
                note(f'in-process source: frame 0 stamped {got[0].stamp_ns} ns (frame k: + its video time)')
            if wait_first:
                wait_first = False
                deadline = time.monotonic() + start_timeout_s
                while not started.wait(0.05) and not stop.is_set() and time.monotonic() < deadline:
                    pass
                shift = time.monotonic() - t0
                t0 += shift  # the next set is due one period on ...
                if self._base_ns is not None:
                    self._base_ns += round(shift * 1e9)  # ... and stamped so
                self.start_shift_ns = round(shift * 1e9)
                if note is not None:
                    note(f'in-process source: frame clock started at the first result, frames after 0 stamped '
                         f'{self.start_shift_ns} ns later')
        return self.sets
