r"""The planar pedal example of paper section 3.1, in closed form and with the soft-constraint solver.

A two-link leg: joint 1 at the origin (angle ``theta_1``), joint 2 at ``j = (0, 3)`` (angle
``theta_2``), end effector (foot) at ``p = (0, 5)`` in the reference configuration; the foot must stay
on the circle of radius 1 about ``C = (0, 4)`` (a pedal).

Closed form (derived here; the extracted eq. 11-13 of the paper are partly garbled). Eq. 10-11::

    p'(theta_1, theta_2) = R(theta_1) (R(theta_2) (p - j) + j)
                         = (-2 sin(theta_1 + theta_2) - 3 sin theta_1,  2 cos(theta_1 + theta_2) + 3 cos theta_1)

With the knee ``K = (-3 sin theta_1, 3 cos theta_1)``, ``d = C - K`` and the shank direction
``u = (-sin phi, cos phi)``, ``phi = theta_1 + theta_2``, eq. 12 ``|K + 2u - C| = 1`` becomes
``4 - 4 u.d + |d|^2 = 1``; with ``|d|^2 = 25 - 24 cos theta_1``::

    u.d = -3 sin theta_1 sin phi + (4 - 3 cos theta_1) cos phi = 7 - 6 cos theta_1

so, writing ``u.d = |d| cos(phi + atan2(3 sin theta_1, 4 - 3 cos theta_1))``::

    theta_2 = -theta_1 - atan2(3 sin theta_1, 4 - 3 cos theta_1)
              + sigma * acos((7 - 6 cos theta_1) / sqrt(25 - 24 cos theta_1)),   sigma = +-1.

It exists iff ``(7 - 6c)^2 <= 25 - 24c`` with ``c = cos theta_1``, i.e. ``3c^2 - 5c + 2 <= 0``,
``c in [2/3, 1]``: ``|theta_1| <= acos(2/3) = 0.8411 rad`` (48.19 deg) — the knee-to-centre distance
``sqrt(25 - 24c)`` must lie in ``[1, 3]``; the paper's ``sqrt(-6 + 15 cos - 9 cos^2)`` is
``sqrt(-3 (3c^2 - 5c + 2))``, zero at the same ends. Both branches meet at the range ends and at
``theta_1 = 0`` (leg stretched, foot at the top of the circle). The branch ``sigma = +1`` is the
one of the paper's eq. 13 (its ``p_1, p_2`` agree with ours to round-off, see
:func:`paper_end_effector`).

Soft-constraint construction (the paper's own, and the cyclist model's): the planar chain is a 3D
tree with z-axis joints, plus a *crank* segment on the ground rotating about ``C`` (one extra joint,
as "the pedals introduce one additional joint"), and one ``point_point`` constraint set between the
foot and the crank tip. A circle is not a point, but the crank tip is: keeping the foot on the
crank tip keeps it on the circle for any crank angle. A second set ('ground_fixed', point_world)
holds the ground (the tree's root is always free) where it is. The data term drives ``theta_1``
with one point target on the knee; nothing about ``theta_2`` or the crank is given.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Joint, KinematicTree, Pose

from .config import SolverConfig
from .data import PointTargets
from .optimizer import PoseSolver

__all__ = [
    'CIRCLE_CENTER',
    'CIRCLE_RADIUS',
    'PedalSolution',
    'end_effector',
    'feasible_theta1_range',
    'paper_end_effector',
    'pedal_model',
    'pedal_targets',
    'solve_pedal',
    'theta2_closed_form',
]

FloatArray = npt.NDArray[np.float64]

CIRCLE_CENTER = np.array([0.0, 4.0])
CIRCLE_RADIUS = 1.0
JOINT_2 = np.array([0.0, 3.0])
FOOT = np.array([0.0, 5.0])

# Segment indices of the pedal model.
GROUND, THIGH, SHANK, CRANK = 0, 1, 2, 3


def end_effector(theta1: npt.ArrayLike, theta2: npt.ArrayLike) -> FloatArray:
    """Foot position (eq. 10-11): shape (...,) x 2 angles (rad) -> (..., 2)."""
    t1 = np.asarray(theta1, dtype=np.float64)
    t2 = np.asarray(theta2, dtype=np.float64)
    return np.stack([-2.0 * np.sin(t1 + t2) - 3.0 * np.sin(t1), 2.0 * np.cos(t1 + t2) + 3.0 * np.cos(t1)], axis=-1)


def feasible_theta1_range() -> tuple[float, float]:
    """The ``theta_1`` interval (rad) on which the foot can reach the circle: ``+-acos(2/3)``."""
    a = float(np.arccos(2.0 / 3.0))
    return -a, a


def theta2_closed_form(theta1: npt.ArrayLike, branch: int = 1) -> FloatArray:
    """``theta_2(theta_1)`` keeping the foot on the circle (rad); NaN outside the feasible range.

    Args:
        theta1: shape (...,), rad.
        branch: ``sigma``, +1 (the paper's eq. 13) or -1.
    """
    t1 = np.asarray(theta1, dtype=np.float64)
    c = np.cos(t1)
    ratio = (7.0 - 6.0 * c) / np.sqrt(25.0 - 24.0 * c)
    # Round-off can push the ratio just past 1 at the range ends and at theta_1 = 0.
    feasible = ratio <= 1.0 + 1e-12
    acos = np.arccos(np.clip(ratio, -1.0, 1.0))
    out = -t1 - np.arctan2(3.0 * np.sin(t1), 4.0 - 3.0 * c) + float(np.sign(branch)) * acos
    return np.where(feasible, out, np.nan)


def paper_end_effector(theta1: npt.ArrayLike) -> FloatArray:
    """The paper's eq. 13 ``(p_1, p_2)`` as extracted, for checking: shape (...,) -> (..., 2)."""
    t = np.asarray(theta1, dtype=np.float64)
    c, s = np.cos(t), np.sin(t)
    root = np.sqrt(np.maximum(-6.0 + 15.0 * c - 9.0 * c**2, 0.0))
    den = 24.0 * c - 25.0
    p1 = -(36.0 * s * c + 12.0 * root * c - 33.0 * s - 16.0 * root) / den
    p2 = -(-36.0 * c**2 - 15.0 * c + 12.0 * s * root + 56.0) / den
    return np.stack([p1, p2], axis=-1)


def pedal_model(constraint_weight: float = 100.0, ground_weight: float = 1e6) -> object:
    """The pedal example as a :class:`~constrained_mocap_ros.model.types.Model` (z-axis joints, m).

    Segments: ground (root), thigh (joint ``theta_1`` at the origin), shank (``theta_2`` at (0, 3)),
    crank (on the ground, joint about ``C``). Constraint sets: 'foot_on_pedal' (point_point: shank
    point (0, 5, 0) on the crank tip (0, 5, 0)) and 'ground_fixed' (point_world: three ground
    points at their world positions, as the cyclist's pedal axis is fixed on the bike).
    """
    from constrained_mocap_ros.model.types import ConstraintSet, Model, PointPair, Segment

    z = (0.0, 0.0, 1.0)
    tree = KinematicTree(
        ['ground', 'thigh', 'shank', 'crank'],
        [-1, GROUND, THIGH, GROUND],
        [
            Joint('theta_1', THIGH, z, (0.0, 0.0, 0.0)),
            Joint('theta_2', SHANK, z, (0.0, 3.0, 0.0)),
            Joint('crank', CRANK, z, (0.0, 4.0, 0.0), -np.inf, np.inf),
        ],
    )
    foot = (0.0, 5.0, 0.0)
    segments = tuple(
        Segment(name, None if parent < 0 else tree.segment_names[parent], ())
        for name, parent in zip(tree.segment_names, tree.parents)
    )
    pedal = ConstraintSet('foot_on_pedal', 'point_point', float(constraint_weight),
                          (PointPair(SHANK, foot, CRANK, foot),))
    pins = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    ground = ConstraintSet('ground_fixed', 'point_world', float(ground_weight),
                           tuple(PointPair(GROUND, p, -1, p) for p in pins))
    return Model('planar_pedal', 'paper section 3.1 pedal example', segments, tree, (pedal, ground), tree.zero_pose())


def pedal_targets(theta1: float, *, foot_pull: npt.ArrayLike | None = None, pull_weight: float = 0.0) -> PointTargets:
    """Data of one driven configuration: the knee at ``(-3 sin theta_1, 3 cos theta_1)`` (weight 1),
    and optionally a conflicting pull of the foot towards ``foot_pull`` (x, y) with weight
    ``pull_weight`` (the image evidence a soft constraint has to resist)."""
    knee = (-3.0 * np.sin(theta1), 3.0 * np.cos(theta1), 0.0)
    segs, pts, tgts, weights = [THIGH], [(0.0, 3.0, 0.0)], [knee], [1.0]
    if foot_pull is not None and pull_weight > 0:
        fx, fy = np.asarray(foot_pull, dtype=np.float64)
        segs.append(SHANK)
        pts.append((0.0, 5.0, 0.0))
        tgts.append((fx, fy, 0.0))
        weights.append(pull_weight)
    return PointTargets(np.array(segs), np.array(pts), np.array(tgts), np.array(weights))


@dataclass(frozen=True)
class PedalSolution:
    """A soft-constrained solve of the pedal example.

    Attributes:
        theta1: solved ``theta_1`` (rad).
        theta2: solved ``theta_2`` (rad).
        crank: solved crank angle (rad).
        foot: foot position (x, y) (m... or model units).
        circle_distance: ``| |foot - C| - 1 |``, the foot's distance from the circle.
        pedal_distance: distance between the foot and the crank tip (the constraint residual).
        converged: the solver's flag.
        iterations: solver iterations.
    """

    theta1: float
    theta2: float
    crank: float
    foot: FloatArray
    circle_distance: float
    pedal_distance: float
    converged: bool
    iterations: int


def solve_pedal(
    theta1: float,
    theta2_start: float,
    *,
    constraint_weight: float = 100.0,
    ground_weight: float = 1e6,
    foot_pull: npt.ArrayLike | None = None,
    pull_weight: float = 0.0,
    config: SolverConfig | None = None,
    model: object | None = None,
) -> PedalSolution:
    """Drive ``theta_1`` and let the soft constraint find ``theta_2`` and the crank angle.

    Args:
        theta1: the driven angle (rad), via the knee target.
        theta2_start: initial ``theta_2`` (rad); the initial crank angle points at the foot.
        constraint_weight: weight of 'foot_on_pedal'.
        ground_weight: weight of 'ground_fixed'.
        foot_pull: optional conflicting target for the foot, see :func:`pedal_targets`.
        pull_weight: its weight.
        config: solver options (default: no robust loss, joint limits ignored, one target is enough
            data because the constraints carry the rest).
        model: a :func:`pedal_model` to reuse.
    """
    model = model if model is not None else pedal_model(constraint_weight, ground_weight)
    config = config if config is not None else SolverConfig(robust_loss='none', joint_limits='none', min_data_equations=3,
                                                             max_iterations=100)
    foot0 = end_effector(theta1, theta2_start)
    crank0 = float(np.arctan2(-(foot0[0] - CIRCLE_CENTER[0]), foot0[1] - CIRCLE_CENTER[1]))
    start = Pose(np.eye(4), np.array([theta1, theta2_start, crank0]))
    solver = PoseSolver(model, config=config)
    res = solver.solve(start, targets=pedal_targets(theta1, foot_pull=foot_pull, pull_weight=pull_weight),
                       constraint_weights={'foot_on_pedal': constraint_weight, 'ground_fixed': ground_weight})
    foot = model.tree.transform_points(res.pose, [SHANK], [(0.0, 5.0, 0.0)])[0, :2]
    pedal_mm = float(res.constraint_distances_mm['foot_on_pedal'][0])
    t1, t2, crank = (float(v) for v in res.pose.theta)
    return PedalSolution(t1, t2, crank, foot, float(abs(np.linalg.norm(foot - CIRCLE_CENTER) - CIRCLE_RADIUS)),
                         pedal_mm * 1e-3, res.converged, res.iterations)
