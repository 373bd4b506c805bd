"""Degrees of freedom of closed kinematic chains: Grübler's count and the numerical rank count.

Grübler (paper eq. 9): a mechanism of ``N`` moving links and ``g`` joints with ``f_i`` freedoms each
has ``F = 6 N - sum_i (6 - f_i) = 6 (N - g) + sum_i f_i`` degrees of freedom (3 instead of 6 for
planar mechanisms). Point constraints act as joints: a set of model points of link ``a`` held on
the coincident points of link ``b`` (or of the ground) leaves ``f = 6 - rank`` relative freedoms,
where ``rank`` is that of the map from the relative twist to the points' relative velocities:
one point leaves 3 (a ball joint), two distinct points 1 (a hinge through them), three or more
non-collinear points 0 (a weld).

Numerically, the free DOF of a tree with ``6 + n`` pose increments and stacked constraint rows
``A`` is ``6 + n - rank(A)`` at a generic configuration. Both counts assume the constraints are
independent; when they disagree the model is over- (or under-) constrained in a way Grübler cannot
see, or the configuration is not generic.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .errors import KinematicsError
from .se3 import hat3
from .tree import KinematicTree, Pose

__all__ = [
    'RANK_RTOL',
    'coincidence_rows',
    'grubler_dof',
    'numerical_rank',
    'point_contact_freedom',
]

FloatArray = npt.NDArray[np.float64]

#: Singular values below ``RANK_RTOL * largest`` count as zero in numerical ranks.
RANK_RTOL = 1e-9


def grubler_dof(n_links: int, freedoms: Sequence[int], *, planar: bool = False) -> int:
    """Grübler's count ``F = d (N - g) + sum f_i`` (eq. 9), ``d = 6`` (3 if planar).

    Args:
        n_links: ``N``, the number of moving links (the ground not counted).
        freedoms: ``f_i`` of each of the ``g`` joints (a free-floating root is a joint of ``d``
            freedoms to the ground; a rigid attachment is a joint of 0).

    Returns:
        The mechanism's degrees of freedom (negative: over-constrained).
    """
    d = 3 if planar else 6
    if any(not 0 <= f <= d for f in freedoms):
        msg = f'joint freedoms must lie in 0..{d}, got {list(freedoms)}'
        raise KinematicsError(msg)
    return d * (n_links - len(freedoms)) + int(sum(freedoms))


def numerical_rank(rows: npt.ArrayLike, *, rtol: float = RANK_RTOL) -> int:
    """Rank of a matrix by SVD with a relative tolerance: ``#{s_i > rtol * s_max}``."""
    a = np.asarray(rows, dtype=np.float64)
    if a.size == 0:
        return 0
    s = np.linalg.svd(a, compute_uv=False)
    return int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0


def point_contact_freedom(points: npt.ArrayLike, *, rtol: float = RANK_RTOL) -> int:
    """Relative freedoms left by holding ``points`` of one body on coincident points of another.

    Args:
        points: shape (k, 3), the coincident points (m), in any common frame.

    Returns:
        ``6 - rank`` of the map ``[omega, v] -> (omega x p_i + v)_i``: 3 for one point, 1 for
        two distinct points, 0 for three or more non-collinear points.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        return 6
    p = p - p.mean(axis=0)  # the rank does not depend on the frame; centring conditions it
    scale = max(float(np.abs(p).max()), 1e-300)
    rows = np.concatenate([-hat3(p / scale), np.broadcast_to(np.eye(3), (len(p), 3, 3))], axis=2)
    return 6 - numerical_rank(rows.reshape(-1, 6), rtol=rtol)


def coincidence_rows(
    tree: KinematicTree,
    pose: Pose,
    segments_a: npt.ArrayLike,
    points_a: npt.ArrayLike,
    segments_b: npt.ArrayLike,
) -> FloatArray:
    """Linearised point-coincidence constraints, three rows per point, in the 6 + n increments.

    Row block ``i`` is ``d(X_a - X_b)/d chi`` with ``X_b`` the material point of segment ``b`` that
    currently coincides with ``X_a``, i.e. ``J_a(X_a) - J_b(X_a)``; for the ground
    (``segments_b[i] == -1``) just ``J_a(X_a)``. It depends on the relative motion of the two
    segments only, as the constraint's linearisation on the constraint manifold does, so its rank
    at any generic pose is the rank of the constraint.

    Args:
        tree: the kinematic tree.
        pose: the pose to linearise at.
        segments_a: shape (k,), segment of each constrained point.
        points_a: shape (k, 3), the points in reference coordinates (m).
        segments_b: shape (k,), the other segment of each point, -1 for the ground.

    Returns:
        shape (3 k, 6 + n).
    """
    sa = np.asarray(segments_a, dtype=np.intp).reshape(-1)
    sb = np.asarray(segments_b, dtype=np.intp).reshape(-1)
    pa = np.asarray(points_a, dtype=np.float64).reshape(-1, 3)
    world = tree.transform_points(pose, sa, pa)
    jac = tree.point_jacobian(pose, sa, world)
    moving = sb >= 0
    if moving.any():
        jac[moving] -= tree.point_jacobian(pose, sb[moving], world[moving])
    return jac.reshape(-1, tree.n_dof)
