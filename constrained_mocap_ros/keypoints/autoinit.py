"""Automatic initialisation of the tracker from 2D keypoints (DESIGN.md sec. 7).

For one frame set:

1. *person selection*: in every camera, the detected person whose keypoint rays pass nearest
   the target (the capture volume's centre, :func:`~.triangulate.capture_centre`, or a given
   point); after a first triangulation, again nearest the triangulated body;
2. *triangulation* with outlier views rejected (:func:`~.triangulate.triangulate_keypoints`);
3. *left/right per view*: cameras are mirrored (every left keypoint swapped with its right one)
   one at a time while that raises the number of views agreeing with the triangulated points;
4. *model fit*: the mapped model points (:mod:`.mapping`) are pulled onto the triangulated points
   (point-point rows of :mod:`constrained_mocap_ros.solver`), first free, then with the model's
   constraint sets as equalities (the explicit solver), from the model's ``initial_pose`` and from
   its reference pose, each first rigidly aligned (Kabsch on the torso keypoints) to the points,
   and with the labels as triangulated and mirrored; the fit with the smallest RMS distance wins
   (a mirrored body cannot put nose, knees and feet where a human model has them);
5. *left/right against all views*: the fitted model's keypoints are projected into every camera
   and each camera's detections compared with them as given and mirrored (reported).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model
from constrained_mocap_ros.solver import PointTargets, PoseSolver, SolverConfig, solve_explicit

from .errors import KeypointError
from .mapping import KeypointMap
from .triangulate import (
    Triangulation,
    TriangulationConfig,
    capture_centre,
    select_people,
    triangulate_keypoints,
    triangulate_variants,
)

__all__ = [
    'InitConfig',
    'InitResult',
    'align_to_points',
    'check_views_left_right',
    'fit_model_to_points',
    'initial_pose_for_bag',
    'initial_pose_from_keypoints',
    'open_keypoint_source',
    'triangulate_person',
]

FloatArray = npt.NDArray[np.float64]

#: Keypoint names whose model points define the torso for the rigid pre-alignment.
TORSO_KEYPOINTS = ('left_shoulder', 'right_shoulder', 'left_hip', 'right_hip', 'neck', 'mid_hip')


@dataclass(frozen=True)
class InitConfig:
    """Options of the automatic initialisation.

    Attributes:
        triangulation: triangulation options.
        min_keypoints: triangulated keypoints a frame set needs to be used.
        robust_scale: distance (m) at which the fit's robust loss down-weights a point.
        target: the point the tracked person is near (m, world); None: the capture centre.
    """

    triangulation: TriangulationConfig = field(default_factory=TriangulationConfig)
    min_keypoints: int = 8
    robust_scale: float = 0.05
    target: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class InitResult:
    """What the initialisation found.

    Attributes:
        pose: the fitted pose.
        triangulation: the triangulated keypoints the model was fitted to.
        swapped_cameras: cameras whose detections were mirrored (left/right) relative to the fit.
        mirrored_labels: the consensus of the cameras was itself mirrored (the model's left is what
            most cameras called right).
        median_mm: median distance of the fitted model points to the triangulated points (mm).
        keypoints_used: triangulated keypoints the fit used.
        constraint_distance_mm: the largest constraint pair distance at ``pose`` (mm).
        views_left_right: camera -> median reprojection error (px) of its detections against the
            fitted model as given and mirrored.
        frame: the frame-set index the pose belongs to.
        stamp_ns: its stamp.
    """

    pose: Pose
    triangulation: Triangulation
    swapped_cameras: tuple[str, ...]
    mirrored_labels: bool
    median_mm: float
    keypoints_used: int
    constraint_distance_mm: float
    views_left_right: dict[str, tuple[float, float]]
    frame: int = 0
    stamp_ns: int = 0

    def describe(self) -> str:
        """One line for summaries and logs."""
        return (f'frame {self.frame}, {self.keypoints_used} keypoints, reprojection '
                f'{self.triangulation.mean_error_px():.1f} px, model fit median {self.median_mm:.1f} mm, '
                f'mirrored cameras {list(self.swapped_cameras)}')

    def summary(self) -> dict:
        """JSON-serialisable summary."""
        return {
            'frame': int(self.frame), 'stamp_ns': int(self.stamp_ns), 'median_mm': round(self.median_mm, 2),
            'keypoints_used': int(self.keypoints_used),
            'reprojection_px': round(self.triangulation.mean_error_px(), 2),
            'swapped_cameras': list(self.swapped_cameras), 'mirrored_labels': bool(self.mirrored_labels),
            'constraint_distance_mm': round(self.constraint_distance_mm, 3),
            'views_left_right_px': {k: [round(a, 2), round(b, 2)] for k, (a, b) in self.views_left_right.items()},
        }


def _median_error(cam, detections: FloatArray, projected: FloatArray) -> float:
    ok = np.isfinite(detections[:, :2]).all(axis=1) & np.isfinite(projected).all(axis=1) & (detections[:, 2] > 0)
    if not ok.any():
        return float('nan')
    return float(np.median(np.linalg.norm(detections[ok, :2] - projected[ok], axis=1)))


def _score(tri: Triangulation) -> tuple[int, float]:
    """Consensus of a triangulation: inlier views in total, then the smaller mean error."""
    err = tri.mean_error_px()
    return int(tri.inliers.sum()), -(err if np.isfinite(err) else np.inf)


def _resolve_swaps(cameras: Sequence, det: FloatArray, perm: npt.NDArray[np.intp], tri: Triangulation,
                   config: TriangulationConfig) -> tuple[FloatArray, Triangulation, list[str]]:
    """Mirror cameras one at a time while that raises the triangulation's consensus (greedy).

    A camera that reports the person left/right mirrored disagrees with the others on every paired
    keypoint; mirroring it back turns those views into inliers. Mirroring every camera gives the
    same consensus as mirroring none: that ambiguity is left to the model fit.

    Returns:
        The detections, their triangulation and the names of the mirrored cameras.
    """
    n_views = len(cameras)
    swapped = np.zeros(n_views, dtype=bool)
    best = _score(tri)
    for _ in range(n_views):
        improved = False
        v = 0
        while v < n_views:
            # The trials of cameras v.. from the current detections, triangulated in one call; after
            # an accepted mirror the later ones are made again from the new detections (the same
            # camera-by-camera greedy as one triangulation per trial).
            trials = []
            for u in range(v, n_views):
                trial = det.copy()
                trial[u] = det[u, perm]
                trials.append(trial)
            for u, trial, trial_tri in zip(range(v, n_views), trials, triangulate_variants(cameras, trials, config)):
                v = u + 1
                score = _score(trial_tri)
                if score[0] > best[0]:
                    det, tri, best = trial, trial_tri, score
                    swapped[u] = ~swapped[u]
                    improved = True
                    break
        if not improved:
            break
    return det, tri, [c.name for c, s in zip(cameras, swapped) if s]


def check_views_left_right(model: Model, pose: Pose, cameras: Sequence, detections: FloatArray,
                           keypoint_map: KeypointMap) -> dict[str, tuple[float, float]]:
    """Per camera: median reprojection error (px) of its detections (V, K, 3) against the model's
    keypoints at ``pose``, as given and left/right mirrored."""
    kset = keypoint_map.keypoint_set
    points = np.full((len(kset), 3), np.nan)
    points[keypoint_map.indices] = keypoint_map.world_points(model, pose)
    perm = kset.swap_permutation()
    out = {}
    for v, cam in enumerate(cameras):
        proj = np.full((len(kset), 2), np.nan)
        proj[keypoint_map.indices] = cam.project(points[keypoint_map.indices])
        out[cam.name] = (_median_error(cam, detections[v], proj), _median_error(cam, detections[v, perm], proj))
    return out


def _kabsch(source: FloatArray, target: FloatArray) -> FloatArray:
    """The rigid motion (4, 4) taking ``source`` (N, 3) onto ``target`` (N, 3) best (least squares)."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - cs).T @ (target - ct))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = ct - rot @ cs
    return out


