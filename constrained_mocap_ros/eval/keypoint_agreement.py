"""Keypoint agreement: how well a tracking result on real footage agrees with 2D keypoint detections.

Real footage has no ground truth. What it does have is a 2D keypoint detector (BlazePose-33, or
OpenPose-format JSON a user already has) in every camera. Two checks follow from that:

* **3D agreement** (:func:`agreement_3d`): the model's joint centres (the model YAML's
  ``keypoints:`` entries without an offset: shoulders, elbows, wrists, hips, knees, ankles) at the
  tracked pose against the multi-view triangulation of the detections (all cameras, outlier views
  rejected, :func:`~constrained_mocap_ros.keypoints.autoinit.triangulate_person`). Per joint: the
  mean, median and 95th percentile distance (mm) and the fraction of frames within ``within_m``;
  over all joints: the mean. A frame where a joint could not be triangulated does not count for that
  joint (its ``frames`` says how many did) and a frame without a tracked pose counts as missing.
* **Held-out camera** (:func:`holdout_px`): a result tracked without one camera, its model
  keypoints projected into that camera and compared with that camera's own detections (px):
  per joint the median and 95th percentile, over all joints the median. The held-out camera's
  detections carry the left/right labels of the all-camera consensus (a camera that reported the
  person mirrored is swapped back, as for the triangulation); frames where the mirrored detections
  still fit clearly better are counted (``mirrored_frames``), not repaired.

The arrays in, the numbers out; :func:`evaluate_keypoint_agreement` reads them from bags and a
keypoint source (``constrained-mocap eval RESULT --keypoints SRC --bag BAG``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.keypoints.triangulate import TriangulationConfig

from .errors import EvalError

__all__ = [
    'AGREEMENT_WITHIN_M',
    'KeypointTrack',
    'REFERENCE_TRIANGULATIONS',
    'agreement_3d',
    'evaluate_keypoint_agreement',
    'fast_frames',
    'holdout_px',
    'joint_centre_rows',
    'keypoint_track',
]

FloatArray = npt.NDArray[np.float64]

#: ``eval --reference``: the triangulation of the detections the model is compared with.
REFERENCE_TRIANGULATIONS = {'leave-one-out': TriangulationConfig(),
                            'pairs': TriangulationConfig(leave_one_out=False, inlier_m=0.0)}
#: A joint agrees with the triangulation in a frame when it is within this distance (m).
AGREEMENT_WITHIN_M = 0.1
#: Held-out camera: a frame counts as mirrored when the left/right swapped detections' median error
#: is below this fraction of the detections' as labelled.
MIRRORED_RATIO = 0.5


def joint_centre_rows(keypoint_map: Any, model: Any) -> npt.NDArray[np.intp]:
    """Rows of ``keypoint_map`` whose model point is its segment's joint centre (no offset)."""
    origins = np.asarray(model.tree.origins)[keypoint_map.segments]
    return np.flatnonzero(np.linalg.norm(np.asarray(keypoint_map.points) - origins, axis=1) < 1e-9)


def _check(names: Sequence[str], *arrays: FloatArray) -> None:
    shapes = {a.shape[:2] for a in arrays}
    if len(shapes) != 1 or next(iter(shapes))[1] != len(names):
        msg = f'keypoint agreement: arrays of shape (F, {len(names)}, ...) expected, got {[a.shape for a in arrays]}'
        raise EvalError(msg)


