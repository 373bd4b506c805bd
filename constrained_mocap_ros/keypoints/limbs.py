"""Per-limb re-initialisation from keypoints: one limb that stays wrong is re-fitted, the body kept.

The whole-body re-initialisation (:meth:`.feed.KeypointFeed.after`) needs lost frames; a single
limb can be wrong while the frame is not lost (an arm held 90 degrees off that the silhouettes
never pull back: its contour is a small part of the body's). Per limb:

* **Limbs** (:func:`limb_chains`): the branches of the kinematic tree that are plain chains (each
  segment at most one child) hanging off a segment with several children, and that carry at
  least two mapped keypoints moved by their joints: on the human model both arms (upper arm,
  forearm, hand), both legs (thigh, shank, foot) and the head. A keypoint at the limb's own root
  joint (the shoulder for an arm) is not one of them: the limb's joints do not move it.
* **Disagreement** (:class:`LimbWatch`): per frame set, a limb's distance is the median distance
  of its keypoints' model points to the triangulated keypoints (at least two triangulated); above
  ``keypoint_limb_reinit_m`` it disagrees. ``keypoint_limb_reinit_frames`` frames in a row of
  disagreement make it due (one frame is a detector's or the triangulation's outlier, not a lost
  limb). Not evidence either way (the count is kept): a frame whose other keypoints (trunk:
  shoulders, hips) do not agree with the pose either (the keypoints or the whole body are off,
  not one limb: the whole-body re-initialisation's case), and a limb whose triangulated keypoints
  jumped farther than the threshold since the previous frame (a triangulation outlier: on a
  simulated snowboarder frame all keypoints 0.1-1.4 m off at once, the trunk's least).
* **Re-fit** (:func:`refit_limb`): the limb's joint angles alone (the explicit solver with only
  those unknowns free, the root and every other joint held) fitted to the frame's keypoint rays
  (the point-line rows of the limb's keypoints in every camera), with the constraint sets that
  touch the limb as equalities, from the tracked angles and from the model's initial and zero
  pose angles; the fit with the smallest data cost is kept if it brings the limb's keypoints
  closer to the triangulated points than the tracked pose.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model
from constrained_mocap_ros.solver import Correspondences, SolverConfig, solve_explicit

from .mapping import KeypointMap

__all__ = ['LIMB_MIN_KEYPOINTS', 'Limb', 'LimbWatch', 'limb_chains', 'limb_distance', 'refit_limb']

FloatArray = npt.NDArray[np.float64]

#: Triangulated keypoints a limb needs in a frame to be judged.
LIMB_MIN_KEYPOINTS = 2
#: Solver iterations, trust radius (rad) and robust scale (m) of a limb re-fit (it starts far off).
REFIT_ITERATIONS = 60
REFIT_MAX_STEP = 0.3
REFIT_ROBUST_SCALE = 0.05


@dataclass(frozen=True)
class Limb:
    """One limb of a model.

    Attributes:
        name: its root segment's name (``upperarm_l``, ``thigh_r``, ``head``).
        segments: the limb's segment indices, root first.
        joints: its joint indices (the joints of those segments).
        rows: the keypoint map rows its joints move.
    """

    name: str
    segments: tuple[int, ...]
    joints: tuple[int, ...]
    rows: npt.NDArray[np.intp]

    def free_dofs(self, n_dof: int) -> npt.NDArray[np.bool_]:
        """shape (n_dof,): True for the limb's joint unknowns (``6 + j``)."""
        free = np.zeros(n_dof, dtype=bool)
        free[[6 + j for j in self.joints]] = True
        return free


def limb_chains(model: Model, keypoint_map: KeypointMap) -> list[Limb]:
    """The model's limbs (module docstring) with the keypoint rows of ``keypoint_map`` they move."""
    tree = model.tree
    n = len(tree.segment_names)
    children: list[list[int]] = [[] for _ in range(n)]
    for s in range(1, n):
        children[tree.parents[s]].append(s)
    segs = np.asarray(keypoint_map.segments)
    pts = np.asarray(keypoint_map.points, dtype=np.float64)
    limbs = []
    for s in range(1, n):
        if len(children[tree.parents[s]]) < 2:
            continue
        chain = [s]
        while len(children[chain[-1]]) == 1:
            chain.append(children[chain[-1]][0])
        if children[chain[-1]]:  # branches further down: not a plain chain
            continue
        joints = tuple(j for c in chain for j in tree.segment_joints[c])
        if not joints:
            continue
        on_root_joint = (segs == s) & (np.linalg.norm(pts - tree.origins[s], axis=1) < 1e-9)
        rows = np.flatnonzero(np.isin(segs, chain) & ~on_root_joint)
        if rows.size >= LIMB_MIN_KEYPOINTS:
            limbs.append(Limb(tree.segment_names[s], tuple(chain), joints, rows))
    return limbs


