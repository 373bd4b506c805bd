"""Camera groups in worker processes: the tracker's per-camera work on more than one core.

The per-camera half of a tracker iteration (silhouettes, forces, back-projection; region energies;
density updates) is independent between cameras, while the solve needs all of them. With
``TrackerConfig.workers = k`` the tracker keeps one :class:`~.camera_group.CameraGroup` in its own
process and starts ``k`` worker processes holding one group each; every call is sent to all groups
first and collected after, so the groups compute at the same time and the tracker process works on
its own group meanwhile.

Protocol (one :class:`multiprocessing.connection.Connection` over a Unix socket pair per worker):
the tracker first sends the group's construction arguments, then ``(method, args)`` per call; the
worker answers ``('ok', result)`` or ``('error', text)``. Arguments and results are numpy arrays
and small records, pickled; the images of ``prepare`` (the only large argument, 0.9 MB per VGA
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
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .camera_group import CameraGroup, GroupSettings
from .errors import RegionError
from .silhouette import PartTable

__all__ = ['CameraWorker', 'CameraWorkerError', 'ImageSlots', 'LocalGroup', 'call_all', 'main']

#: Seconds a worker gets to start (a fresh interpreter importing numpy, OpenCV and this package).
WORKER_START_TIMEOUT_S = 60.0
#: Seconds a worker gets to answer one call (calls take milliseconds; a stalled worker is failed
#: and its cameras move into the tracker process).
WORKER_CALL_TIMEOUT_S = 10.0


class CameraWorkerError(RegionError):
    """A camera worker process failed (died, timed out, or raised).

    Attributes:
        names: the failed worker's cameras.
    """

    def __init__(self, message: str, names: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.names = tuple(names)


class LocalGroup:
    """A camera group in the tracker's own process, with the worker's submit / result interface."""

    def __init__(self, group: CameraGroup) -> None:
        self.group = group
        self._pending: tuple[str, tuple] | None = None

    @property
    def names(self) -> list[str]:
        """The group's camera names."""
        return self.group.names

    def submit(self, method: str, *args: Any) -> None:
        """Remember a call; it runs in :meth:`result` (while the workers compute theirs)."""
        self._pending = (method, args)

    def result(self) -> Any:
        """Run the remembered call and return its result."""
        method, args = self._pending
        self._pending = None
        return self.group.call(method, args)

    def close(self) -> None:
        """Release the group's threads."""
        self.group.close()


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
    """``prepare``'s images argument when the images are in the worker's :class:`ImageSlots`."""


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
    conn.send(('ok', None))
    while True:
        try:
            method, args = conn.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        if method == 'prepare' and isinstance(args[0], _InSlots) and slots is not None:
            args = (slots.read(args[0]), *args[1:])
        try:
            out = ('ok', group.call(method, args))
        except Exception:  # noqa: BLE001 - the tracker decides what a failure means
            out = ('error', traceback.format_exc())
        try:
            conn.send(out)
        except (OSError, ValueError):
            return


class CameraWorker:
    """A camera group in a worker process.

    Args:
        cameras: the worker's cameras.
        table: the model's part table.
        n_segments: number of model segments.
        settings: the group's parameters.
        blas_threads: OpenBLAS threads in the worker (0: leave unchanged).

    Raises:
        CameraWorkerError: the process did not start or its group could not be built.
    """

    def __init__(self, cameras: Sequence[Any], table: PartTable, n_segments: int, settings: GroupSettings,
                 blas_threads: int = 1) -> None:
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
        self._pending: str | bool = False
        try:
            self._conn.send((list(cameras), table, int(n_segments), settings, int(blas_threads)))
        except OSError as err:
            self.close()
            msg = f'camera worker {self._names}: cannot send its cameras: {err!r}'
            raise CameraWorkerError(msg, self._names) from err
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

    def submit(self, method: str, *args: Any) -> None:
        """Send a call; collect it with :meth:`result`."""
        if method == 'prepare' and self._slots is not None:
            args = (_InSlots(self._slots.write(args[0])), *args[1:])
        try:
            self._conn.send((method, args))
        except (OSError, ValueError) as err:
            msg = f'camera worker {self._names}: cannot send {method}: {err!r}'
            raise CameraWorkerError(msg, self._names) from err
        self._pending = method

    def result(self) -> Any:
        """Wait for the answer to the last :meth:`submit`."""
        method, self._pending = self._pending, False
        return self._wait(str(method))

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


def call_all(groups: Sequence[Any], method: str, *args: Any, per_group: Sequence[tuple] | None = None) -> list[Any]:
    """Call ``method`` on every group at the same time; results in group order.

    Args:
        groups: :class:`LocalGroup` / :class:`CameraWorker` objects.
        method: the group method.
        *args: arguments for every group.
        per_group: instead of ``args``, one argument tuple per group.

    Raises:
        CameraWorkerError: the first failure, after every other group's answer was collected
            (so no answer is left in a pipe).
    """
    error: CameraWorkerError | None = None
    sent = []
    for i, g in enumerate(groups):
        try:
            g.submit(method, *(per_group[i] if per_group is not None else args))
            sent.append(True)
        except CameraWorkerError as err:
            error = error or err
            sent.append(False)
    results: list[Any] = [None] * len(groups)
    # Local groups compute now, while the workers compute theirs; then the workers' answers.
    order = sorted(range(len(groups)), key=lambda i: not isinstance(groups[i], LocalGroup))
    for i in order:
        if not sent[i] or error is not None and isinstance(groups[i], LocalGroup):
            continue
        try:
            results[i] = groups[i].result()
        except CameraWorkerError as err:
            error = error or err
    if error is not None:
        raise error
    return results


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
