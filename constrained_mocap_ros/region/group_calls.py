"""What the tracker asks of its camera groups, as typed records, and where a group runs.

A :class:`~.camera_group.CameraGroup` runs in the tracker's process (:class:`LocalGroup`) or in a
worker process (:class:`~.camera_worker.CameraWorker`); both are a :class:`GroupHost`. The tracker
sends every host the same :class:`GroupCall` record (:class:`Prepare`, :class:`Forces`,
:class:`RegionEnergy`, :class:`UpdateDensities`, :class:`Reset`): a small picklable record whose
:meth:`~GroupCall.run` calls the group, so a worker executes exactly what the tracker would, and
nothing dispatches on method-name strings. :func:`call_all` submits a call to every host first and
collects the answers after, so the groups compute at the same time.
"""
from __future__ import annotations

import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Mapping, Protocol, Sequence, TypeVar

import numpy as np
import numpy.typing as npt

from .errors import CameraWorkerError
from .forces import ForceConfig

if TYPE_CHECKING:
    from .camera_group import CameraForces, CameraGroup

__all__ = [
    'Forces',
    'GroupCall',
    'GroupHost',
    'LocalGroup',
    'Prepare',
    'RegionEnergy',
    'Reset',
    'UpdateDensities',
    'call_all',
    'call_each',
]

FloatArray = npt.NDArray[np.float64]
ResultT = TypeVar('ResultT', covariant=True)


class GroupCall(Protocol[ResultT]):
    """One request to a camera group; ``what`` names it in error messages."""

    what: ClassVar[str]

    def run(self, group: CameraGroup) -> ResultT:
        """Execute the request on ``group`` (in whichever process holds it)."""
        ...


@dataclass(frozen=True)
class Prepare:
    """:meth:`CameraGroup.prepare`: crop, downsample and bin the frame's images.

    Attributes:
        images: camera name -> checked RGB image (the group's cameras that have one).
        seg2world: shape (S, 4, 4), predicted segment motions.
        levels: pyramid levels of this frame.
        search_scale: the frame's search-range multiplier.
        finest: the finest level the frame is refined at (levels below it are not prepared).
    """

    what: ClassVar[str] = 'prepare'
    #: May run while a background density update of the group is pending (:class:`LocalGroup`).
    overlaps_density_update: ClassVar[bool] = True
    images: Mapping[str, npt.NDArray[np.uint8]]
    seg2world: FloatArray
    levels: int
    search_scale: float
    finest: int = 0

    def run(self, group: CameraGroup) -> tuple[list[str], list[str]]:
        return group.prepare(self.images, self.seg2world, self.levels, self.search_scale, self.finest)


@dataclass(frozen=True)
class Forces:
    """:meth:`CameraGroup.forces`: contour forces and their correspondences at one level.

    Attributes:
        level: pyramid level.
        seg2world: shape (S, 4, 4), current segment motions.
        render: re-render the silhouettes (else re-project the last render's contour points).
        force_cfg: the force parameters.
    """

    what: ClassVar[str] = 'forces'
    level: int
    seg2world: FloatArray
    render: bool
    force_cfg: ForceConfig

    def run(self, group: CameraGroup) -> list[CameraForces]:
        return group.forces(self.level, self.seg2world, self.render, self.force_cfg)


@dataclass(frozen=True)
class RegionEnergy:
    """:meth:`CameraGroup.region_energy` at the segment motions ``seg2world``, shape (S, 4, 4)."""

    what: ClassVar[str] = 'region_energy'
    seg2world: FloatArray

    def run(self, group: CameraGroup) -> float:
        return group.region_energy(self.seg2world)


@dataclass(frozen=True)
class UpdateDensities:
    """:meth:`CameraGroup.update_densities`: blend the final segmentation into the densities.

    Attributes:
        seg2world: shape (S, 4, 4), the frame's final segment motions.
        trusted: shape (S,), segments whose densities may be updated (None: all).
        cameras: the cameras to update (None: every viewed one; others' names are ignored).
    """

    what: ClassVar[str] = 'update_densities'
    seg2world: FloatArray
    trusted: npt.NDArray[np.bool_] | None
    cameras: tuple[str, ...] | None = None

    def run(self, group: CameraGroup) -> None:
        group.update_densities(self.seg2world, self.trusted, self.cameras)

    def job(self, group: CameraGroup) -> Callable[[], None]:
        """The update as a function to run later (:meth:`CameraGroup.density_job`)."""
        return group.density_job(self.seg2world, self.trusted, self.cameras)


