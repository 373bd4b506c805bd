"""The per-frame region-based multi-camera tracker (paper sec. 2.4, 3.2).

One :class:`Tracker` is the core object both the offline ``constrained-mocap track`` command and
the ROS tracker node run. Per frame set:

1. check each image (missing camera, wrong size, all black -> that camera is skipped and counted);
2. predict the pose (constant velocity in pose space: the root motion and joint-angle change
   between the last two tracked frame sets, per unit time of their stamps, extrapolated over the
   time since the last one, at most ``prediction_horizon_ms``; :mod:`.prediction`); after a gap of
   more than ``gap_level_ms`` the frame gets one more pyramid level (more with ``gap_max_levels``:
   :func:`.prediction.gap_levels`) and the temporal prior ``gap_prior_factor`` times its weight
   per added level;
3. coarse to fine over ``pyramid_levels`` (factor 2 each): render the silhouettes of all cameras,
   compute contour forces against the colour densities, turn shifted points into Plücker lines and
   solve one step of all cameras' point-line rows plus the enabled soft constraints; iterate until
   the average pose change over the last (up to) three iterations is below ``epsilon`` (largest
   displacement of a segment origin, m; ``epsilon_level_factor`` times that per level above the
   finest) or ``iterations`` is reached (twice that where the level's first step moved a segment
   more than ``far_step_m``: the prediction was far off);
4. confidence = silhouette agreement (fraction of contour samples whose inner neighbour looks like
   the object and outer neighbour like the background) times a constraint-violation factor; below
   ``confidence_threshold`` the frame is *lost*: densities are not updated, the velocity is reset,
   and the next frame starts from the last good pose with ``recovery_search_scale`` times the
   search range and one more pyramid level (the recovery path); the lost frame's reported pose is
   its estimate with the gear constraints held (:meth:`Tracker._hold_constraints`): the body is
   uncertain, but the feet stay on the pedals;
5. if confident, blend the new segmentation into the colour densities (``background_densities``:
   on a helper thread, while the result is returned and the next frame prepares its images; its
   first force call waits for it, so the poses are those of the update in line).

Everything done camera by camera in 3-5 (crops, bins, silhouettes, forces, region energies,
densities) runs in :class:`~.camera_group.CameraGroup` objects, one in this process and, with
``workers``, others in worker processes (:mod:`.camera_worker`), reached through the call records
of :mod:`.group_calls`; the tracker keeps the pose, the prediction, the solve (:mod:`.step`) and
the decisions. The confidence is scored in :mod:`.confidence`; after the refinement, limbs whose
contour disagrees are searched (:mod:`.limb_search`). The settings are :class:`~.config.TrackerConfig`.
"""
from __future__ import annotations

import os
import time
from typing import Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.camera import Camera
from constrained_mocap_ros.kinematics import Pose, exp_se3, log_se3
from constrained_mocap_ros.model.types import ConstraintSet, Model
from constrained_mocap_ros.solver import Correspondences, PointTargets, SolverConfig, SolverError, solve_explicit
from constrained_mocap_ros.solver.rays import ray_intersections

from .blas import set_blas_threads
from .camera_choice import spread_cameras
from .camera_group import CameraGroup
from .camera_worker import CameraWorker
from .confidence import agreement_fraction, frame_score, segment_agreement
from .config import TrackerConfig
from .errors import CameraWorkerError, RegionError
from .frame_result import FrameResult
from .frame_state import Estimate, FrameRun, Refined
from .forces import ContourForces
from .group_calls import Forces, GroupHost, LocalGroup, Prepare, RegionEnergy, Reset, UpdateDensities, call_all, call_each
from .limb_search import LimbSearch
from .pixel_scale import camera_pixel_scale, prior_weight_factor
from .prediction import extrapolate, gap_levels, velocity_scale
from .silhouette import PartTable, build_part_table
from .step import PoseStepper

__all__ = ['FrameResult', 'Tracker']

FloatArray = npt.NDArray[np.float64]