#: Start angles (rad) tried for joints without limits (a crank): keypoints may not observe them.
FREE_JOINT_STARTS = (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi)
#: Solver iterations of each fit, and its trust radius (rad / m): a fit starts far from the answer.
FIT_ITERATIONS = 60
FIT_MAX_STEP = 0.3
#: Distances above this (m) count as this much when fits are compared (a few bad points must
#: not decide between fits).
FIT_DISTANCE_CAP = 0.1


def _targets(keypoint_map: KeypointMap, points: FloatArray) -> tuple[PointTargets, npt.NDArray[np.bool_], FloatArray]:
    world = points[keypoint_map.indices]
    ok = np.isfinite(world).all(axis=1)
    if np.count_nonzero(ok) < 3:
        msg = f'model fit: {int(np.count_nonzero(ok))} keypoints with a 3D point, need at least 3'
        raise KeypointError(msg)
    return PointTargets(keypoint_map.segments[ok], keypoint_map.points[ok], world[ok]), ok, world


def _fit_distances(model: Model, pose: Pose, keypoint_map: KeypointMap, points: FloatArray) -> FloatArray:
    """Distances (m) of the mapped model points at ``pose`` to the finite ``points`` (K, 3)."""
    world = points[keypoint_map.indices]
    ok = np.isfinite(world).all(axis=1)
    return np.linalg.norm(keypoint_map.world_points(model, pose)[ok] - world[ok], axis=1)


