"""Keypoint rows of every tracked frame set: detections -> the tracked person -> point-line rows.

Per frame set the source's detections are triangulated as for the initialisation
(:func:`~.autoinit.triangulate_person`: the person nearest the capture centre, cameras that report
the person mirrored repaired: while the tracker tracks (its last frame not lost), by the tracked
model, each camera's detections read as given or mirrored, whichever fits the model's keypoints
clearly better (:data:`MODEL_LABEL_RATIO`); otherwise, or when a camera is not clear, by the
cameras' consensus, whose search triangulates one trial per camera and round: on the real
Pose2Sim clip the rows took ~3x as long with it every frame), and the labels of the triangulated
body are compared with the tracked model's keypoints at the current pose as given and mirrored (the whole body; a
tracker that holds the legs swapped is corrected, and one far off, e.g. a wrong start, still gets
the cameras' consensus). The chosen detections become point-line rows
(:func:`~.lines.keypoint_correspondences`), given to :meth:`region.Tracker.process`.

Re-initialisation (:meth:`KeypointFeed.after`): when ``reinit_frames`` frames in a row are lost
and their keypoints disagree with the estimate (median point-line distance above ``reset_m``),
the whole body is fitted to the keypoints again (:func:`~.autoinit.initial_pose_from_keypoints`)
and the tracker restarts from that pose (counted as ``reinitialisations``). Otherwise a limb
whose keypoints disagree with the tracked pose ``keypoint_limb_reinit_frames`` frames in a row
(``keypoint_limb_reinit_m``, the tracker's config) gets its joint angles re-fitted to the frame's
keypoint rays, the rest of the body kept (:mod:`.limbs`; counted as ``limb_reinitialisations``).
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model
from constrained_mocap_ros.solver import Correspondences

from .autoinit import (InitConfig, check_views_left_right, initial_pose_from_keypoints, open_keypoint_source,
                       triangulate_person)
from .errors import KeypointError
from .limbs import LimbWatch, refit_limb
from .lines import keypoint_correspondences
from .mapping import KeypointMap

__all__ = ['MODEL_LABEL_RATIO', 'KeypointFeed', 'open_keypoint_feed']

#: While the tracker tracks, a camera's left/right labels follow the tracked model when one reading
#: of its detections (as given, mirrored) fits the model's keypoints with at most this fraction of
#: the other's median reprojection error; a frame with a camera between the two goes to the
#: cameras' consensus (module docstring).
MODEL_LABEL_RATIO = 0.5


class KeypointFeed:
    """Keypoint rows per frame set from one source.

    Args:
        source: a keypoint source (:mod:`.source`).
        keypoint_map: the model's map of the source's set.
        model: the model.
        cameras: the rig's cameras.
        min_confidence: detections below this are not used.
        config: person selection and triangulation options.
        reset_m: keypoints disagree with an estimate when their median point-line distance is above this (m).
        reinit_frames: lost frames in a row with disagreeing keypoints before the body is re-initialised.
    """

    def __init__(self, source: Any, keypoint_map: KeypointMap, model: Model, cameras: Sequence, *,
                 min_confidence: float = 0.2, config: InitConfig | None = None, reset_m: float = 0.05,
                 reinit_frames: int = 2) -> None:
        self.source = source
        self.keypoint_map = keypoint_map
        self.model = model
        self.cameras = list(cameras)
        self.min_confidence = min_confidence
        self.config = config or InitConfig()
        self.reset_m = reset_m
        self.reinit_frames = reinit_frames
        self._perm = keypoint_map.keypoint_set.swap_permutation()
        self._last: tuple[int, int, dict, Correspondences | None, npt.NDArray[np.float64]] | None = None
        self._disagreeing = 0
        self._tracking = False  # the last frame was tracked (not lost): its model decides the labels
        self.limbs = LimbWatch(model, keypoint_map)
        #: Frames whose labels were mirrored to match the tracked model, frames without rows,
        #: re-initialisations of the whole body and of single limbs.
        self.counters = {'frames': 0, 'mirrored_to_model': 0, 'mirrored_cameras': 0, 'no_keypoints': 0,
                         'reinitialisations': 0, 'limb_reinitialisations': 0, 'labels_from_model': 0}

    def rows(self, frame: int, stamp_ns: int, images: dict[str, npt.NDArray[np.uint8]] | None, pose: Pose) -> Correspondences | None:
        """The point-line rows of frame set ``frame`` for the model at ``pose`` (None: no usable keypoint)."""
        self.counters['frames'] += 1
        images = images or {}
        people = {c.name: self.source.people(c.name, frame, stamp_ns, images.get(c.name)) for c in self.cameras}
        labels = self._model_labels(pose) if self._tracking else None
        det, tri, swapped = triangulate_person(self.cameras, people, self._perm, self.config, labels)
        self.counters['mirrored_cameras'] += len(swapped)
        kmap = self.keypoint_map
        points = tri.points[kmap.indices]
        ok = np.isfinite(points).all(axis=1)
        labelled = tri.points  # the triangulated keypoints in the labels of the rows
        if np.count_nonzero(ok) >= 3:
            model_pts = kmap.world_points(self.model, pose)
            mirrored_pts = tri.points[self._perm][kmap.indices]
            ok_m = np.isfinite(mirrored_pts).all(axis=1)
            direct = float(np.median(np.linalg.norm(points[ok] - model_pts[ok], axis=1)))
            mirror = float(np.median(np.linalg.norm(mirrored_pts[ok_m] - model_pts[ok_m], axis=1)))
            if mirror < 0.5 * direct:
                det = det[:, self._perm]
                labelled = tri.points[self._perm]
                self.counters['mirrored_to_model'] += 1
        corr = keypoint_correspondences(self.cameras, {c.name: det[v] for v, c in enumerate(self.cameras)}, kmap,
                                        min_confidence=self.min_confidence)
        self._last = (frame, stamp_ns, people, corr if len(corr) else None, labelled)
        if not len(corr):
            self.counters['no_keypoints'] += 1
            return None
        return corr

    def _model_labels(self, pose: Pose) -> Any:
        """The cameras to mirror as the model at ``pose`` reads them (``triangulate_person``'s
        ``labels``): per camera, the median reprojection error of its detections as given and
        mirrored against the model's keypoints (:func:`~.autoinit.check_views_left_right`); None
        (the consensus decides) as soon as one camera is not clear (:data:`MODEL_LABEL_RATIO`)."""
        def decide(det: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_] | None:
            errors = check_views_left_right(self.model, pose, self.cameras, det, self.keypoint_map)
            flags = []
            for cam in self.cameras:
                given, mirrored = errors[cam.name]
                if not (np.isfinite(given) or np.isfinite(mirrored)):  # no detection to read
                    flags.append(False)
                elif mirrored < MODEL_LABEL_RATIO * given:  # (a NaN on one side is no decision)
                    flags.append(True)
                elif given < MODEL_LABEL_RATIO * mirrored:
                    flags.append(False)
                else:
                    return None
            self.counters['labels_from_model'] += 1
            return np.array(flags, dtype=bool)

        return decide

    def tracked(self, result: Any) -> None:
        """Note the frame's result (a FrameResult, or None: none): the next frame's labels follow the
        model only after a frame that was tracked, not lost (:meth:`after` notes it too)."""
        self._tracking = result is not None and not result.lost

    def after(self, result: Any, tracker: Any) -> str | None:
        """Re-initialise ``tracker`` from the keypoints if they and the silhouettes keep disagreeing.

        Args:
            result: the frame's :class:`~constrained_mocap_ros.region.FrameResult`.
            tracker: the :class:`~constrained_mocap_ros.region.Tracker` (reset on re-initialisation).

        Returns:
            A description when the tracker was re-initialised, else None.
        """
        self.tracked(result)
        if self._last is None:
            return None
        frame, stamp_ns, people, corr, points = self._last
        disagree = False
        if result.lost and corr is not None:
            world = self.model.tree.transform_points(result.pose, corr.segments, corr.points)
            gap = float(np.median(np.linalg.norm(np.cross(world, corr.lines_n) - corr.lines_m, axis=1)))
            disagree = gap > self.reset_m
        self._disagreeing = self._disagreeing + 1 if disagree else 0
        if self._disagreeing < self.reinit_frames:
            return self._limbs_after(result, tracker, frame, corr, points)
        self._disagreeing = 0
        try:
            init = initial_pose_from_keypoints(self.model, self.cameras, people, self.keypoint_map, self.config,
                                               frame=frame, stamp_ns=stamp_ns)
        except KeypointError:
            return None
        tracker.reset(init.pose)
        self._tracking = False  # the next frame's labels by consensus again
        self.limbs.disagreeing[:] = 0
        self.counters['reinitialisations'] += 1
        return f'frame {frame}: re-initialised from keypoints ({init.describe()})'

    def _limbs_after(self, result: Any, tracker: Any, frame: int, corr: Correspondences | None,
                     points: npt.NDArray[np.float64]) -> str | None:
        """Re-fit the limbs that kept disagreeing with the keypoints (:mod:`.limbs`), one after the other."""
        cfg = getattr(tracker, 'config', None)
        frames = int(getattr(cfg, 'keypoint_limb_reinit_frames', 0))
        if result.lost or corr is None:  # a lost frame's pose is not the tracker's next start
            return None
        due = self.limbs.update(result.pose, points, float(getattr(cfg, 'keypoint_limb_reinit_m', 0.1)), frames)
        pose, notes, segments = result.pose, [], []
        for i in due:
            limb = self.limbs.limbs[i]
            fitted = refit_limb(self.model, pose, limb, corr, points, self.keypoint_map)
            if fitted is None:
                continue
            pose = fitted[0]
            segments += limb.segments
            notes.append(f'limb {limb.name} re-fitted to the keypoints of frame {frame} '
                         f'({fitted[1] * 1e3:.0f} -> {fitted[2] * 1e3:.0f} mm)')
        if not notes:
            return None
        self.counters['limb_reinitialisations'] += len(notes)
        tracker.reinitialise_limb(pose, segments, '; '.join(notes))
        return f'frame {frame}: ' + '; '.join(notes)


def open_keypoint_feed(spec: str, model: Model, cameras: Sequence, *, bag_path: str | None = None,
                       keypoint_map_path: str | None = None) -> KeypointFeed:
    """The feed of the source ``spec`` (:func:`~.autoinit.open_keypoint_source`)."""
    source, kmap = open_keypoint_source(spec, model, cameras, bag_path=bag_path, keypoint_map_path=keypoint_map_path)
    return KeypointFeed(source, kmap, model, cameras)
