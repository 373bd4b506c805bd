"""Camera groups in worker processes: the tracker's per-camera work on more than one core.

The per-camera half of a tracker iteration (silhouettes, forces, back-projection; region energies;
density updates) is independent between cameras, while the solve needs all of them. With
``TrackerConfig.workers = k`` the tracker keeps one :class:`~.camera_group.CameraGroup` in its own
process and starts ``k`` worker processes holding one group each; every call is sent to all groups
first and collected after, so the groups compute at the same time and the tracker process works on
its own group meanwhile.

A :class:`CameraWorker` is a :class:`~.group_calls.GroupHost`, as the in-process
:class:`~.group_calls.LocalGroup` is. Wire protocol (one :class:`multiprocessing.connection.Connection`
over a Unix socket pair per worker): the tracker first sends the group's construction arguments,
then one :mod:`.group_calls` record per call; the worker runs it on its group and answers
``('ok', result)`` or ``('error', text)``. Records and results are numpy arrays and small records,
pickled; the images of :class:`~.group_calls.Prepare` (the only large argument, 0.9 MB per VGA
camera) go through shared memory instead: one anonymous ``memfd`` per worker with a fixed slot per
camera (the tracker checks every image against its camera's size), so a frame costs one copy into
the slot, not a pickle, a socket write and a read.

A worker is a fresh interpreter (``python -P -c`` calling :func:`main` with the inherited socket),
not a fork: safe in a process that runs rclpy's threads; unlike ``multiprocessing``'s spawn method
it does not re-import the caller's main module, so a user script without an
``if __name__ == '__main__'`` guard works; ``-P`` keeps a stray package folder in the working
directory from shadowing this one. A worker exits when its socket closes, so a tracker that dies,
however it dies, takes its workers with it.

A worker that dies or cannot answer raises :class:`CameraWorkerError` in the tracker, which then
moves that worker's cameras into its own process and carries on (see ``Tracker.process``).
"""
from __future__ import annotations

import mmap
import os
import signal
import socket
import subprocess
import sys
import traceback
from multiprocessing.connection import Connection
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from constrained_mocap_ros.camera import Camera

from .camera_group import CameraGroup, GroupSettings
from .errors import CameraWorkerError
from .group_calls import GROUP_CALLS, GroupCall, Prepare
from .silhouette import PartTable

__all__ = ['CameraWorker', 'CameraWorkerError', 'ImageSlots', 'main']

#: Seconds a worker gets to start (a fresh interpreter importing numpy, OpenCV and this package).
WORKER_START_TIMEOUT_S = 60.0
#: Seconds a worker gets to answer one call (calls take milliseconds; a stalled worker is failed
#: and its cameras move into the tracker process).
WORKER_CALL_TIMEOUT_S = 10.0


class ImageSlots:
    """Shared memory with one RGB image slot per camera (a ``memfd`` both processes map).

    Args:
        layout: ``(name, height, width)`` per camera.
        fd: an existing memfd to map (the worker's side); None creates one (the tracker's side).
    """

    def __init__(self, layout: Sequence[tuple[str, int, int]], fd: int | None = None) -> None:
        self.layout = [(str(n), int(h), int(w)) for n, h, w in layout]
        size = max(1, sum(h * w * 3 for _, h, w in self.layout))
        self.fd = os.memfd_create('camera-worker-images') if fd is None else fd
        if fd is None:
            os.ftruncate(self.fd, size)
        self._map = mmap.mmap(self.fd, size)
        self.arrays: dict[str, np.ndarray] = {}
        offset = 0
        for name, h, w in self.layout:
            self.arrays[name] = np.frombuffer(self._map, np.uint8, h * w * 3, offset).reshape(h, w, 3)
            offset += h * w * 3

    def write(self, images: Mapping[str, np.ndarray]) -> tuple[str, ...]:
        """Copy ``images`` into their slots; returns their names (what the worker is sent)."""
        for name, img in images.items():
            np.copyto(self.arrays[name], img)
        return tuple(images)

    def read(self, names: Sequence[str]) -> dict[str, np.ndarray]:
        """The slots of ``names`` as images (views: valid until the next write)."""
        return {n: self.arrays[n] for n in names}

    def close(self) -> None:
        """Unmap and close the memfd."""
        self.arrays = {}
        try:
            self._map.close()
        except BufferError:  # a view is still alive somewhere; the mapping goes with the process
            pass
        try:
            os.close(self.fd)
        except OSError:
            pass


class _InSlots(tuple):
    """:class:`~.group_calls.Prepare`'s images when they are in the worker's :class:`ImageSlots`."""


def _serve(conn: Connection, slots_fd: int = -1) -> None:
    """Worker process main loop: build the group, answer calls until the socket closes."""
    try:
        cameras, table, n_segments, settings, blas_threads = conn.recv()
    except (EOFError, OSError):
        return
    slots = ImageSlots([(c.name, c.height, c.width) for c in cameras], slots_fd) if slots_fd >= 0 else None
    if blas_threads > 0:
        from .blas import set_blas_threads

        set_blas_threads(blas_threads)
    try:
        group = CameraGroup(cameras, table, n_segments, settings)
    except Exception:  # noqa: BLE001 - reported to the tracker, which raises it there
        conn.send(('error', traceback.format_exc()))
        return
    try:
        conn.send(('ok', None))
    except (OSError, ValueError):  # the tracker stopped while this worker started
        return
    while True:
        try:
            call = conn.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        if isinstance(call, Prepare) and isinstance(call.images, _InSlots) and slots is not None:
            call = replace(call, images=slots.read(call.images))
        try:
            if not isinstance(call, GROUP_CALLS):
                msg = f'camera worker: {type(call).__name__} is not a group call ({[c.__name__ for c in GROUP_CALLS]})'
                raise TypeError(msg)
            out = ('ok', call.run(group))
        except Exception:  # noqa: BLE001 - the tracker decides what a failure means
            out = ('error', traceback.format_exc())
        try:
            conn.send(out)
        except (OSError, ValueError):
            return