def _fit_score(model: Model, pose: Pose, keypoint_map: KeypointMap, points: FloatArray) -> float:
    d = np.minimum(_fit_distances(model, pose, keypoint_map, points), FIT_DISTANCE_CAP)
    return float(np.sqrt(np.mean(d**2)))


def align_to_points(model: Model, start: Pose, keypoint_map: KeypointMap, points: FloatArray) -> Pose:
    """``start`` moved rigidly so that its torso keypoints (all, if fewer than 3) best match ``points`` (K, 3)."""
    _, ok, world = _targets(keypoint_map, points)
    torso = ok & np.isin(np.array(keypoint_map.names), TORSO_KEYPOINTS)
    use = torso if np.count_nonzero(torso) >= 3 else ok
    align = _kabsch(keypoint_map.world_points(model, start)[use], world[use])
    return Pose(align @ start.model2world, start.theta.copy())


def fit_model_to_points(model: Model, start: Pose, keypoint_map: KeypointMap, points: FloatArray, *,
                        robust_scale: float = 0.05, constraints: bool = True) -> tuple[Pose, float]:
    """Fit ``model`` to world points of the map's keypoints, shape (K, 3) in set order (NaN: none).

    The start is first aligned rigidly (:func:`align_to_points`), then fitted without the
    constraints; with ``constraints``, the model's constraint sets are then enforced as equalities
    (explicit solver) from that fit and from the aligned start with every joint without limits at
    each of :data:`FREE_JOINT_STARTS` (closed chains such as a crank driven by both feet have
    several minima when the keypoints leave joints unobserved, e.g. ankles without foot keypoints).

    Returns:
        The pose with the smallest capped RMS distance and that distance (m).
    """
    targets, _, _ = _targets(keypoint_map, points)
    aligned = align_to_points(model, start, keypoint_map, points)
    free = SolverConfig(use_constraints=False, robust_scale=robust_scale, max_iterations=FIT_ITERATIONS, max_step=FIT_MAX_STEP)
    fitted = PoseSolver(model, config=free).solve(aligned, targets=targets).pose
    candidates = [fitted]
    if constraints and model.constraints:
        tree = model.tree
        unlimited = ~(np.isfinite(tree.lower) & np.isfinite(tree.upper))
        turns = FREE_JOINT_STARTS if unlimited.any() else (0.0,)
        starts = [fitted] + [Pose(aligned.model2world, aligned.theta + np.where(unlimited, a, 0.0)) for a in turns]
        hard = SolverConfig(robust_scale=robust_scale, max_iterations=FIT_ITERATIONS, max_step=FIT_MAX_STEP)
        candidates = [solve_explicit(model, p, targets=targets, config=hard).pose for p in starts]
    scores = [_fit_score(model, p, keypoint_map, points) for p in candidates]
    best = int(np.argmin(scores))
    return candidates[best], scores[best]