#: Images whose maximum channel value is at most this count as all black.
BLACK_LEVEL = 8
#: A lost frame's constraint solve weights the constraint sets this many times their weight: the
#: image is not trusted there, so the constraints win over the pull toward the lost estimate.
HOLD_CONSTRAINT_FACTOR = 100.0
#: The keypoint start's explicit fit (:meth:`Tracker._keypoint_start`): robust scale (m),
#: iterations and largest step, as the limb re-fit from keypoints (keypoints/limbs.py).
KEYPOINT_START_ROBUST_SCALE = 0.05
KEYPOINT_START_ITERATIONS = 60
KEYPOINT_START_MAX_STEP = 0.3
#: The keypoint start is taken when its fit brings the rows' median ray distance below this
#: fraction of the prediction's: the detections' own noise (2 px at 320x240 is ~35 mm at 4 m)
#: keeps the distance at the true pose well above 0, and a fit to one frame's keypoints is that
#: noisy too, so only a prediction clearly worse than the keypoints is replaced.
KEYPOINT_START_GAIN = 0.6
#: A gap adds pyramid levels only while the coarsest level keeps the narrowest camera at least this
#: wide (px): at 160x120 a frame refined over 4 levels (down to 20x15 px) after a 130 ms gap stayed
#: where it started (244 mm off, 262 mm of motion), over 2 levels it came within 26 mm.
MIN_LEVEL_WIDTH_PX = 80


