"""Degree-of-freedom analysis of a model: Grübler's count and the numerical rank count must agree.

Grübler's mechanism (paper eq. 9): the moving links are the model's segments; the joints are

* the free root motion: a 6-freedom joint between the ground and the root segment;
* per non-root segment, its revolute axes together: one joint of ``f`` = number of axes between
  the parent and the segment (``f = 0``: gear rigidly attached, e.g. the board to the left foot);
* per pair of links joined by point constraints (all enabled sets together, grouped by the
  unordered pair ``segment_a``/``segment_b``, the world being the ground): one joint of
  ``f = 6 - rank`` of those points on the relative rigid motion (1 point: 3, 2 points: 1,
  3 non-collinear points: 0; :func:`~constrained_mocap_ros.kinematics.point_contact_freedom`).

Numerical count: ``6 + n - rank`` of all enabled constraint rows
(:func:`~constrained_mocap_ros.kinematics.coincidence_rows`) at random generic poses (the largest
rank over a few poses: the generic rank).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import (
    Pose,
    coincidence_rows,
    exp_se3,
    grubler_dof,
    numerical_rank,
    point_contact_freedom,
)
from constrained_mocap_ros.kinematics.grubler import RANK_RTOL

from .types import Model

__all__ = ['DofAnalysis', 'GrueblerJoint', 'analyse_dof', 'random_pose']

FloatArray = npt.NDArray[np.float64]

GROUND = 'world'


@dataclass(frozen=True)
class GrueblerJoint:
    """One joint of Grübler's count.

    Attributes:
        name: root | the segment's name (its revolute axes) | ``<a>~<b>`` for point constraints.
        kind: 'root', 'revolute' or 'constraint'.
        links: the two links it joins (``'world'`` is the ground).
        freedom: ``f_i``.
        detail: the joint names or constraint sets it stands for.
    """

    name: str
    kind: str
    links: tuple[str, str]
    freedom: int
    detail: tuple[str, ...] = ()


@dataclass(frozen=True)
class DofAnalysis:
    """Result of :func:`analyse_dof`.

    Attributes:
        n_links: ``N``, moving links (segments).
        joints: the ``g`` joints of Grübler's count.
        dof_grubler: ``6 (N - g) + sum f_i``.
        n_unknowns: ``6 + n``, pose increments of the open tree.
        constraint_rows: number of stacked constraint rows (3 per enabled point pair).
        constraint_rank: generic numerical rank of those rows.
        dof_numerical: ``n_unknowns - constraint_rank``.
        singular_values: of the rows at the pose of the largest rank, descending.
    """

    n_links: int
    joints: tuple[GrueblerJoint, ...]
    dof_grubler: int
    n_unknowns: int
    constraint_rows: int
    constraint_rank: int
    dof_numerical: int
    singular_values: tuple[float, ...]

    @property
    def agree(self) -> bool:
        """Whether the two counts agree."""
        return self.dof_grubler == self.dof_numerical


def random_pose(model: Model, rng: np.random.Generator) -> Pose:
    """A generic pose: random root motion, joint angles uniform within the limits (clipped to +-pi)."""
    tree = model.tree
    lo = np.maximum(tree.lower, -np.pi)
    hi = np.minimum(tree.upper, np.pi)
    return Pose(exp_se3(rng.normal(size=6)), rng.uniform(lo, hi))


def analyse_dof(
    model: Model,
    *,
    seed: int = 0,
    n_poses: int = 3,
    include_disabled: bool = False,
    rtol: float = RANK_RTOL,
) -> DofAnalysis:
    """Grübler's and the numerical DOF count of a model.

    Args:
        model: the model.
        seed: seed of the random generic poses.
        n_poses: how many random poses to take the largest rank over (>= 1).
        include_disabled: also count constraint sets with ``enabled: false``.
        rtol: relative singular value tolerance of the ranks.
    """
    tree = model.tree
    names = tree.segment_names
    joints: list[GrueblerJoint] = [GrueblerJoint('root', 'root', (GROUND, names[0]), 6)]
    for s in range(1, len(names)):
        own = tree.segment_joints[s]
        joints.append(
            GrueblerJoint(names[s], 'revolute', (names[tree.parents[s]], names[s]), len(own),
                          tuple(tree.joint_names[j] for j in own))
        )
    csets = [c for c in model.constraints if c.enabled or include_disabled]
    groups: dict[tuple[int, int], tuple[list[tuple[float, float, float]], list[str]]] = {}
    seg_a, pts_a, seg_b = [], [], []
    for cset in csets:
        for pair in cset.pairs:
            key = (min(pair.segment_a, pair.segment_b), max(pair.segment_a, pair.segment_b))
            pts, sets = groups.setdefault(key, ([], []))
            # The points as seen on one of the two links (the same one for every pair of the group).
            pts.append(pair.point_a if pair.segment_a == key[1] else pair.point_b)
            if cset.name not in sets:
                sets.append(cset.name)
            seg_a.append(pair.segment_a)
            pts_a.append(pair.point_a)
            seg_b.append(pair.segment_b)
    for (i, j), (pts, sets) in groups.items():
        a, b = (GROUND if i < 0 else names[i]), names[j]
        joints.append(GrueblerJoint(f'{a}~{b}', 'constraint', (a, b), point_contact_freedom(pts, rtol=rtol),
                                    tuple(sets)))
    dof_grubler = grubler_dof(len(names), [jt.freedom for jt in joints])

    rng = np.random.default_rng(seed)
    best_rank, best_sv = 0, np.zeros(0)
    if seg_a:
        for _ in range(max(1, n_poses)):
            rows = coincidence_rows(tree, random_pose(model, rng), seg_a, pts_a, seg_b)
            sv = np.linalg.svd(rows, compute_uv=False)
            rank = numerical_rank(rows, rtol=rtol)
            if rank >= best_rank:
                best_rank, best_sv = rank, sv
    return DofAnalysis(
        n_links=len(names),
        joints=tuple(joints),
        dof_grubler=dof_grubler,
        n_unknowns=tree.n_dof,
        constraint_rows=3 * len(seg_a),
        constraint_rank=best_rank,
        dof_numerical=tree.n_dof - best_rank,
        singular_values=tuple(float(v) for v in best_sv),
    )