def limb_distance(model: Model, keypoint_map: KeypointMap, limb: Limb, pose: Pose, points: Any) -> float:
    """Median distance (m) of the limb's model points at ``pose`` to ``points`` (K, 3) of the
    keypoint set (NaN rows: not triangulated); NaN with fewer than :data:`LIMB_MIN_KEYPOINTS`."""
    target = np.asarray(points, dtype=np.float64)[keypoint_map.indices][limb.rows]
    ok = np.isfinite(target).all(axis=1)
    if np.count_nonzero(ok) < LIMB_MIN_KEYPOINTS:
        return float('nan')
    model_pts = keypoint_map.world_points(model, pose)[limb.rows]
    return float(np.median(np.linalg.norm(model_pts[ok] - target[ok], axis=1)))


class LimbWatch:
    """Counts, per limb, the frames in a row its keypoints disagree with the tracked pose.

    Args:
        model: the model.
        keypoint_map: the map of the keypoints the frames bring.
    """

    def __init__(self, model: Model, keypoint_map: KeypointMap) -> None:
        self.model = model
        self.keypoint_map = keypoint_map
        self.limbs = limb_chains(model, keypoint_map)
        self.disagreeing = np.zeros(len(self.limbs), dtype=int)
        in_limbs = np.concatenate([limb.rows for limb in self.limbs]) if self.limbs else np.zeros(0, np.intp)
        #: The body: the mapped keypoints of no limb (trunk).
        self.body = Limb('body', (), (), np.setdiff1d(np.arange(len(keypoint_map.indices)), in_limbs))
        self._previous: FloatArray | None = None

    def distances(self, pose: Pose, points: FloatArray) -> FloatArray:
        """Per limb: :func:`limb_distance` (m; NaN: too few triangulated)."""
        return np.array([limb_distance(self.model, self.keypoint_map, limb, pose, points) for limb in self.limbs])

    def update(self, pose: Pose, points: FloatArray | None, threshold_m: float, frames: int) -> list[int]:
        """Count this frame; the limbs due for a re-fit (their counts start again).

        A limb without enough triangulated keypoints keeps its count (no evidence either way), and
        so does every limb in a frame whose body keypoints disagree too.
        """
        previous, self._previous = self._previous, None if points is None else np.asarray(points, dtype=np.float64)
        if points is None or frames <= 0:
            self.disagreeing[:] = 0
            return []
        if not limb_distance(self.model, self.keypoint_map, self.body, pose, points) <= threshold_m:
            return []
        d = self.distances(pose, points)
        seen = np.isfinite(d)
        if previous is not None:
            kmap = self.keypoint_map
            jump = np.linalg.norm(self._previous[kmap.indices] - previous[kmap.indices], axis=1)
            for i, limb in enumerate(self.limbs):
                j = jump[limb.rows]
                j = j[np.isfinite(j)]
                seen[i] &= not (j.size and np.median(j) > threshold_m)
        self.disagreeing[seen] = np.where(d[seen] > threshold_m, self.disagreeing[seen] + 1, 0)
        due = [int(i) for i in np.flatnonzero(self.disagreeing >= frames)]
        self.disagreeing[due] = 0
        return due


def _limb_constraints(model: Model, limb: Limb) -> list[str]:
    """Names of the enabled constraint sets with a pair on one of the limb's segments."""
    segs = set(limb.segments)
    return [c.name for c in model.constraints if c.enabled
            and any(p.segment_a in segs or p.segment_b in segs for p in c.pairs)]


def refit_limb(model: Model, pose: Pose, limb: Limb, rows: Correspondences, points: FloatArray,
               keypoint_map: KeypointMap) -> tuple[Pose, float, float] | None:
    """The limb's joint angles fitted to the keypoint rays, the rest of ``pose`` kept.

    Args:
        model: the model.
        pose: the tracked pose.
        limb: the limb.
        rows: the frame's keypoint point-line rows (every camera's, :func:`.lines.keypoint_correspondences`).
        points: the frame's triangulated keypoints (K, 3) of the set, in the rows' labels.
        keypoint_map: the map.

    Returns:
        ``(pose, before_m, after_m)``: the re-fitted pose and the limb's median keypoint distance
        to ``points`` before and after; None when the fit does not bring it closer (or there are
        no rows of the limb).
    """
    mine = np.isin(rows.segments, limb.segments)
    if np.count_nonzero(mine) < 2:
        return None
    corr = rows.subset(mine)
    free = limb.free_dofs(model.tree.n_dof)
    joints = list(limb.joints)
    starts = [pose]
    for ref in (model.initial_pose, model.tree.zero_pose()):
        if ref is not None:
            theta = pose.theta.copy()
            theta[joints] = ref.theta[joints]
            starts.append(Pose(pose.model2world.copy(), theta))
    cfg = SolverConfig(robust_scale=REFIT_ROBUST_SCALE, max_iterations=REFIT_ITERATIONS, max_step=REFIT_MAX_STEP)
    names = _limb_constraints(model, limb)
    fits = [solve_explicit(model, p, corr, config=cfg, enabled_constraints=names, free_dofs=free) for p in starts]
    best = min(fits, key=lambda r: r.cost if np.isfinite(r.cost) else np.inf)
    before = limb_distance(model, keypoint_map, limb, pose, points)
    after = limb_distance(model, keypoint_map, limb, best.pose, points)
    if not (np.isfinite(after) and (not np.isfinite(before) or after < before)):
        return None
    return best.pose, before, after