@dataclass(frozen=True)
class Reset:
    """:meth:`CameraGroup.reset`: forget the colour densities (``segments``: only theirs)."""

    what: ClassVar[str] = 'reset'
    segments: tuple[int, ...] | None = None

    def run(self, group: CameraGroup) -> None:
        group.reset(self.segments)


#: Every call a worker process accepts.
GROUP_CALLS = (Prepare, Forces, RegionEnergy, UpdateDensities, Reset)


class GroupHost(Protocol):
    """Where one camera group runs: this process (:class:`LocalGroup`) or a worker process.

    ``submit`` starts a call and ``result`` returns its answer, so a tracker can start all
    groups before waiting for any.
    """

    #: True for the group in the tracker's own process (it computes in :meth:`result`).
    in_process: bool

    @property
    def names(self) -> list[str]:
        """The group's camera names."""
        ...

    def submit(self, call: GroupCall[Any]) -> None:
        """Start ``call``.

        Raises:
            CameraWorkerError: a worker host could not be reached.
        """
        ...

    def result(self) -> Any:
        """The answer of the last submitted call.

        Raises:
            CameraWorkerError: a worker host failed (died, timed out, or its call raised).
        """
        ...

    def close(self) -> None:
        """Release the group's threads or process."""
        ...


class LocalGroup:
    """A camera group in the tracker's own process (a :class:`GroupHost`).

    With ``background_densities`` an :class:`UpdateDensities` call returns at once and runs on a
    helper thread, while the caller goes on: it returns the frame's result, and the next frame
    checks its images, predicts and prepares (:class:`Prepare` runs alongside the update: it does
    not read the densities being updated). Any other call waits for the update first, so every
    force and energy sees the densities exactly as without the thread. The update's kernels and
    OpenCV calls release the GIL, so on two cores it overlaps with the next frame's preparation.

    Attributes:
        waited_s: time calls spent waiting for a background update, since the last :meth:`take_waited_s`.
    """

    in_process = True

    def __init__(self, group: CameraGroup, background_densities: bool = False) -> None:
        self.group = group
        self._pending: GroupCall[Any] | None = None
        self._pool = ThreadPoolExecutor(1, thread_name_prefix='densities') if background_densities else None
        self._update: Future[None] | None = None
        self.waited_s = 0.0

    @property
    def names(self) -> list[str]:
        """The group's camera names."""
        return self.group.names

    def submit(self, call: GroupCall[Any]) -> None:
        """Remember a call; it runs in :meth:`result` (while the workers compute theirs)."""
        self._pending = call

    def result(self) -> Any:
        """Run the remembered call and return its result (a background update: start it, None)."""
        call, self._pending = self._pending, None
        if not getattr(call, 'overlaps_density_update', False):
            self.settle()
        if self._pool is not None and isinstance(call, UpdateDensities):
            self._update = self._pool.submit(call.job(self.group))
            return None
        return call.run(self.group)

    def settle(self) -> None:
        """Wait for a background density update to finish (its error, if any, is raised here)."""
        update, self._update = self._update, None
        if update is not None:
            t0 = time.perf_counter()
            try:
                update.result()
            finally:
                self.waited_s += time.perf_counter() - t0

    def take_waited_s(self) -> float:
        """:attr:`waited_s`, reset to 0."""
        waited, self.waited_s = self.waited_s, 0.0
        return waited

    def close(self) -> None:
        """Finish a background update, release the group's threads."""
        try:
            self.settle()
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True)
                self._pool = None
            self.group.close()


def call_each(hosts: Sequence[GroupHost], calls: Sequence[GroupCall[ResultT]]) -> list[ResultT]:
    """Run ``calls[i]`` on ``hosts[i]``, all at the same time; results in host order.

    Raises:
        CameraWorkerError: the first failure, after every other host's answer was collected
            (so no answer is left in a pipe).
    """
    error: CameraWorkerError | None = None
    sent = []
    for host, call in zip(hosts, calls):
        try:
            host.submit(call)
            sent.append(True)
        except CameraWorkerError as err:
            error = error or err
            sent.append(False)
    results: list[Any] = [None] * len(hosts)
    # Local groups compute now, while the workers compute theirs; then the workers' answers.
    order = sorted(range(len(hosts)), key=lambda i: not hosts[i].in_process)
    for i in order:
        if not sent[i] or error is not None and hosts[i].in_process:
            continue
        try:
            results[i] = hosts[i].result()
        except CameraWorkerError as err:
            error = error or err
    if error is not None:
        raise error
    return results


def call_all(hosts: Sequence[GroupHost], call: GroupCall[ResultT]) -> list[ResultT]:
    """Run the same ``call`` on every host (see :func:`call_each`)."""
    return call_each(hosts, [call] * len(hosts))