def triangulate_person(cameras: Sequence, people: Mapping[str, FloatArray], perm: npt.NDArray[np.intp],
                       config: InitConfig | None = None,
                       labels: Callable[[FloatArray], npt.NDArray[np.bool_] | None] | None = None,
                       ) -> tuple[FloatArray, Triangulation, list[str]]:
    """Steps 1-3 above: the wanted person's detections per camera, triangulated, mirrors repaired.

    Args:
        cameras: the V cameras.
        people: camera name -> detections (P, K, 3).
        perm: the keypoint set's left/right swap permutation (K,).
        config: options (target, triangulation).
        labels: given the chosen detections (V, K, 3), which cameras to mirror (shape (V,) bool), or
            None to leave it to the cameras' consensus (the greedy search of ``_resolve_swaps``, which
            triangulates every trial); None: always the consensus. The keypoint feed decides from
            the tracked model while it tracks (:class:`~.feed.KeypointFeed`).

    Returns:
        The chosen detections (V, K, 3) after the repairs, their triangulation and the mirrored cameras.
    """
    cfg = config or InitConfig()
    n_kp = perm.shape[0]
    target = np.asarray(cfg.target, dtype=np.float64) if cfg.target is not None else capture_centre(cameras)
    det = select_people(cameras, people, target, n_kp)
    tri = triangulate_keypoints(cameras, det, cfg.triangulation)
    if np.count_nonzero(tri.valid) >= 3:
        near = select_people(cameras, people, np.median(tri.points[tri.valid], axis=0), n_kp)
        if not np.array_equal(near, det, equal_nan=True):  # one person in view: the same people again
            det, tri = near, triangulate_keypoints(cameras, near, cfg.triangulation)
    swapped: list[str] = []
    if np.count_nonzero(tri.valid) >= 3:
        flags = labels(det) if labels is not None else None
        if flags is None:
            det, tri, swapped = _resolve_swaps(cameras, det, perm, tri, cfg.triangulation)
        elif flags.any():
            det = det.copy()
            det[flags] = det[flags][:, perm]
            tri = triangulate_keypoints(cameras, det, cfg.triangulation)
            swapped = [c.name for c, f in zip(cameras, flags) if f]
    return det, tri, swapped


def initial_pose_from_keypoints(
    model: Model,
    cameras: Sequence,
    people: Mapping[str, FloatArray],
    keypoint_map: KeypointMap,
    config: InitConfig | None = None,
    *,
    frame: int = 0,
    stamp_ns: int = 0,
) -> InitResult:
    """Initialise ``model`` from one frame set's detections.

    Args:
        model: the model.
        cameras: the rig's cameras.
        people: camera name -> detections (P, K, 3) of the keypoint map's set.
        keypoint_map: the model's map of that set.
        config: options.
        frame: frame-set index (reported).
        stamp_ns: its stamp (reported).

    Raises:
        KeypointError: fewer than ``min_keypoints`` keypoints could be triangulated.
    """
    cfg = config or InitConfig()
    kset = keypoint_map.keypoint_set
    cameras = list(cameras)
    perm = kset.swap_permutation()
    det, tri, swapped = triangulate_person(cameras, people, perm, cfg)
    n_valid = int(np.count_nonzero(tri.valid[keypoint_map.indices]))
    if n_valid < cfg.min_keypoints:
        msg = (f'keypoint initialisation, frame {frame}: {n_valid} mapped keypoints triangulated from '
               f'{len(cameras)} cameras, need {cfg.min_keypoints}')
        raise KeypointError(msg)
    # Labels as triangulated or mirrored, from the initial and the reference pose: the free fits
    # decide (a mirrored body cannot put nose, knees and toes where the model has them); the
    # winner gets the constrained fit.
    free = PoseSolver(model, config=SolverConfig(use_constraints=False, robust_scale=cfg.robust_scale,
                                                 max_iterations=FIT_ITERATIONS, max_step=FIT_MAX_STEP))
    trials = []
    for mirrored in (False, True):
        points = tri.points[perm] if mirrored else tri.points
        targets, _, _ = _targets(keypoint_map, points)
        for start in (p for p in (model.initial_pose, model.tree.zero_pose()) if p is not None):
            fitted = free.solve(align_to_points(model, start, keypoint_map, points), targets=targets).pose
            trials.append((_fit_score(model, fitted, keypoint_map, points), mirrored, start))
    _, mirrored, start = min(trials, key=lambda t: t[0])
    points = tri.points[perm] if mirrored else tri.points
    pose, _ = fit_model_to_points(model, start, keypoint_map, points, robust_scale=cfg.robust_scale)
    median_mm = float(np.median(_fit_distances(model, pose, keypoint_map, points))) * 1e3
    worst = max((float(d.max()) for d in model.constraint_distances(pose).values() if d.size), default=0.0)
    if mirrored:
        # Final labels are the mirror of the triangulated ones: the cameras that were not mirrored
        # to reach the consensus are the ones that reported the person mirrored.
        det = det[:, perm]
        swapped = [c.name for c in cameras if c.name not in swapped]
    views = check_views_left_right(model, pose, cameras, det, keypoint_map)
    return InitResult(pose, tri, tuple(swapped), bool(mirrored), median_mm, n_valid, worst * 1e3, views, frame, stamp_ns)