def agreement_3d(model_points: npt.ArrayLike, reference: npt.ArrayLike, names: Sequence[str], *,
                 within_m: float = AGREEMENT_WITHIN_M) -> dict[str, Any]:
    """Per-joint and overall distance of model joint centres to reference points.

    Args:
        model_points: shape (F, J, 3), the model's points per frame (m); NaN rows: no tracked pose.
        reference: shape (F, J, 3), the triangulated points (m); NaN where not triangulated.
        names: the J joint names.
        within_m: the agreement radius (m).

    Returns:
        ``{'joints': {name: {frames, missing, mean_mm, median_mm, p95_mm, max_mm, within}}, 'mean_mm',
        'median_mm', 'worst_within', 'within_m', 'frames'}``. ``frames`` of a joint: frames where it
        was triangulated; ``missing``: of those, frames without a model point (they count as not
        within); ``within``: fraction of its frames within ``within_m``; ``mean_mm`` over the
        joints: mean of all counted distances.
    """
    model_points = np.asarray(model_points, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    _check(names, model_points, reference)
    if model_points.shape != reference.shape or model_points.shape[2:] != (3,):
        msg = f'keypoint agreement: model points {model_points.shape} and reference {reference.shape} differ'
        raise EvalError(msg)
    dist = np.linalg.norm(model_points - reference, axis=2)  # (F, J), NaN where either is missing
    has_ref = np.isfinite(reference).all(axis=2)
    joints: dict[str, Any] = {}
    counted = []
    for j, name in enumerate(names):
        d = dist[has_ref[:, j], j]
        ok = d[np.isfinite(d)]
        n = int(d.size)
        joints[name] = {
            'frames': n,
            'missing': int(n - ok.size),
            'mean_mm': float(np.mean(ok) * 1e3) if ok.size else float('nan'),
            'median_mm': float(np.median(ok) * 1e3) if ok.size else float('nan'),
            'p95_mm': float(np.percentile(ok, 95) * 1e3) if ok.size else float('nan'),
            'max_mm': float(np.max(ok) * 1e3) if ok.size else float('nan'),
            'within': float(np.count_nonzero(ok <= within_m) / n) if n else float('nan'),
        }
        counted.append(ok)
    every = np.concatenate(counted) if counted else np.zeros(0)
    withins = [v['within'] for v in joints.values() if np.isfinite(v['within'])]
    return {
        'joints': joints,
        'mean_mm': float(np.mean(every) * 1e3) if every.size else float('nan'),
        'median_mm': float(np.median(every) * 1e3) if every.size else float('nan'),
        'worst_within': float(min(withins)) if withins else float('nan'),
        'within_m': float(within_m),
        'frames': int(model_points.shape[0]),
    }


def holdout_px(projected: npt.ArrayLike, detections: npt.ArrayLike, names: Sequence[str], *,
               swap: npt.ArrayLike | None = None, min_confidence: float = 0.2) -> dict[str, Any]:
    """Per-joint pixel distance of projected model keypoints to one camera's detections.

    Args:
        projected: shape (F, J, 2), the model's keypoints projected into the camera (px); NaN: none.
        detections: shape (F, J, 3), ``(u, v, confidence)`` of the camera's detections; NaN u, v or
            confidence below ``min_confidence``: not detected.
        names: the J joint names.
        swap: shape (J,), the row of each joint's left/right twin (to count mirrored frames).
        min_confidence: detections below this do not count.

    Returns:
        ``{'joints': {name: {frames, median_px, p95_px, mean_px}}, 'median_px', 'p95_px', 'frames',
        'mirrored_frames'}``.
    """
    projected = np.asarray(projected, dtype=np.float64)
    det = np.asarray(detections, dtype=np.float64)
    _check(names, projected, det)
    seen = np.isfinite(det[..., :2]).all(axis=2) & (np.nan_to_num(det[..., 2]) >= min_confidence)
    err = np.where(seen, np.linalg.norm(projected - det[..., :2], axis=2), np.nan)
    joints = {}
    for j, name in enumerate(names):
        e = err[:, j][np.isfinite(err[:, j])]
        joints[name] = {'frames': int(e.size),
                        'median_px': float(np.median(e)) if e.size else float('nan'),
                        'p95_px': float(np.percentile(e, 95)) if e.size else float('nan'),
                        'mean_px': float(np.mean(e)) if e.size else float('nan')}
    every = err[np.isfinite(err)]
    mirrored = 0
    if swap is not None:
        swap = np.asarray(swap, dtype=np.intp)
        err_m = np.where(seen[:, swap], np.linalg.norm(projected - det[:, swap, :2], axis=2), np.nan)
        for f in range(err.shape[0]):
            a, b = err[f][np.isfinite(err[f])], err_m[f][np.isfinite(err_m[f])]
            if a.size and b.size and np.median(b) < MIRRORED_RATIO * np.median(a):
                mirrored += 1
    return {'joints': joints,
            'median_px': float(np.median(every)) if every.size else float('nan'),
            'p95_px': float(np.percentile(every, 95)) if every.size else float('nan'),
            'frames': int(projected.shape[0]), 'mirrored_frames': mirrored}


def fast_frames(points: npt.ArrayLike, times_s: npt.ArrayLike, count: int = 3, *, spacing: int = 5) -> list[int]:
    """The frames where the fastest of ``points`` (F, J, 3) moves fastest, at least ``spacing`` apart.

    A frame's speed is the largest joint speed (m/s) of the central difference around it; frames
    with a missing neighbour have none. Returns up to ``count`` frame indices, fastest first.
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64)
    if p.shape[0] < 3:
        return []
    speed = np.full(p.shape[0], np.nan)
    dt = t[2:] - t[:-2]
    v = np.linalg.norm(p[2:] - p[:-2], axis=2) / np.where(dt > 0, dt, np.nan)[:, None]
    with np.errstate(all='ignore'):
        speed[1:-1] = np.where(np.isfinite(v).any(axis=1), np.nanmax(np.where(np.isfinite(v), v, -np.inf), axis=1), np.nan)
    order = [int(i) for i in np.argsort(-np.nan_to_num(speed, nan=-1.0)) if np.isfinite(speed[i])]
    picked: list[int] = []
    for i in order:
        if all(abs(i - k) >= spacing for k in picked):
            picked.append(i)
        if len(picked) == count:
            break
    return picked


@dataclass(frozen=True)
class KeypointTrack:
    """Per frame set of a tracked bag: the model's mapped points and the keypoint evidence.

    Attributes:
        names: the J evaluated keypoints (joint centres).
        stamps: shape (F,), the frame sets' stamps (ns).
        model_points: shape (F, J, 3), the result's model points (m); NaN without a tracked pose.
        reference: shape (F, J, 3), the triangulated detections (m), NaN where not triangulated.
        detections: shape (F, V, J, 3), every camera's chosen detections (px of the keypoint rig).
        cameras: the V camera names of ``detections``.
        swap: shape (J,), each joint's left/right twin row.
        inlier_views: shape (F, J), views the triangulation used.
        mirrored_frames: frames whose triangulated labels fit the model clearly better mirrored.
    """

    names: tuple[str, ...]
    stamps: npt.NDArray[np.int64]
    model_points: FloatArray
    reference: FloatArray
    detections: FloatArray
    cameras: tuple[str, ...]
    swap: npt.NDArray[np.intp]
    inlier_views: npt.NDArray[np.intp]
    mirrored_frames: int


def keypoint_track(model: Any, poses: dict[int, Any], frames: Sequence[tuple[int, int, dict[str, Any]]],
                   cameras: Sequence[Any], keypoint_map: Any, *, config: Any = None) -> KeypointTrack:
    """Gather :class:`KeypointTrack` from tracked poses and per-frame-set detections.

    Args:
        model: the model.
        poses: stamp (ns) -> tracked pose.
        frames: ``(index, stamp_ns, people)`` per frame set; ``people``: camera name -> (P, K, 3).
        cameras: the cameras of the detections' pixels (all of them triangulate the reference).
        keypoint_map: the model's map of the detections' set.
        config: :class:`~constrained_mocap_ros.keypoints.autoinit.InitConfig` (person selection,
            triangulation).
    """
    from constrained_mocap_ros.keypoints.autoinit import InitConfig, triangulate_person

    cfg = config or InitConfig()
    rows = joint_centre_rows(keypoint_map, model)
    if rows.size == 0:
        msg = f'{keypoint_map.source}: no keypoint is mapped to a joint centre (an entry without offset)'
        raise EvalError(msg)
    kidx = keypoint_map.indices[rows]
    names = tuple(keypoint_map.names[r] for r in rows)
    perm = keypoint_map.keypoint_set.swap_permutation()
    twin = {int(k): j for j, k in enumerate(kidx)}
    swap = np.array([twin.get(int(perm[k]), j) for j, k in enumerate(kidx)], dtype=np.intp)
    stamps, model_pts, ref, dets, views = [], [], [], [], []
    mirrored = 0
    for _, stamp, people in frames:
        # Only the evaluated joints are triangulated (person selection and left/right repair on
        # them too: every one has its twin), a third of a 33-keypoint set's work.
        joints_only = {c: np.asarray(p, dtype=np.float64).reshape(-1, perm.shape[0], 3)[:, kidx] for c, p in people.items()}
        det, tri, _ = triangulate_person(cameras, joints_only, swap, cfg)
        pose = poses.get(stamp)
        pts = (keypoint_map.world_points(model, pose)[rows] if pose is not None
               else np.full((rows.size, 3), np.nan))
        r = tri.points
        ok = np.isfinite(r).all(axis=1) & np.isfinite(pts).all(axis=1)
        if np.count_nonzero(ok) >= 3:
            direct = np.median(np.linalg.norm(r[ok] - pts[ok], axis=1))
            rm = r[swap]
            okm = np.isfinite(rm).all(axis=1) & np.isfinite(pts).all(axis=1)
            if np.count_nonzero(okm) >= 3 and np.median(np.linalg.norm(rm[okm] - pts[okm], axis=1)) < MIRRORED_RATIO * direct:
                mirrored += 1
        stamps.append(stamp)
        model_pts.append(pts)
        ref.append(r)
        dets.append(det)
        views.append(tri.inliers.sum(axis=1))
    if not stamps:
        raise EvalError('keypoint agreement: no frame sets')
    return KeypointTrack(names, np.array(stamps, dtype=np.int64), np.array(model_pts), np.array(ref), np.array(dets),
                         tuple(c.name for c in cameras), swap, np.array(views, dtype=np.intp), mirrored)


def evaluate_keypoint_agreement(
    result: str | Path, bag: str | Path, keypoints: str, *, model: Any = None, keypoint_rig: Any = None,
    holdout: Sequence[str] = (), slop_ns: int = 0, within_m: float = AGREEMENT_WITHIN_M,
    keypoint_map_path: str | None = None, max_frames: int = 0, reference: str = 'leave-one-out',
) -> tuple[dict[str, Any], KeypointTrack]:
    """Keypoint agreement of a result bag (see the module docstring).

    Args:
        result: the result bag of ``track``.
        bag: the tracked input bag (its frame sets and, for a detector source, its images).
        keypoints: keypoint source: a detector name (run on the bag's images) or a folder of
            OpenPose JSON files (frame k = the bag's k-th frame set).
        model: the model (default: the one stored in the result bag).
        keypoint_rig: the rig whose pixels the keypoints are in (default: the bag's rig), e.g. the
            full-size calibration when the JSON comes from the full-size videos.
        holdout: cameras the result was tracked without: the model is projected into each.
        slop_ns: frame-set grouping slop, as the tracking run's (ns).
        within_m: agreement radius (m).
        keypoint_map_path: a separate keypoint map file.
        max_frames: evaluate the first this many frame sets only (0: all), e.g. a run of
            ``track --max-frames``.
        reference: a key of :data:`REFERENCE_TRIANGULATIONS`: ``leave-one-out`` (the default
            triangulation) or ``pairs`` (the reference before 2026-12-23, to compare with older numbers).

    Returns:
        ``(numbers, track)``: the JSON-ready numbers and the per-frame arrays.

    Raises:
        EvalError: unreadable bags, no pose, a held-out camera not in the rig.
    """
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.bag.topics import JOINT_STATES_TOPIC, TF_TOPIC
    from constrained_mocap_ros.keypoints.autoinit import open_keypoint_source
    from constrained_mocap_ros.keypoints.errors import KeypointError
    from constrained_mocap_ros.keypoints.source import keypoint_cameras
    from constrained_mocap_ros.pipeline import resolve_tracking_inputs

    from .poses import read_pose_track

    if reference not in REFERENCE_TRIANGULATIONS:
        msg = f'reference {reference!r}: expected one of {sorted(REFERENCE_TRIANGULATIONS)}'
        raise EvalError(msg)
    inputs = resolve_tracking_inputs(model=model, bag=str(result), truth_init=False)
    model = inputs.model
    bag_rig = resolve_tracking_inputs(model=model, bag=str(bag), truth_init=False).rig
    unknown = [c for c in holdout if c not in bag_rig.names]
    if unknown:
        msg = f'--holdout {unknown}: not cameras of the bag ({bag_rig.names})'
        raise EvalError(msg)
    try:
        cameras = keypoint_cameras(list(bag_rig), keypoint_rig)
        source, kmap = open_keypoint_source(keypoints, model, cameras, bag_path=str(bag),
                                            keypoint_map_path=keypoint_map_path)
    except KeypointError as err:
        raise EvalError(f'--keypoints: {err}') from err
    poses = read_pose_track(result, model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
    if not poses:
        raise EvalError(f'{result}: no tracked pose')
    frames = []
    with BagReader(bag) as reader:
        for k, fs in enumerate(reader.iter_frame_sets(bag_rig.names, complete_only=False, slop_ns=slop_ns)):
            if max_frames and k >= max_frames:
                break
            images = dict(fs.messages)
            people = {c.name: source.people(c.name, k, fs.stamp_ns, images.get(c.name)) for c in cameras}
            frames.append((k, fs.stamp_ns, people))
    from constrained_mocap_ros.keypoints.autoinit import InitConfig

    track = keypoint_track(model, poses, frames, cameras, kmap,
                           config=InitConfig(triangulation=REFERENCE_TRIANGULATIONS[reference]))
    numbers: dict[str, Any] = {
        'result': str(result), 'bag': str(bag), 'keypoints': keypoints, 'cameras': list(track.cameras),
        'reference': reference,
        'image_sizes': {c.name: [int(c.width), int(c.height)] for c in cameras},
        'frames_with_pose': int(np.isfinite(track.model_points).all(axis=2).any(axis=1).sum()),
        'mirrored_frames': track.mirrored_frames,
        'agreement': agreement_3d(track.model_points, track.reference, track.names, within_m=within_m),
    }
    if holdout:
        numbers['holdout'] = {}
        names = list(track.cameras)
        for cam_name in holdout:
            v = names.index(cam_name)
            cam = cameras[v]
            pts = track.model_points.reshape(-1, 3)
            proj = np.full((pts.shape[0], 2), np.nan)
            ok = np.isfinite(pts).all(axis=1)
            if ok.any():
                proj[ok] = cam.project(pts[ok])
            numbers['holdout'][cam_name] = holdout_px(proj.reshape(*track.model_points.shape[:2], 2),
                                                      track.detections[:, v], track.names, swap=track.swap)
    return numbers, track
