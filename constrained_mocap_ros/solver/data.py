"""Data records of the solver: 2D-3D correspondences as Plücker lines, and 3D point targets.

Both refer to model points by segment index and reference-configuration coordinates (the frame in
which :class:`~constrained_mocap_ros.kinematics.KinematicTree` gives its points), so the solver can
re-transform them every iteration.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kernels import compiled, numba_kernels

from .errors import SolverError

__all__ = ['Correspondences', 'PointTargets']

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

# A Plücker direction shorter than this cannot be normalised and counts as invalid.
MIN_DIRECTION_NORM = 1e-12


def _as_points(value: npt.ArrayLike, name: str, count: int | None) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1 and arr.size == 3 and count in (None, 1):
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3 or (count is not None and arr.shape[0] != count):
        want = f'({count}, 3)' if count is not None else '(P, 3)'
        msg = f'{name}: expected shape {want}, got {arr.shape}'
        raise SolverError(msg)
    return arr


def _as_segments(value: npt.ArrayLike, name: str) -> IntArray:
    arr = np.asarray(value)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1 or (arr.size and arr.dtype.kind not in 'iu'):  # signed or unsigned integers
        msg = f'{name}: expected a 1-D integer array of segment indices, got shape {arr.shape} dtype {arr.dtype}'
        raise SolverError(msg)
    return arr.astype(np.intp)


def _as_weights(value: npt.ArrayLike | None, name: str, count: int) -> FloatArray:
    if value is None:
        return np.ones(count)
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(count, float(arr))
    if arr.shape != (count,):
        msg = f'{name}: expected shape ({count},), got {arr.shape}'
        raise SolverError(msg)
    if (arr < 0).any():  # the method: np.any's dispatch cost more than the test (tens of us a call)
        msg = f'{name}: weights must be >= 0, got minimum {np.nanmin(arr)}'
        raise SolverError(msg)
    return arr


@dataclass(frozen=True)
class Correspondences:
    """Point-line correspondences (paper eq. 5): model point ``X_i`` should lie on line ``(n_i, m_i)``.

    Rows whose numbers are not finite, or whose direction is zero, are kept here and dropped (and
    counted) by the solver. Directions need not be unit: the solver normalises ``(n, m)`` together,
    which leaves the line unchanged.

    Attributes:
        segments: shape (P,), segment index of each model point.
        points: shape (P, 3), model points in reference-configuration coordinates (m).
        lines_n: shape (P, 3), line directions (world frame).
        lines_m: shape (P, 3), line moments ``m = c x n`` (m; world frame).
        weights: shape (P,), per-correspondence cost weights (>= 0; e.g. per camera), default 1.
    """

    segments: IntArray
    points: FloatArray
    lines_n: FloatArray
    lines_m: FloatArray
    weights: FloatArray

    def __init__(
        self,
        segments: npt.ArrayLike,
        points: npt.ArrayLike,
        lines_n: npt.ArrayLike,
        lines_m: npt.ArrayLike,
        weights: npt.ArrayLike | None = None,
    ) -> None:
        seg = _as_segments(segments, 'Correspondences.segments')
        count = seg.shape[0]
        object.__setattr__(self, 'segments', seg)
        object.__setattr__(self, 'points', _as_points(points, 'Correspondences.points', count))
        object.__setattr__(self, 'lines_n', _as_points(lines_n, 'Correspondences.lines_n', count))
        object.__setattr__(self, 'lines_m', _as_points(lines_m, 'Correspondences.lines_m', count))
        object.__setattr__(self, 'weights', _as_weights(weights, 'Correspondences.weights', count))

    @classmethod
    def unchecked(cls, segments: IntArray, points: FloatArray, lines_n: FloatArray, lines_m: FloatArray,
                  weights: FloatArray) -> Correspondences:
        """Correspondences from arrays already in the checked form, without the checks.

        For rows this package makes from checked ones or from its own kernels (a concatenation,
        a subset, a camera's force rows): ``segments`` intp (P,), ``points``, ``lines_n``,
        ``lines_m`` float64 (P, 3), ``weights`` float64 (P,) >= 0. The checks cost ~10 us a
        call, and the tracker makes ~50 such sets a frame.
        """
        out = object.__new__(cls)
        object.__setattr__(out, 'segments', segments)
        object.__setattr__(out, 'points', points)
        object.__setattr__(out, 'lines_n', lines_n)
        object.__setattr__(out, 'lines_m', lines_m)
        object.__setattr__(out, 'weights', weights)
        return out

    @classmethod
    def from_rays(
        cls,
        segments: npt.ArrayLike,
        points: npt.ArrayLike,
        centers: npt.ArrayLike,
        directions: npt.ArrayLike,
        weights: npt.ArrayLike | None = None,
    ) -> Correspondences:
        """Build from rays: camera centres ``c`` (P, 3) or (3,) and directions (P, 3), world frame."""
        d = np.asarray(directions, dtype=np.float64)
        c = np.broadcast_to(np.asarray(centers, dtype=np.float64), d.shape)
        with np.errstate(invalid='ignore', divide='ignore'):
            n = d / np.linalg.norm(d, axis=-1, keepdims=True)
        return cls(segments, points, n, np.cross(c, n), weights)

    def __len__(self) -> int:
        return int(self.segments.shape[0])

    def subset(self, index: npt.ArrayLike) -> Correspondences:
        """The correspondences selected by a boolean mask or index array."""
        return Correspondences.unchecked(
            self.segments[index], self.points[index], self.lines_n[index], self.lines_m[index],
            self.weights[index],
        )

    @staticmethod
    def concatenate(parts: list[Correspondences]) -> Correspondences:
        """Stack several sets (e.g. one per camera)."""
        if not parts:
            return Correspondences(np.zeros(0, np.intp), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
        return Correspondences.unchecked(
            np.concatenate([p.segments for p in parts]),
            np.concatenate([p.points for p in parts]),
            np.concatenate([p.lines_n for p in parts]),
            np.concatenate([p.lines_m for p in parts]),
            np.concatenate([p.weights for p in parts]),
        )


@dataclass(frozen=True)
class PointTargets:
    """Point-point targets: model point ``X_i`` should coincide with the world point ``T_i``.

    The data term of inverse kinematics (synthetic ground truth) and of marker-based input.

    Attributes:
        segments: shape (P,), segment index of each model point.
        points: shape (P, 3), model points in reference-configuration coordinates (m).
        targets: shape (P, 3), world target positions (m).
        weights: shape (P,), cost weights (>= 0), default 1.
    """

    segments: IntArray
    points: FloatArray
    targets: FloatArray
    weights: FloatArray

    def __init__(
        self,
        segments: npt.ArrayLike,
        points: npt.ArrayLike,
        targets: npt.ArrayLike,
        weights: npt.ArrayLike | None = None,
    ) -> None:
        seg = _as_segments(segments, 'PointTargets.segments')
        count = seg.shape[0]
        object.__setattr__(self, 'segments', seg)
        object.__setattr__(self, 'points', _as_points(points, 'PointTargets.points', count))
        object.__setattr__(self, 'targets', _as_points(targets, 'PointTargets.targets', count))
        object.__setattr__(self, 'weights', _as_weights(weights, 'PointTargets.weights', count))

    @classmethod
    def unchecked(cls, segments: IntArray, points: FloatArray, targets: FloatArray, weights: FloatArray) -> PointTargets:
        """Targets from arrays already in the checked form, without the checks (as
        :meth:`Correspondences.unchecked`: ``segments`` intp (P,), ``points``, ``targets`` float64
        (P, 3), ``weights`` float64 (P,) >= 0); the tracker makes its prior's every step."""
        out = object.__new__(cls)
        object.__setattr__(out, 'segments', segments)
        object.__setattr__(out, 'points', points)
        object.__setattr__(out, 'targets', targets)
        object.__setattr__(out, 'weights', weights)
        return out

    def __len__(self) -> int:
        return int(self.segments.shape[0])

    def subset(self, index: npt.ArrayLike) -> PointTargets:
        """The targets selected by a boolean mask or index array."""
        return PointTargets(self.segments[index], self.points[index], self.targets[index], self.weights[index])


def clean_correspondences(corr: Correspondences, n_segments: int, kernels: str = 'numpy') -> tuple[Correspondences, int]:
    """Drop non-finite or zero-direction rows, normalise ``(n, m)``; check segment indices.

    Args:
        corr: the correspondences.
        n_segments: segments of the tree.
        kernels: ``SolverConfig.kernels``; compiled: the norms and checks in one pass
            (:func:`constrained_mocap_ros.kernels.numba_impl.line_row_checks`, the same numbers).

    Returns:
        The usable correspondences (unit ``n``) and the number dropped.

    Raises:
        SolverError: a segment index out of range.
    """
    if compiled(kernels):
        norm, ok, bad, dropped, unit = numba_kernels().line_row_checks(
            np.ascontiguousarray(corr.segments, np.int64), np.ascontiguousarray(corr.points),
            np.ascontiguousarray(corr.lines_n), np.ascontiguousarray(corr.lines_m), np.ascontiguousarray(corr.weights),
            MIN_DIRECTION_NORM, int(n_segments))
        if bad >= 0:
            _segment_error(corr.segments[bad], n_segments, 'Correspondences.segments')
    else:
        _check_segments(corr.segments, n_segments, 'Correspondences.segments')
        norm = np.linalg.norm(corr.lines_n, axis=1)
        ok = (
            np.isfinite(corr.points).all(axis=1)
            & np.isfinite(corr.lines_n).all(axis=1)
            & np.isfinite(corr.lines_m).all(axis=1)
            & np.isfinite(corr.weights)
            & (norm > MIN_DIRECTION_NORM)
        )
        dropped = int(ok.size - np.count_nonzero(ok))
        unit = None
    if dropped:
        corr = corr.subset(ok)
        norm = norm[ok]
    if unit is None:
        unit = not np.any(np.abs(norm - 1.0) > 1e-12)
    if not unit:
        inv = (1.0 / norm)[:, None]
        corr = Correspondences.unchecked(corr.segments, corr.points, corr.lines_n * inv, corr.lines_m * inv, corr.weights)
    return corr, dropped


def clean_targets(targets: PointTargets, n_segments: int, kernels: str = 'numpy') -> tuple[PointTargets, int]:
    """Drop non-finite rows; check segment indices. Returns the usable targets and the number dropped.

    ``kernels``: as :func:`clean_correspondences`; compiled, the checks run in one pass
    (:func:`constrained_mocap_ros.kernels.numba_impl.target_row_checks`, the same rows).
    """
    if compiled(kernels):
        ok, bad, dropped = numba_kernels().target_row_checks(
            np.ascontiguousarray(targets.segments, np.int64), np.ascontiguousarray(targets.points),
            np.ascontiguousarray(targets.targets), np.ascontiguousarray(targets.weights), int(n_segments))
        if bad >= 0:
            _segment_error(targets.segments[bad], n_segments, 'PointTargets.segments')
    else:
        _check_segments(targets.segments, n_segments, 'PointTargets.segments')
        ok = (
            np.isfinite(targets.points).all(axis=1)
            & np.isfinite(targets.targets).all(axis=1)
            & np.isfinite(targets.weights)
        )
        dropped = int(ok.size - np.count_nonzero(ok))
    return (targets.subset(ok) if dropped else targets), dropped


def _check_segments(segments: IntArray, n_segments: int, name: str) -> None:
    if segments.size and (segments.min() < 0 or segments.max() >= n_segments):
        _segment_error(segments[(segments < 0) | (segments >= n_segments)][0], n_segments, name)


def _segment_error(bad: int, n_segments: int, name: str) -> None:
    """Raise the SolverError naming the first segment index out of range."""
    msg = f'{name}: segment index {int(bad)} out of range (the tree has {n_segments} segments)'
    raise SolverError(msg)