class Tracker:
    """Region-based multi-camera tracker with soft constraints.

    Args:
        model: the body + gear model.
        cameras: the calibrated cameras (a Rig or any sequence of Camera).
        config: parameters.
        initial_pose: starting pose (e.g. from an initial-pose file); default the model's
            ``initial_pose`` or the zero pose.
    """

    def __init__(
        self,
        model: Model,
        cameras: Sequence[Camera],
        config: TrackerConfig | None = None,
        initial_pose: Pose | None = None,
    ) -> None:
        self.model = model
        self.cameras = list(cameras)
        self._camera_order = {c.name: i for i, c in enumerate(self.cameras)}  # (the density turns)
        if not self.cameras:
            raise RegionError('tracker needs at least one camera')
        self.config = config or TrackerConfig()
        if self.config.blas_threads > 0:
            set_blas_threads(self.config.blas_threads)
        known = {c.name for c in model.constraints}
        unknown = set(self.config.disabled_constraints) - known
        if unknown:
            msg = f'tracker config: disabled_constraints names unknown sets {sorted(unknown)} (model has {sorted(known)})'
            raise RegionError(msg)
        self.table: PartTable = build_part_table(
            model, max_vertices_per_part=self.config.max_vertices_per_part, include_gear=self.config.include_gear,
            include_world_objects=self.config.world_occluders,
        )
        # Temporal-prior points, three per segment: its origin, its centroid and the vertex
        # farthest from the origin-centroid line (so the prior also holds the rotation about a
        # limb's long axis, e.g. shoulder rotation, which two on-axis points cannot).
        segs, pts = [], []
        for si, seg in enumerate(model.segments):
            org = model.tree.origins[si]
            verts = np.concatenate([m.vertices for m in seg.parts]) if seg.parts else np.zeros((0, 3))
            if not verts.size:
                continue
            cen = verts.mean(axis=0)
            axis = cen - org
            axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-9 else np.array([0.0, 0.0, 1.0])
            rel = verts - org
            off = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
            segs += [si, si, si]
            pts += [org, cen, verts[int(np.argmax(off))]]
        self._prior_segments = np.array(segs, dtype=np.intp)
        self._prior_points = np.array(pts, dtype=np.float64)
        # The prior weighs more on a rig of smaller images (coarser contour rows).
        self._prior_factor = prior_weight_factor(
            [camera_pixel_scale(c.fx, self.config.reference_focal_px) for c in self.cameras])
        self._group_settings = self.config.group_settings()
        # The coarsest pyramid level that keeps the narrowest camera MIN_LEVEL_WIDTH_PX wide.
        self._coarsest_level = int(np.floor(np.log2(min(c.width for c in self.cameras) / MIN_LEVEL_WIDTH_PX)))
        self._groups: list[GroupHost] = []
        #: Problems of the camera workers (start failures, fall-backs), newest last.
        self.notes: list[str] = []
        self._pending_reasons: list[str] = []
        self._start_groups()
        neutral = model.initial_pose.theta if model.initial_pose is not None else np.zeros(model.tree.n_joints)
        self.limb_search = LimbSearch(model.tree, neutral, self.config.limb_search_config())
        self.stepper = PoseStepper(model, self.config.solver_config([c.name for c in self.constraint_sets]))
        start = initial_pose or model.initial_pose or model.tree.zero_pose()
        self.reset(start)
        self.counters: dict[str, int] = {
            'frames': 0, 'frames_lost': 0, 'frames_no_data': 0, 'bad_images': 0,
            'missing_camera': 0, 'wrong_size': 0, 'all_black': 0, 'recoveries': 0, 'limb_searches': 0,
            'worker_failures': 0, 'repeated_images': 0, 'frozen_camera': 0, 'keypoint_resets': 0,
            'limb_reinitialisations': 0, 'keypoint_starts': 0, 'frames_camera_subset': 0,
        }
        #: Per camera: its last image (a reference), a copy of every 7th row of it, and how many
        #: frames in a row it repeated (:meth:`_frozen`).
        self._last_image: dict[str, tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8], int]] = {}

    # ----------------------------------------------------------------------------- camera groups
    def _start_groups(self) -> None:
        """Split the cameras between the worker processes and this process.

        Round robin, this process first, so it gets the larger share: every call waits for all
        groups before the solve, and a worker's share costs more than its computing (the call and
        its answer pickled through a socket), while the solve runs between calls, not during them.
        (Workers first, as before: 0.97x with one worker, 7 x VGA at 100 Hz; this way 1.11x,
        ``bench tracker --cameras 7 --frames 30 --compare workers=-1``.) The workers start while
        this process builds its group. If a worker cannot start, every camera
        runs here and the reason is reported with the next frame (``reasons``) and in :attr:`notes`.
        """
        n = self.config.workers
        if n < 0:
            try:
                cores = len(os.sched_getaffinity(0))
            except (AttributeError, OSError):
                cores = os.cpu_count() or 1
            n = cores - 1
        n = max(0, min(n, len(self.cameras) - 1))
        shares = [self.cameras[k::n + 1] for k in range(n + 1)]
        nseg = len(self.model.segments)
        workers: list[CameraWorker] = []
        try:
            for share in shares[1:]:
                workers.append(CameraWorker(share, self.table, nseg, self._group_settings, self.config.blas_threads,
                                            wait=False))
            local = LocalGroup(CameraGroup(shares[0], self.table, nseg, self._group_settings),
                               self.config.background_densities)
            for w in workers:
                w.wait_started()
        except BaseException as err:
            for w in workers:  # no started worker outlives a failed start
                w.close()
            if not isinstance(err, CameraWorkerError):
                raise  # this process's own group failed
            workers = []
            local = LocalGroup(CameraGroup(self.cameras, self.table, nseg, self._group_settings),
                               self.config.background_densities)
            self.notes.append(f'{str(err).splitlines()[0]}; tracking every camera in the tracker process')
            self._pending_reasons.append(self.notes[-1])
        self._groups = [*workers, local]

    def _fall_back(self, err: CameraWorkerError) -> str:
        """Move a failed worker's cameras into this process (their densities start afresh)."""
        self.counters['worker_failures'] += 1
        workers = [g for g in self._groups if not g.in_process]
        failed = [g for g in workers if tuple(g.names) == err.names]
        for g in failed or workers:
            g.close()
            self._groups.remove(g)
            self._groups.insert(0, LocalGroup(CameraGroup(
                [c for c in self.cameras if c.name in g.names], self.table, len(self.model.segments), self._group_settings),
                self.config.background_densities))
        first = str(err).splitlines()[0]
        self.notes.append(f'{first}; its cameras {list(err.names)} now run in the tracker process')
        return self.notes[-1]

    @property
    def group_cameras(self) -> list[list[str]]:
        """Camera names per group: one list per worker process, then this process's."""
        return [list(g.names) for g in self._groups]

    def wait_background(self) -> None:
        """Wait for the last frame's colour density update (``background_densities``): what a
        benchmark timing one tracker after another calls, so none runs during the other's frame."""
        for g in self._groups:
            if isinstance(g, LocalGroup):
                g.settle()

    def close(self) -> None:
        """Stop the worker processes and threads (the tracker cannot process frames after this)."""
        for g in self._groups:
            g.close()
        self._groups = []

    def __enter__(self) -> Tracker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    # ----------------------------------------------------------------------------- state
    def reset(self, pose: Pose) -> None:
        """Restart from ``pose``: no velocity, densities re-estimated at the next frame."""
        self.pose = pose.copy()
        self.last_good = pose.copy()
        self._previous: Pose | None = None
        # Stamp (ns) of the frame self.pose was tracked in (None: unknown), for gap_level_ms, and
        # of self._previous's frame (the velocity's time base).
        self._pose_stamp: int | None = None
        self._previous_stamp: int | None = None
        self._recovering = False
        self._confident_frames = 0  # since the reset: the clock of the cameras' density turns
        call_all(self._groups, Reset())

    def reinitialise_limb(self, pose: Pose, segments: Sequence[int], note: str) -> None:
        """Go on from ``pose``, a limb re-fitted to keypoints (the rest as tracked): no velocity;
        the limb's ``segments`` forget their own colour densities (learnt where the limb was
        wrongly tracked), the rest keep theirs; counted as ``limb_reinitialisations``, ``note``
        in the next frame's reasons."""
        self.pose = pose.copy()
        self.last_good = pose.copy()
        self._previous = None
        call_all(self._groups, Reset(tuple(int(s) for s in segments)))
        self.counters['limb_reinitialisations'] += 1
        self._pending_reasons.append(note)

    @property
    def constraint_sets(self) -> list[ConstraintSet]:
        """The constraint sets used in the solve (after the config's switches)."""
        if not self.config.use_constraints:
            return []
        return [c for c in self.model.constraints if c.enabled and c.name not in self.config.disabled_constraints]

    def _predict(self, stamp_ns: int = 0) -> Pose:
        """The start pose of the frame set stamped ``stamp_ns`` (module docstring, step 2)."""
        if self._recovering or not self.config.constant_velocity or self._previous is None:
            return self.pose.copy()
        scale = velocity_scale(self._previous_stamp, self._pose_stamp, stamp_ns, self.config.prediction_horizon_ms)
        pose = extrapolate(self._previous, self.pose, scale)
        if self.config.clamp_joint_limits:
            pose = Pose(pose.model2world, np.clip(pose.theta, self.model.tree.lower, self.model.tree.upper))
        return pose

    def _check_image(self, camera: Camera, image: Any) -> tuple[npt.NDArray[np.uint8] | None, str]:
        if image is None:
            return None, 'missing_camera'
        img = np.asarray(image)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        if img.ndim != 3 or img.shape[2] not in (3, 4) or img.shape[:2] != (camera.height, camera.width):
            return None, 'wrong_size'
        if img.shape[2] == 4:
            img = img[:, :, :3]
        if img.dtype != np.uint8:
            if np.issubdtype(img.dtype, np.floating) and img.size and float(np.nanmax(img)) <= 1.0:
                img = img * 255.0
            img = np.clip(np.nan_to_num(img), 0, 255).astype(np.uint8)
        # Every 7th row first: any bright pixel there settles it without a pass over the image.
        if int(img[::7].max(initial=0)) <= BLACK_LEVEL and int(img.max(initial=0)) <= BLACK_LEVEL:
            return None, 'all_black'
        return np.ascontiguousarray(img), ''

    def _frozen(self, name: str, image: npt.NDArray[np.uint8], reasons: list[str]) -> bool:
        """Flag an image identical to the camera's previous one; True once the camera counts as frozen.

        A real sensor's noise makes two consecutive frames differ, so byte equality means the
        driver repeats a frame. Kept per camera: a copy of every 7th row of its previous image and
        a reference to that image (no copy of the whole image: ~0.1 ms a VGA image). A repeat has
        those rows equal to the copy and the whole image equal to the referenced one; where the
        caller refilled the same buffer (the reference is the image itself), the rows decide.
        """
        previous, rows, repeats = self._last_image.get(name, (None, None, 0))
        sampled = image[::7]
        same = (rows is not None and rows.shape == sampled.shape and np.array_equal(rows, sampled)
                and (np.may_share_memory(previous, image) or np.array_equal(previous, image)))
        repeats = repeats + 1 if same else 0
        self._last_image[name] = (image, rows if same else sampled.copy(), repeats)
        if not repeats:
            return False
        self.counters['repeated_images'] += 1
        limit = self.config.frozen_after_frames
        if limit and repeats >= limit:
            self.counters['frozen_camera'] += 1
            reasons.append(f'{name}: frozen camera ({repeats} identical images in a row); not used')
            return True
        reasons.append(f'{name}: image identical to the previous one ({repeats} in a row)')
        return False

    # ----------------------------------------------------------------------------- frame
    def process(self, frame_set: Mapping[str, Any], stamp_ns: int = 0, keypoints: Correspondences | None = None) -> FrameResult:
        """Track one multi-camera frame set.

        Args:
            frame_set: camera name -> RGB image, shape (height, width, 3) uint8 (gray (H, W) and
                float images in [0, 1] are accepted); missing or None entries are allowed.
            stamp_ns: the frame set's stamp (ns).
            keypoints: point-line rows of the frame's detected 2D keypoints
                (:func:`constrained_mocap_ros.keypoints.lines.keypoint_correspondences`), used in
                every step with ``keypoint_weight``; None: none.

        Returns:
            The frame result (never raises for bad images; they are reported in ``reasons``).
        """
        cfg = self.config
        t_start = time.perf_counter()
        timings = {'prepare': 0.0, 'silhouette': 0.0, 'forces': 0.0, 'solve': 0.0, 'densities': 0.0}
        self.counters['frames'] += 1
        reasons: list[str] = self._pending_reasons
        self._pending_reasons = []
        images: dict[str, npt.NDArray[np.uint8]] = {}
        missing: list[str] = []
        for cam in self.cameras:
            img, why = self._check_image(cam, frame_set.get(cam.name))
            if img is None:
                missing.append(cam.name)
                reasons.append(f'{cam.name}: {why}')
                self.counters[why] += 1
                if why != 'missing_camera':
                    self.counters['bad_images'] += 1
            elif self._frozen(cam.name, img, reasons):
                missing.append(cam.name)
            else:
                images[cam.name] = img
        extra = sorted(set(frame_set) - {c.name for c in self.cameras})
        if extra:
            reasons.append(f'ignored unknown cameras {extra}')
        if 0 < cfg.camera_subset < len(images):
            chosen = spread_cameras(list(images), {c.name: c.center for c in self.cameras}, cfg.camera_subset,
                                    self.group_cameras)
            rested = [n for n in images if n not in chosen]
            images = {n: images[n] for n in chosen}
            reasons.append(f'tracked with {len(chosen)} of {len(chosen) + len(rested)} cameras (camera_subset '
                           f'{cfg.camera_subset}): {", ".join(rested)} not used')
            self.counters['frames_camera_subset'] += 1

        pose = self._predict(stamp_ns)
        recovering = self._recovering
        # Levels the gap adds: up to the coarsest level above, but always the one of gap_level_ms
        # (the live effort steps change finest_level, so this is per frame).
        room = max(1, self._coarsest_level - (cfg.finest_level + cfg.pyramid_levels - 1))
        added = min(gap_levels(self._pose_stamp, stamp_ns, cfg.gap_level_ms, cfg.gap_max_levels), room)
        gap = added > 0
        search_scale = cfg.recovery_search_scale if recovering else 1.0
        predicted = pose
        if (gap or recovering) and keypoints is not None and len(keypoints) and cfg.keypoint_weight > 0:
            pose = self._keypoint_start(pose, keypoints, reasons)
        frame = FrameRun(
            stamp_ns=int(stamp_ns), t_start=t_start, recovering=recovering,
            levels=cfg.pyramid_levels + max(int(recovering), added), search_scale=search_scale,
            force_cfg=cfg.force_config(search_scale), constraint_sets=tuple(self.constraint_sets),
            missing=tuple(missing), reasons=reasons, timings=timings, keypoints=keypoints, finest=cfg.finest_level,
            keypoint_start=pose is not predicted, prior_scale=cfg.gap_prior_factor ** added,
        )

        if not images:
            self.counters['frames_no_data'] += 1
            reasons.append('no usable camera image')
            return self._result(frame, Estimate(pose), keep_state=True)

        # A worker that fails moves its cameras into this process and the frame is tracked again
        # from the same prediction; every fall-back removes a worker, so this loop ends.
        while True:
            try:
                return self._track(pose, images, frame)
            except CameraWorkerError as err:
                if not any(not g.in_process for g in self._groups):
                    raise
                reasons.append(self._fall_back(err))

    def _keypoint_distance(self, pose: Pose, keypoints: Correspondences) -> float:
        """Median point-line distance (m) of the keypoint rows' model points at ``pose`` to their rays."""
        world = self.model.tree.transform_points(pose, keypoints.segments, keypoints.points)
        return float(np.median(np.linalg.norm(np.cross(world, keypoints.lines_n) - keypoints.lines_m, axis=1)))

    def _keypoint_start(self, pose: Pose, keypoints: Correspondences, reasons: list[str]) -> Pose:
        """The start of a frame after a gap or a lost frame: ``pose`` (the prediction), or, when the
        frame's keypoint rows disagree with it (median point-line distance above
        ``keypoint_reset_m``), ``pose`` fitted to the keypoints' ray intersections
        (:func:`ray_intersections`) with the constraint sets held exactly (explicit solver, as the
        keypoint initialisation's last fit; counted as ``keypoint_starts``), if that brings the
        rows' median distance below :data:`KEYPOINT_START_GAIN` times the prediction's.

        After a gap the constant-velocity prediction is stale (at 100 Hz a 0.4 s gap is half a
        crank turn), and after a lost frame it is the last good pose; the silhouettes' search
        range does not reach that far, the keypoints (a per-frame measurement) do. Point targets,
        not the rays: from a start far off, a robust fit to rays barely moves.
        """
        before = self._keypoint_distance(pose, keypoints)
        if not before > self.config.keypoint_reset_m:
            return pose
        segments, points, world = ray_intersections(keypoints)
        if segments.size < 3:
            return pose
        cfg = SolverConfig(robust_scale=KEYPOINT_START_ROBUST_SCALE, max_iterations=KEYPOINT_START_ITERATIONS,
                           max_step=KEYPOINT_START_MAX_STEP)
        names = [c.name for c in self.constraint_sets]
        try:
            fitted = solve_explicit(self.model, pose, targets=PointTargets(segments, points, world), config=cfg,
                                    enabled_constraints=names).pose
        except SolverError:
            return pose
        after = self._keypoint_distance(fitted, keypoints)
        if not after < KEYPOINT_START_GAIN * before:
            return pose
        self.counters['keypoint_starts'] += 1
        reasons.append(f'started from the keypoints ({before * 1e3:.0f} -> {after * 1e3:.0f} mm median ray distance)')
        return fitted

    def _track(self, pose: Pose, images: Mapping[str, npt.NDArray[np.uint8]], frame: FrameRun) -> FrameResult:
        """Steps 3-5 of the module docstring for one frame set with at least one usable image."""
        cfg = self.config
        tree = self.model.tree
        timings = frame.timings
        # Per-frame crop around the predicted silhouette, aligned to the coarsest level.
        t0 = time.perf_counter()
        seg2world = tree.segment_transforms(pose)
        prepared = call_each(self._groups, [
            Prepare({n: images[n] for n in g.names if n in images}, seg2world, frame.finest + frame.levels,
                    frame.search_scale, frame.finest)
            for g in self._groups])
        views: list[str] = []
        for names, why in prepared:
            views += names
            frame.reasons.extend(why)
        views = [c.name for c in self.cameras if c.name in views]
        timings['prepare'] += (time.perf_counter() - t0) * 1e3

        self.stepper.reset()
        # Temporal prior: three points per segment pulled (weakly, robustly) to the prediction;
        # it keeps weakly observed freedoms (the knee swivel with the foot on the pedal) in place.
        prior_targets = tree.transform_points(pose, self._prior_segments, self._prior_points)
        refined = self._refine(pose, prior_targets, frame, range(frame.finest + frame.levels - 1, frame.finest - 1, -1))
        total_iters = refined.iterations
        if cfg.limb_search:
            t0 = time.perf_counter()
            found = self.limb_search.search(refined.pose, refined.forces, self.counters['frames'], self._region_energy)
            timings['limb_search'] = (time.perf_counter() - t0) * 1e3
            if found is not None:
                # Keep the hypothesis only if, refined, its contour agrees better overall.
                before = agreement_fraction(refined.forces)
                cand = self._refine(found[0], prior_targets, frame, [frame.finest])
                total_iters += cand.iterations
                if agreement_fraction(cand.forces) > before:
                    frame.reasons.append(f'limb search moved {found[1]}')
                    self.counters['limb_searches'] += 1
                    refined = cand
        pose, last_forces = refined.pose, refined.forces

        # Confidence from the final silhouettes.
        t0 = time.perf_counter()
        score = frame_score(last_forces, self.model.constraint_distances(pose),
                            [c.name for c in frame.constraint_sets], cfg.constraint_tolerance_m, cfg.confidence_agreement_px)
        lost = score.confidence < cfg.confidence_threshold
        keypoints_agree = False
        if frame.keypoints is not None and len(frame.keypoints) and cfg.keypoint_weight > 0:
            world = tree.transform_points(pose, frame.keypoints.segments, frame.keypoints.points)
            gap = np.linalg.norm(np.cross(world, frame.keypoints.lines_n) - frame.keypoints.lines_m, axis=1)
            keypoints_agree = bool(np.median(gap) < cfg.keypoint_reset_m)
        if lost:
            frame.reasons.append(f'low confidence {score.confidence:.2f} < {cfg.confidence_threshold:.2f}')
            if keypoints_agree:
                frame.reasons.append('silhouettes disagree, keypoints agree: tracker reset to this estimate')
            pose = self._hold_constraints(pose, frame)
        elif self._recovering:
            self.counters['recoveries'] += 1
        due = () if lost else self._density_turn(views)
        if due:
            # Adapt the densities to the final segmentation (at density_level: 4x fewer pixels
            # per level, and colour statistics need no sub-pixel accuracy).
            trusted = segment_agreement(last_forces, len(self.model.segments), cfg.limb_min_samples) >= cfg.limb_agreement
            call_all(self._groups, UpdateDensities(tree.segment_transforms(pose), trusted, due))
        timings['densities'] += (time.perf_counter() - t0) * 1e3
        # The time this frame's calls waited for the previous frame's background density update.
        timings['density_wait'] = sum(g.take_waited_s() for g in self._groups if isinstance(g, LocalGroup)) * 1e3
        return self._result(frame, Estimate(
            pose, converged=refined.converged, iterations=total_iters, residual_px=score.residual_px,
            confidence=score.confidence, lost=lost, cameras_used=tuple(views), n_correspondences=score.n_samples,
            levels=frame.levels, keypoints_agree=keypoints_agree,
        ))

    def _density_turn(self, views: Sequence[str]) -> tuple[str, ...]:
        """The cameras of ``views`` whose colour densities this confident frame updates.

        Each camera updates every ``density_interval`` confident frames, the rig's cameras in
        turn, so every frame carries about the same share of the updates: at the default 2, half
        the cameras a frame instead of all of them every second frame, whose sets took ~2 ms a
        camera longer (7 x VGA: 14 ms) and were the ones a live tracker ran late on. Camera ``i``
        of the rig updates at the ``n``-th confident frame since the reset (from 0) when ``n >= 1``
        and ``(n - 1 - i) % density_interval == 0``: the first camera at the frames the whole rig
        updated at before, the others one to ``density_interval - 1`` frames later, and none in
        the first frame after a reset, whose prepare estimated the densities afresh.
        """
        n, k = self._confident_frames, self.config.density_interval
        self._confident_frames += 1
        if n == 0:
            return ()
        return tuple(name for name in views if (n - 1 - self._camera_order[name]) % k == 0)

    def _refine(self, pose: Pose, prior_targets: FloatArray, frame: FrameRun, levels: Sequence[int]) -> Refined:
        """The force / solve iterations over the given pyramid levels (coarse first).

        Args:
            pose: the start pose.
            prior_targets: shape (P, 3), world targets of the temporal-prior points (m).
            frame: the frame's settings.
            levels: pyramid levels, coarse first.
        """
        cfg = self.config
        timings = frame.timings
        total_iters = 0
        converged = False
        last_forces: dict[str, ContourForces] = {}
        for lev in levels:
            changes: list[float] = []
            converged = False
            budget = cfg.iterations
            it = -1
            while it + 1 < budget:
                it += 1
                # Re-render the silhouettes every `silhouette_every` iterations; in between, the
                # same contour generators are re-projected at the new pose (their normals kept):
                # contour generators move little within one frame's iterations.
                render = it % cfg.silhouette_every == 0
                seg2world = self.model.tree.segment_transforms(pose)
                per_group = call_all(self._groups, Forces(lev, seg2world, render, frame.force_cfg))
                rows: list[Correspondences] = []
                last_forces = {}
                for cf in (cf for group in per_group for cf in group):
                    timings['silhouette'] += cf.silhouette_ms
                    timings['forces'] += cf.forces_ms
                    if cf.forces is None:
                        continue
                    last_forces[cf.name] = cf.forces
                    rows.append(cf.correspondences)
                if not rows:
                    break
                t0 = time.perf_counter()
                # The rows of the solve: every camera's contour correspondences, the prior and the
                # frame's keypoint rows (their own weight and robust loss in the solver).
                corr = Correspondences.concatenate(rows)
                stepped = self.stepper.step(pose, corr, self._prior(corr, prior_targets, frame.prior_scale),
                                           frame.keypoints)
                new_pose, change = self._apply(pose, stepped)
                timings['solve'] += (time.perf_counter() - t0) * 1e3
                pose = new_pose
                total_iters += 1
                changes.append(change)
                if it == 0 and cfg.far_step_m > 0 and change > cfg.far_step_m:
                    # The prediction was far off (an abrupt start or stop): more iterations.
                    budget = 2 * cfg.iterations
                # Paper: stop when the average pose change over (up to) three iterations is
                # below epsilon; we require the three (min_iterations) before testing.
                tolerance = cfg.epsilon * cfg.epsilon_level_factor ** (lev - frame.finest)
                if len(changes) >= cfg.min_iterations and np.mean(changes[-3:]) < tolerance:
                    converged = True
                    break

        return Refined(pose, total_iters, converged, last_forces)

    def _hold_constraints(self, pose: Pose, frame: FrameRun) -> Pose:
        """The pose nearest ``pose`` that satisfies the frame's constraint sets (a lost frame's report).

        While the image evidence is not trusted, the soft constraints are the one thing known: a
        solve with no image rows, only the three prior points per segment pulled to ``pose``
        (weight 1 each, so their mean against the constraint sets' weights) and the constraints
        at :data:`HOLD_CONSTRAINT_FACTOR` times their weight, moves the limbs the least that puts
        the feet back on the pedals (hands on the bar, boots in the bindings). Without constraint
        sets the pose is returned as it is.
        """
        if not frame.constraint_sets:
            return pose
        t0 = time.perf_counter()
        tree = self.model.tree
        targets = PointTargets(self._prior_segments, self._prior_points,
                               tree.transform_points(pose, self._prior_segments, self._prior_points))
        weights = {c.name: c.weight * HOLD_CONSTRAINT_FACTOR for c in frame.constraint_sets}
        # No images in this solve: it is cheap, so it runs to the solver's own convergence test.
        held = self.stepper.solver.solve(pose, None, targets=targets, constraint_weights=weights).pose
        frame.timings['solve'] += (time.perf_counter() - t0) * 1e3
        return held

    def _prior(self, corr: Correspondences, prior_targets: FloatArray, scale: float = 1.0) -> PointTargets | None:
        """The temporal prior's point targets (None with ``prior_weight`` 0), weight times ``scale``.

        The image term is a weighted mean over all cameras' correspondences, so the prior's (and
        the constraints') weights mean the same for 1 or 7 cameras; a rig of smaller images weighs
        the prior more (:func:`.pixel_scale.prior_weight_factor`).
        """
        if self.config.prior_weight <= 0:
            return None
        w = scale * self.config.prior_weight * self._prior_factor * float(corr.weights.sum()) / self._prior_points.shape[0]
        # (The tracker's own arrays, in the checked form: no checks every step.)
        return PointTargets.unchecked(self._prior_segments, self._prior_points, prior_targets,
                                      np.full(self._prior_points.shape[0], w))

    def _region_energy(self, pose: Pose) -> float:
        """Sum over the model's pixels in all cameras of ``log p1_s - log p2_s`` (clipped).

        ``s`` is the segment covering the pixel (per-segment densities, as the forces use). Up to a
        constant this is minus the energy of paper eq. 8, so larger is better.
        """
        return float(sum(call_all(self._groups, RegionEnergy(self.model.tree.segment_transforms(pose)))))

    def _apply(self, pose: Pose, new: Pose) -> tuple[Pose, float]:
        """Bound the step (max segment-origin displacement) and measure the pose change (m)."""
        tree = self.model.tree
        before = tree.segment_frames(pose)[:, :3, 3]
        after = tree.segment_frames(new)[:, :3, 3]
        disp = np.linalg.norm(after - before, axis=1)
        if disp.max() > self.config.max_step_m:
            f = self.config.max_step_m / disp.max()
            twist = log_se3(new.model2world @ np.linalg.inv(pose.model2world))
            new = Pose(exp_se3(f * twist) @ pose.model2world, pose.theta + f * (new.theta - pose.theta))
            after = tree.segment_frames(new)[:, :3, 3]
            disp = np.linalg.norm(after - before, axis=1)
        return new, float(disp.max())

    def _result(self, frame: FrameRun, estimate: Estimate, *, keep_state: bool = False) -> FrameResult:
        """The frame's result; unless ``keep_state``, also the tracker's state after the frame."""
        pose, lost = estimate.pose, estimate.lost
        if lost:
            self.counters['frames_lost'] += 0 if keep_state else 1
        if not keep_state:
            if lost and estimate.keypoints_agree:
                # Re-initialisation: the keypoints confirm the estimate the silhouettes reject
                # (colour densities learnt at a wrong pose): restart from it, densities afresh.
                self.counters['keypoint_resets'] += 1
                self.reset(pose)
            elif lost:
                # Recovery path: restart from the last good pose, no velocity, wider search.
                self._recovering = True
                self._previous = None
                self.pose = self.last_good.copy()
            else:
                self._recovering = False
                self._previous = None if frame.keypoint_start else self.pose
                self._previous_stamp = None if frame.keypoint_start else self._pose_stamp
                self.pose = pose.copy()
                self._pose_stamp = frame.stamp_ns
                self.last_good = pose.copy()
        timings = dict(frame.timings)
        timings['total'] = (time.perf_counter() - frame.t_start) * 1e3
        dists = self.model.constraint_distances(pose)
        return FrameResult(
            stamp_ns=frame.stamp_ns,
            pose=pose.copy(),
            joint_names=self.model.joint_names,
            joint_angles=np.array(pose.theta, dtype=np.float64),
            segment_frames=self.model.tree.segment_frames(pose),
            converged=bool(estimate.converged),
            iterations=int(estimate.iterations),
            data_residual_px=float(estimate.residual_px),
            constraint_distances_mm={k: float(np.mean(v)) * 1e3 for k, v in dists.items()},
            confidence=float(estimate.confidence),
            lost=bool(lost),
            recovering=bool(frame.recovering),
            levels=int(estimate.levels),
            cameras_used=tuple(estimate.cameras_used),
            cameras_missing=frame.missing,
            reasons=tuple(frame.reasons),
            n_correspondences=int(estimate.n_correspondences),
            timings_ms=timings,
        )