def open_keypoint_source(spec: str, model: Model, cameras: Sequence, *, bag_path: str | None = None,
                         keypoint_map_path: str | None = None, keypoint_set: str = 'halpe26',
                         simulated: object = None):
    """The keypoint source ``spec`` names, with the model's map of its set.

    Args:
        spec: ``simulated`` (the bag's ground truth through :class:`~.simulated.SimulatedDetector`),
            a detector name (:data:`~.detector.DETECTORS`, run on the images) or a folder of
            OpenPose JSON files (:class:`~.openpose.KeypointDirectory`).
        model: the model.
        cameras: the rig's cameras.
        bag_path: the bag (for ``simulated``: its ground truth).
        keypoint_map_path: a separate keypoint map file (default: the model file's section).
        keypoint_set: the set of the simulated detector.
        simulated: a :class:`~.simulated.SimulatedConfig` (default rates) for ``simulated``.

    Returns:
        ``(source, keypoint map)``.

    Raises:
        KeypointError: unknown spec, a bag without ground truth for ``simulated``, or a bad folder.
    """
    from pathlib import Path

    from .detector import DETECTORS, make_detector
    from .mapping import load_keypoint_map
    from .openpose import KeypointDirectory
    from .simulated import SimulatedDetector
    from .source import DetectorSource

    names = [c.name for c in cameras]
    if spec == 'simulated':
        from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC
        from constrained_mocap_ros.eval.errors import EvalError
        from constrained_mocap_ros.eval.poses import read_pose_track

        if bag_path is None:
            raise KeypointError('--keypoints simulated needs a bag with ground truth')
        try:
            truth = read_pose_track(bag_path, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC,
                                    tf_topic=GROUND_TRUTH_TF_TOPIC)
        except EvalError as err:
            raise KeypointError(f'--keypoints simulated: {err}') from err
        kmap = load_keypoint_map(model, keypoint_set, path=keypoint_map_path)
        return SimulatedDetector(model, cameras, truth, kmap, simulated), kmap
    if spec in DETECTORS:
        source = DetectorSource(lambda: make_detector(spec))
    elif Path(spec).is_dir():
        source = KeypointDirectory(spec, names)
    else:
        msg = f'--keypoints {spec!r}: not "simulated", a detector ({", ".join(DETECTORS)}) or a folder of OpenPose JSON files'
        raise KeypointError(msg)
    return source, load_keypoint_map(model, source.keypoint_set.name, path=keypoint_map_path)


def initial_pose_for_bag(bag_path: str, model: Model, rig, keypoints: str, *, slop_ns: int = 0,
                         keypoint_map_path: str | None = None, config: InitConfig | None = None,
                         max_frames: int = 10, simulated: object = None) -> InitResult:
    """Initialise from the first of the bag's first ``max_frames`` frame sets that has enough keypoints.

    Args:
        bag_path: the bag.
        model: the model.
        rig: its rig.
        keypoints: the source (:func:`open_keypoint_source`).
        slop_ns: frame-set grouping slop (ns), as the tracker's.
        keypoint_map_path: a separate keypoint map file.
        config: options.
        max_frames: frame sets tried.
        simulated: options of the simulated detector.

    Raises:
        KeypointError: no frame set among them could be used (the last reason is given).
    """
    from constrained_mocap_ros.bag import BagReader

    cameras = list(rig)
    source, kmap = open_keypoint_source(keypoints, model, cameras, bag_path=bag_path,
                                        keypoint_map_path=keypoint_map_path, simulated=simulated)
    last = None
    with BagReader(bag_path) as bag:
        for k, fs in enumerate(bag.iter_frame_sets(rig.names, complete_only=False, slop_ns=slop_ns)):
            if k >= max_frames:
                break
            people = {c.name: source.people(c.name, k, fs.stamp_ns,
                                            fs.messages.get(c.name))
                      for c in cameras}
            try:
                return initial_pose_from_keypoints(model, cameras, people, kmap, config, frame=k, stamp_ns=fs.stamp_ns)
            except KeypointError as err:
                last = err
    msg = f'{bag_path}: no usable keypoints in the first {max_frames} frame sets ({last or "no frame sets"})'
    raise KeypointError(msg)