class CameraWorker:
    """A camera group in a worker process (a :class:`~.group_calls.GroupHost`).

    Args:
        cameras: the worker's cameras.
        table: the model's part table.
        n_segments: number of model segments.
        settings: the group's parameters.
        blas_threads: OpenBLAS threads in the worker (0: leave unchanged).
        wait: wait for the worker to build its group (else call :meth:`wait_started` before
            the first call: the caller does its own start-up meanwhile).

    Raises:
        CameraWorkerError: the process did not start or its group could not be built.
    """

    in_process = False

    def __init__(self, cameras: Sequence[Camera], table: PartTable, n_segments: int, settings: GroupSettings,
                 blas_threads: int = 1, *, wait: bool = True) -> None:
        self._names = [c.name for c in cameras]
        try:
            self._slots: ImageSlots | None = ImageSlots([(c.name, c.height, c.width) for c in cameras])
        except (AttributeError, OSError):  # no memfd (not Linux): images are pickled
            self._slots = None
        slots_fd = self._slots.fd if self._slots is not None else -1
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        env = dict(os.environ)
        # The worker imports this package from where the tracker did (source tree or install).
        root = str(Path(__file__).resolve().parents[2])
        env['PYTHONPATH'] = os.pathsep.join([root, *filter(None, [env.get('PYTHONPATH')])])
        try:
            self.process = subprocess.Popen(
                # -P: no working-directory entry on sys.path, so a stray constrained_mocap_ros
                # folder where the user runs cannot shadow the package the tracker imported.
                [sys.executable, '-P', '-c', f'import {__name__} as w; w.main({theirs.fileno()}, {slots_fd})'],
                pass_fds=(theirs.fileno(), *([slots_fd] if slots_fd >= 0 else [])), env=env, stdin=subprocess.DEVNULL,
            )
        except OSError as err:
            ours.close()
            msg = f'camera worker {self._names}: cannot start {sys.executable}: {err}'
            raise CameraWorkerError(msg, self._names) from err
        finally:
            theirs.close()
        self._conn = Connection(ours.detach())
        self._pending = ''  # what the submitted call is (for messages); '' none
        try:
            self._conn.send((list(cameras), table, int(n_segments), settings, int(blas_threads)))
        except OSError as err:
            self.close()
            msg = f'camera worker {self._names}: cannot send its cameras: {err!r}'
            raise CameraWorkerError(msg, self._names) from err
        if wait:
            self.wait_started()

    def wait_started(self) -> None:
        """Wait until the worker has built its camera group.

        Raises:
            CameraWorkerError: it stopped, failed or did not answer within the start timeout
                (the worker is closed).
        """
        try:
            self._wait('start', WORKER_START_TIMEOUT_S)
        except CameraWorkerError:
            self.close()
            raise

    @property
    def names(self) -> list[str]:
        """The worker's camera names."""
        return list(self._names)

    def _wait(self, what: str, timeout: float | None = None) -> Any:
        timeout = WORKER_CALL_TIMEOUT_S if timeout is None else timeout
        try:
            if not self._conn.poll(timeout):
                msg = f'camera worker {self._names}: no answer to {what} within {timeout:.0f} s'
                raise CameraWorkerError(msg, self._names)
            status, value = self._conn.recv()
        except (EOFError, OSError) as err:
            code = self.process.poll()
            msg = f'camera worker {self._names}: process stopped during {what} (exit code {code}): {err!r}'
            raise CameraWorkerError(msg, self._names) from err
        if status != 'ok':
            msg = f'camera worker {self._names}: {what} failed:\n{value}'
            raise CameraWorkerError(msg, self._names)
        return value

    def submit(self, call: GroupCall[Any]) -> None:
        """Send a call; collect it with :meth:`result`."""
        if isinstance(call, Prepare) and self._slots is not None:
            call = replace(call, images=_InSlots(self._slots.write(call.images)))
        try:
            self._conn.send(call)
        except (OSError, ValueError) as err:
            msg = f'camera worker {self._names}: cannot send {call.what}: {err!r}'
            raise CameraWorkerError(msg, self._names) from err
        self._pending = call.what

    def result(self) -> Any:
        """Wait for the answer to the last :meth:`submit`."""
        what, self._pending = self._pending, ''
        return self._wait(what)

    def close(self) -> None:
        """Stop the worker (closing the socket ends its loop)."""
        try:
            self._conn.close()
        except OSError:
            pass
        try:
            self.process.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=2.0)
        if self._slots is not None:
            self._slots.close()
            self._slots = None


def main(fd: int, slots_fd: int = -1) -> None:
    """Worker process entry point: serve the tracker on the inherited socket ``fd``.

    Args:
        fd: the socket to the tracker.
        slots_fd: the memfd of the image slots (-1: images come pickled).
    """
    # Ctrl-C in a terminal reaches the whole process group: the tracker process handles it and
    # closes the socket, which ends this loop; the worker itself ignores it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _serve(Connection(fd), slots_fd)
