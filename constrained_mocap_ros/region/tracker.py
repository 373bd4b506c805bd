"""The per-frame region-based multi-camera tracker (paper sec. 2.4, 3.2).

One :class:`Tracker` is the core object both the offline ``constrained-mocap track`` command and
the ROS tracker node run. Per frame set:

1. check each image (missing camera, wrong size, all black -> that camera is skipped and counted);
2. predict the pose (constant velocity in pose space: the last root motion and joint-angle change
   applied once more);
3. coarse to fine over ``pyramid_levels`` (factor 2 each): render the silhouettes of all cameras,
   compute contour forces against the colour densities, turn shifted points into Plücker lines and
   solve one step of all cameras' point-line rows plus the enabled soft constraints; iterate until
   the average pose change over the last (up to) three iterations is below ``epsilon`` (mean
   displacement of the segment origins, m) or ``iterations`` is reached;
4. confidence = silhouette agreement (fraction of contour samples whose inner neighbour looks like
   the object and outer neighbour like the background) times a constraint-violation factor; below
   ``confidence_threshold`` the frame is *lost*: densities are not updated, the velocity is reset,
   and the next frame starts from the last good pose with ``recovery_search_scale`` times the
   search range and one more pyramid level (the recovery path);
5. if confident, blend the new segmentation into the colour densities.

Everything done camera by camera in 3-5 (crops, bins, silhouettes, forces, region energies,
densities) runs in :class:`~.camera_group.CameraGroup` objects, one in this process and, with
``workers``, others in worker processes (:mod:`.camera_worker`); the tracker keeps the pose, the
prediction, the solve and the decisions.
"""
from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose, exp_se3, log_se3
from constrained_mocap_ros.model.types import ConstraintSet, Model

from .blas import set_blas_threads
from .camera_group import CameraForces, CameraGroup, GroupSettings
from .camera_worker import CameraWorker, CameraWorkerError, LocalGroup, call_all
from .densities import DensityConfig
from .errors import RegionError
from .forces import ContourForces, ForceConfig
from .silhouette import PartTable, build_part_table
from .step import Correspondences, PoseStepper

__all__ = ['FrameResult', 'Tracker', 'TrackerConfig']

FloatArray = npt.NDArray[np.float64]

#: Images whose maximum channel value is at most this count as all black.
BLACK_LEVEL = 8
DEBUG = False


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker parameters; field names are the YAML keys and the ROS parameter names.

    Attributes:
        iterations: maximum solver iterations per pyramid level.
        epsilon: stop when the largest segment-origin displacement of an iteration, averaged
            over the last three iterations, is below this (m).
        min_iterations: iterations per level before the epsilon test applies.
        pyramid_levels: number of image pyramid levels (1 = full resolution only).
        density_bins: CIELab a/b bins.
        l_bins: CIELab L bins.
        forgetting: weight of the newest frame in the colour densities, (0, 1].
        band_px: background band width (px, full resolution).
        density_level: pyramid level the colour densities are estimated at (clipped to the levels).
        density_interval: adapt the colour densities every this many confident frames.
        contour_spacing_px: contour sample spacing (px, at each level).
        silhouette_every: re-render silhouettes every this many iterations (in between, the
            contour points are re-projected at the new pose). 3 renders twice in 6 iterations; on
            300-frame VGA bags it was as accurate as 2 and 6 (snowboarder 6.03 / 6.08 / 6.06 mm,
            cyclist 6.01 / 6.05 / 6.05 mm for 3 / 2 / 6) and ~1.2x faster than 2.
        search_samples: K samples each side of the contour along the normal.
        sample_step_px: distance between normal samples (px, at each level).
        max_vertices_per_part: vertex cap per convex part for silhouettes.
        roi_margin_px: margin of the per-frame crop around the predicted silhouette (px, full res).
        use_constraints: master switch of the soft constraints.
        disabled_constraints: names of constraint sets to leave out.
        constraint_weight_scale: multiplies every constraint set's weight.
        robust_scale: distance (m) at which the solver's robust loss down-weights a correspondence.
        damping: initial Levenberg-Marquardt lambda ('adaptive') or Tikhonov weight ('fixed').
        damping_mode: the solver's 'adaptive' (cost-checked LM) or 'fixed' (one damped solve).
        prior_weight: total weight of the temporal prior (three points per segment toward the
            predicted pose) relative to the total weight of the image correspondences (0: off).
        solver_backend: 'auto' (the project solver if importable), 'solver' or 'local' (region.step).
        max_step_m: a step moving any segment origin more than this is scaled down (m).
        confidence_threshold: confidence below which a frame counts as lost.
        constraint_tolerance_m: constraint distance at which the confidence factor is exp(-1) (m).
        recovery_search_scale: search-range multiplier for frames after a lost frame.
        constant_velocity: use constant-velocity prediction (else the last pose).
        gap_level_ms: a frame more than this after the previous tracked one (dropped sets, a
            slower rig) gets one more pyramid level, as the recovery path does (ms; 0: never).
            Every 4th frame of the 100 Hz snowboarder (40 ms): 133.5 mm and 34 of 75 frames lost
            with one level, 14.7 mm and none lost with two; every 2nd (20 ms) tracks with one.
        clamp_joint_limits: clamp joint angles to the model's limits after each step.
        limb_search: run the limb hypothesis search for limbs whose contour disagrees.
        limb_agreement: contour agreement of a segment below which its limb is searched.
        limb_min_samples: a segment needs this many contour samples to be judged.
        limb_search_deltas: joint-angle offsets tried (rad, both signs).
        limb_energy_gain: region-energy gain per contour sample a hypothesis must bring.
        limb_search_max_segments: segments searched per frame (worst first).
        limb_chain_depth: segments of a searched limb chain (the segment and its ancestors).
        limb_retry_interval: while a segment keeps disagreeing, search it again after this many
            frames (it is searched at once when its agreement drops). 1 (every frame) is needed to
            recover the snowboarder's arms (100 frames: 6.8 mm; 2: 34.7 mm); 10 suits the cyclist,
            whose hands/feet disagree chronically (60 frames: 3.8 mm at 64 instead of ~150 ms).
        limb_hidden_interval: every this many frames also search segments with too few contour
            samples (hidden limbs); 0 never.
        include_gear: track gear segments' silhouettes too.
        world_occluders: the model's static world objects (bike frame) hide model contours.
        threads: worker threads for the per-camera silhouettes and forces (1: none).
        workers: worker processes for the per-camera work (silhouettes, forces, region energies,
            densities); the cameras are split between them and the tracker's own process.
            -1: one per usable core beyond the first (at most one per camera beyond the tracker's
            own share; 1 on a 2-core machine); 0: all cameras in this process.
        blas_threads: OpenBLAS threads of the process set by the tracker (0: leave unchanged);
            1 is fastest for its small systems on a shared 2-core machine (see region/blas.py).
    """

    iterations: int = 6
    epsilon: float = 1e-3
    min_iterations: int = 2
    pyramid_levels: int = 1
    density_bins: int = 16
    l_bins: int = 8
    forgetting: float = 0.3
    band_px: int = 20
    density_level: int = 0
    density_interval: int = 2
    contour_spacing_px: float = 5.0
    silhouette_every: int = 3
    search_samples: int = 5
    sample_step_px: float = 1.0
    max_vertices_per_part: int = 128
    roi_margin_px: int = 32
    use_constraints: bool = True
    disabled_constraints: tuple[str, ...] = ()
    constraint_weight_scale: float = 1.0
    robust_scale: float = 0.02
    damping: float = 1e-3
    damping_mode: str = 'adaptive'
    prior_weight: float = 0.05
    solver_backend: str = 'auto'
    max_step_m: float = 0.05
    confidence_threshold: float = 0.35
    constraint_tolerance_m: float = 0.05
    recovery_search_scale: float = 2.0
    constant_velocity: bool = True
    gap_level_ms: float = 25.0
    clamp_joint_limits: bool = True
    limb_search: bool = True
    limb_agreement: float = 0.4
    limb_min_samples: int = 6
    limb_search_deltas: tuple[float, ...] = (0.4,)
    limb_energy_gain: float = 1.0
    limb_search_max_segments: int = 4
    limb_chain_depth: int = 2
    limb_retry_interval: int = 1
    limb_hidden_interval: int = 0
    include_gear: bool = True
    world_occluders: bool = True
    threads: int = 1
    workers: int = -1
    blas_threads: int = 1

    def __post_init__(self) -> None:
        checks = {
            'iterations': self.iterations >= 1,
            'epsilon': self.epsilon > 0,
            'min_iterations': 1 <= self.min_iterations <= self.iterations,
            'pyramid_levels': 1 <= self.pyramid_levels <= 5,
            'density_bins': 2 <= self.density_bins <= 64,
            'l_bins': 1 <= self.l_bins <= 64,
            'forgetting': 0 < self.forgetting <= 1,
            'band_px': self.band_px >= 2,
            'density_level': 0 <= self.density_level <= 4,
            'density_interval': self.density_interval >= 1,
            'contour_spacing_px': self.contour_spacing_px > 0,
            'silhouette_every': self.silhouette_every >= 1,
            'search_samples': self.search_samples >= 1,
            'sample_step_px': self.sample_step_px > 0,
            'max_vertices_per_part': self.max_vertices_per_part >= 4,
            'roi_margin_px': self.roi_margin_px >= 0,
            'constraint_weight_scale': self.constraint_weight_scale >= 0,
            'robust_scale': self.robust_scale > 0,
            'solver_backend': self.solver_backend in ('auto', 'solver', 'local'),
            'damping': self.damping >= 0,
            'damping_mode': self.damping_mode in ('adaptive', 'fixed'),
            'prior_weight': self.prior_weight >= 0,
            'max_step_m': self.max_step_m > 0,
            'confidence_threshold': 0 <= self.confidence_threshold <= 1,
            'constraint_tolerance_m': self.constraint_tolerance_m > 0,
            'recovery_search_scale': self.recovery_search_scale >= 1,
            'gap_level_ms': self.gap_level_ms >= 0,
            'blas_threads': self.blas_threads >= 0,
            'limb_retry_interval': self.limb_retry_interval >= 1,
            'threads': 1 <= self.threads <= 16,
            'workers': -1 <= self.workers <= 16,
        }
        for name, ok in checks.items():
            if not ok:
                msg = f'tracker config: {name} = {getattr(self, name)!r} is out of range'
                raise RegionError(msg)
        object.__setattr__(self, 'disabled_constraints', tuple(self.disabled_constraints))
        object.__setattr__(self, 'limb_search_deltas', tuple(float(v) for v in self.limb_search_deltas))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], *, source: str = '<mapping>') -> TrackerConfig:
        """Build from a YAML mapping (or ROS parameters); unknown keys are an error naming ``source``."""
        known = {f.name: f for f in fields(cls)}
        kwargs = {}
        for key, value in values.items():
            if key not in known:
                msg = f'{source}: unknown tracker parameter {key!r} (known: {sorted(known)})'
                raise RegionError(msg)
            default = getattr(cls(), key)
            try:
                if isinstance(default, bool):
                    if not isinstance(value, bool):
                        raise TypeError
                    kwargs[key] = value
                elif isinstance(default, tuple):
                    conv = float if default and isinstance(default[0], float) else str
                    kwargs[key] = tuple(conv(v) for v in (value or ()))
                else:
                    kwargs[key] = type(default)(value)
            except (TypeError, ValueError) as err:
                msg = f'{source}: tracker parameter {key!r} = {value!r} is not a {type(default).__name__}'
                raise RegionError(msg) from err
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str) -> TrackerConfig:
        """Load from a YAML file: either the mapping itself or ``{tracker: {ros__parameters: {...}}}``."""
        import yaml

        try:
            with open(path, encoding='utf-8') as fh:
                data = yaml.safe_load(fh) or {}
        except (OSError, yaml.YAMLError) as err:
            msg = f'{path}: cannot read tracker config: {err}'
            raise RegionError(msg) from err
        if isinstance(data, dict) and len(data) == 1 and isinstance(next(iter(data.values())), dict):
            inner = next(iter(data.values()))
            data = inner.get('ros__parameters', inner)
        if not isinstance(data, dict):
            msg = f'{path}: tracker config must be a mapping, got {type(data).__name__}'
            raise RegionError(msg)
        return cls.from_mapping(data, source=path)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (YAML/ROS-parameter friendly)."""
        out = asdict(self)
        out['disabled_constraints'] = list(self.disabled_constraints)
        out['limb_search_deltas'] = list(self.limb_search_deltas)
        return out


@dataclass(frozen=True)
class FrameResult:
    """Result of one frame set.

    Attributes:
        stamp_ns: stamp of the frame set (ns).
        pose: the estimated pose.
        joint_names: the model's joint names.
        joint_angles: shape (n,), rad.
        segment_frames: shape (S, 4, 4), segment frame to world (for TF).
        converged: the epsilon criterion was met at the finest level.
        iterations: total solver iterations over all levels.
        data_residual_px: mean |shift| of the contour forces at the last iteration (px, full res).
        constraint_distances_mm: mean distance per constraint set name (mm) at the estimate.
        confidence: in [0, 1].
        lost: confidence below the threshold (or no usable camera).
        recovering: the frame was processed on the recovery path.
        levels: pyramid levels the frame was refined over (one more on the recovery path or
            after a gap of more than ``gap_level_ms``).
        cameras_used: names of cameras that contributed.
        cameras_missing: names of cameras without a (usable) image.
        reasons: human-readable reasons for bad cameras / frames.
        n_correspondences: point-line correspondences at the last iteration.
        timings_ms: time per stage (ms).
    """

    stamp_ns: int
    pose: Pose
    joint_names: tuple[str, ...]
    joint_angles: FloatArray
    segment_frames: FloatArray
    converged: bool
    iterations: int
    data_residual_px: float
    constraint_distances_mm: dict[str, float]
    confidence: float
    lost: bool
    recovering: bool = False
    levels: int = 1
    cameras_used: tuple[str, ...] = ()
    cameras_missing: tuple[str, ...] = ()
    reasons: tuple[str, ...] = ()
    n_correspondences: int = 0
    timings_ms: dict[str, float] = field(default_factory=dict)

    def diagnostics(self) -> dict[str, Any]:
        """JSON-serialisable per-frame diagnostics (what the track command writes)."""
        return {
            'stamp_ns': int(self.stamp_ns),
            'converged': bool(self.converged),
            'iterations': int(self.iterations),
            'data_residual_px': round(float(self.data_residual_px), 4),
            'constraint_distances_mm': {k: round(float(v), 3) for k, v in self.constraint_distances_mm.items()},
            'confidence': round(float(self.confidence), 4),
            'lost': bool(self.lost),
            'recovering': bool(self.recovering),
            'levels': int(self.levels),
            'cameras_used': list(self.cameras_used),
            'cameras_missing': list(self.cameras_missing),
            'reasons': list(self.reasons),
            'n_correspondences': int(self.n_correspondences),
            'timings_ms': {k: round(float(v), 3) for k, v in self.timings_ms.items()},
        }


@dataclass
class _Refine:
    """What one frame's refinement iterations share."""

    force_cfg: ForceConfig
    prior_targets: FloatArray
    timings: dict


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
        cameras: Sequence[Any],
        config: TrackerConfig | None = None,
        initial_pose: Pose | None = None,
    ) -> None:
        self.model = model
        self.cameras = list(cameras)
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
        self._group_settings = GroupSettings(
            density=DensityConfig(
                density_bins=self.config.density_bins,
                l_bins=self.config.l_bins,
                forgetting=self.config.forgetting,
                band_px=self.config.band_px,
            ),
            contour_spacing_px=self.config.contour_spacing_px,
            roi_margin_px=self.config.roi_margin_px,
            band_px=self.config.band_px,
            density_level=self.config.density_level,
            threads=self.config.threads,
        )
        self._groups: list[Any] = []
        #: Problems of the camera workers (start failures, fall-backs), newest last.
        self.notes: list[str] = []
        self._pending_reasons: list[str] = []
        self._start_groups()
        self._limb_low = np.zeros(len(model.segments), bool)
        self._limb_last = np.full(len(model.segments), -10**9)
        neutral = model.initial_pose.theta if model.initial_pose is not None else np.zeros(model.tree.n_joints)
        self._neutral = np.array(neutral, dtype=np.float64)
        self.stepper = PoseStepper(
            model, self.constraint_sets, constraint_weight_scale=self.config.constraint_weight_scale,
            damping=self.config.damping, robust_scale=self.config.robust_scale,
            max_step=4 * self.config.max_step_m, backend=self.config.solver_backend,
            damping_mode=self.config.damping_mode,
        )
        start = initial_pose or model.initial_pose or model.tree.zero_pose()
        self.reset(start)
        self.counters: dict[str, int] = {
            'frames': 0, 'frames_lost': 0, 'frames_no_data': 0, 'bad_images': 0,
            'missing_camera': 0, 'wrong_size': 0, 'all_black': 0, 'recoveries': 0, 'limb_searches': 0,
            'worker_failures': 0,
        }

    # ----------------------------------------------------------------------------- camera groups
    def _start_groups(self) -> None:
        """Split the cameras between the worker processes and this process.

        Round robin, workers first, so this process (which also solves) gets the smaller share.
        If a worker cannot start, every camera runs in this process and the reason is reported
        with the next frame (``FrameResult.reasons``) and in :attr:`notes`.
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
        groups: list[Any] = []
        try:
            for share in shares[:n]:
                groups.append(CameraWorker(share, self.table, nseg, self._group_settings, self.config.blas_threads))
        except CameraWorkerError as err:
            for g in groups:
                g.close()
            groups, shares, n = [], [self.cameras], 0
            self.notes.append(f'{str(err).splitlines()[0]}; tracking every camera in the tracker process')
            self._pending_reasons.append(self.notes[-1])
        groups.append(LocalGroup(CameraGroup(shares[n], self.table, nseg, self._group_settings)))
        self._groups = groups

    def _fall_back(self, err: CameraWorkerError) -> str:
        """Move a failed worker's cameras into this process (their densities start afresh)."""
        self.counters['worker_failures'] += 1
        failed = [g for g in self._groups if isinstance(g, CameraWorker) and tuple(g.names) == err.names]
        for g in failed or [g for g in self._groups if isinstance(g, CameraWorker)]:
            g.close()
            self._groups.remove(g)
            self._groups.insert(0, LocalGroup(CameraGroup(
                [c for c in self.cameras if c.name in g.names], self.table, len(self.model.segments), self._group_settings)))
        first = str(err).splitlines()[0]
        self.notes.append(f'{first}; its cameras {list(err.names)} now run in the tracker process')
        return self.notes[-1]

    @property
    def group_cameras(self) -> list[list[str]]:
        """Camera names per group: one list per worker process, then this process's."""
        return [list(g.names) for g in self._groups]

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

    def _call(self, method: str, *args: Any, per_group: Sequence[tuple] | None = None) -> list[Any]:
        return call_all(self._groups, method, *args, per_group=per_group)

    # ----------------------------------------------------------------------------- state
    def reset(self, pose: Pose) -> None:
        """Restart from ``pose``: no velocity, densities re-estimated at the next frame."""
        self.pose = pose.copy()
        self.last_good = pose.copy()
        self._previous: Pose | None = None
        # Stamp (ns) of the frame self.pose was tracked in (None: unknown), for gap_level_ms.
        self._pose_stamp: int | None = None
        self._recovering = False
        self._frames_since_density = 0
        self._call('reset')

    @property
    def constraint_sets(self) -> list[ConstraintSet]:
        """The constraint sets used in the solve (after the config's switches)."""
        if not self.config.use_constraints:
            return []
        return [c for c in self.model.constraints if c.enabled and c.name not in self.config.disabled_constraints]

    def _predict(self) -> Pose:
        if self._recovering or not self.config.constant_velocity or self._previous is None:
            return self.pose.copy()
        prev, cur = self._previous, self.pose
        delta = cur.model2world @ np.linalg.inv(prev.model2world)
        # Constant velocity in pose space: root motion delta and joint-angle change once more.
        twist = log_se3(delta)
        m2w = exp_se3(twist) @ cur.model2world
        theta = cur.theta + (cur.theta - prev.theta)
        if self.config.clamp_joint_limits:
            theta = np.clip(theta, self.model.tree.lower, self.model.tree.upper)
        return Pose(m2w, theta)

    def _check_image(self, camera: Any, image: Any) -> tuple[npt.NDArray[np.uint8] | None, str]:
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
        if int(img.max(initial=0)) <= BLACK_LEVEL:
            return None, 'all_black'
        return np.ascontiguousarray(img), ''

    # ----------------------------------------------------------------------------- frame
    def process(self, frame_set: Mapping[str, Any], stamp_ns: int = 0) -> FrameResult:
        """Track one multi-camera frame set.

        Args:
            frame_set: camera name -> RGB image, shape (height, width, 3) uint8 (gray (H, W) and
                float images in [0, 1] are accepted); missing or None entries are allowed.
            stamp_ns: the frame set's stamp (ns).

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
            else:
                images[cam.name] = img
        extra = sorted(set(frame_set) - {c.name for c in self.cameras})
        if extra:
            reasons.append(f'ignored unknown cameras {extra}')

        pose = self._predict()
        recovering = self._recovering
        gap = self._pose_stamp is not None and cfg.gap_level_ms > 0 and stamp_ns - self._pose_stamp > cfg.gap_level_ms * 1e6
        levels = cfg.pyramid_levels + (1 if recovering or gap else 0)
        search_scale = cfg.recovery_search_scale if recovering else 1.0
        force_cfg = ForceConfig(
            search_samples=max(1, int(round(cfg.search_samples * search_scale))),
            sample_step_px=cfg.sample_step_px,
        )
        csets = self.constraint_sets

        if not images:
            self.counters['frames_no_data'] += 1
            reasons.append('no usable camera image')
            return self._result(stamp_ns, pose, False, 0, 0.0, 0.0, True, recovering, (), missing, reasons, 0, timings, t_start, keep_state=True)

        # A worker that fails moves its cameras into this process and the frame is tracked again
        # from the same prediction; every fall-back removes a worker, so this loop ends.
        while True:
            try:
                return self._track(pose, images, levels, search_scale, force_cfg, recovering, csets,
                                   reasons, missing, stamp_ns, timings, t_start)
            except CameraWorkerError as err:
                if not any(isinstance(g, CameraWorker) for g in self._groups):
                    raise
                reasons.append(self._fall_back(err))

    def _track(self, pose, images, levels, search_scale, force_cfg, recovering, csets, reasons, missing,
               stamp_ns, timings, t_start) -> FrameResult:
        """Steps 3-5 of the module docstring for one frame set with at least one usable image."""
        cfg = self.config
        tree = self.model.tree
        # Per-frame crop around the predicted silhouette, aligned to the coarsest level.
        t0 = time.perf_counter()
        seg2world = tree.segment_transforms(pose)
        prepared = self._call('prepare', per_group=[
            ({n: images[n] for n in g.names if n in images}, seg2world, levels, search_scale) for g in self._groups])
        views: list[str] = []
        for names, why in prepared:
            views += names
            reasons += why
        views = [c.name for c in self.cameras if c.name in views]
        timings['prepare'] += (time.perf_counter() - t0) * 1e3

        self.stepper.reset()
        # Temporal prior: three points per segment pulled (weakly, robustly) to the prediction;
        # it keeps weakly observed freedoms (the knee swivel with the foot on the pedal) in place.
        prior_targets = tree.transform_points(pose, self._prior_segments, self._prior_points)
        ctx = _Refine(force_cfg, prior_targets, timings)
        pose, total_iters, converged, last_forces = self._refine(pose, ctx, range(levels - 1, -1, -1))
        if cfg.limb_search:
            t0 = time.perf_counter()
            found = self._limb_search(pose, ctx, last_forces)
            timings['limb_search'] = (time.perf_counter() - t0) * 1e3
            if found is not None:
                # Keep the hypothesis only if, refined, its contour agrees better overall.
                before = self._overall_agreement(last_forces)
                cand = self._refine(found[0], ctx, [0])
                total_iters += cand[1]
                if self._overall_agreement(cand[3]) > before:
                    reasons.append(f'limb search moved {found[1]}')
                    self.counters['limb_searches'] += 1
                    pose, _, converged, last_forces = cand

        # Confidence from the final silhouettes.
        t0 = time.perf_counter()
        agree, count, resid = 0.0, 0, 0.0
        for fc in last_forces.values():
            if fc.n == 0:
                continue
            agree += float(np.sum(self._agreement(fc)))
            count += fc.n
            resid += float(np.sum(np.abs(fc.shift)))
        dists = self.model.constraint_distances(pose)
        used = [c.name for c in csets]
        worst = max((float(np.max(dists[n])) for n in used if dists[n].size), default=0.0)
        conf = (agree / count if count else 0.0) * float(np.exp(-worst / cfg.constraint_tolerance_m))
        lost = conf < cfg.confidence_threshold
        if lost:
            reasons.append(f'low confidence {conf:.2f} < {cfg.confidence_threshold:.2f}')
        elif self._recovering:
            self.counters['recoveries'] += 1
        self._frames_since_density += 1
        if not lost and self._frames_since_density >= cfg.density_interval:
            self._frames_since_density = 0
            # Adapt the densities to the final segmentation (at density_level: 4x fewer pixels
            # per level, and colour statistics need no sub-pixel accuracy).
            trusted = self._segment_agreement(last_forces) >= cfg.limb_agreement
            self._call('update_densities', tree.segment_transforms(pose), trusted)
        timings['densities'] += (time.perf_counter() - t0) * 1e3
        resid_px = resid / count if count else 0.0
        return self._result(stamp_ns, pose, converged, total_iters, resid_px, conf, lost, recovering,
                            tuple(views), missing, reasons, count, timings, t_start, levels=levels)

    def _refine(self, pose: Pose, ctx: _Refine, levels: Any) -> tuple:
        """The force / solve iterations over the given pyramid levels (coarse first).

        Returns:
            ``(pose, iterations, converged, forces by camera at the last iteration)``.
        """
        cfg = self.config
        force_cfg, prior_targets, timings = ctx.force_cfg, ctx.prior_targets, ctx.timings
        total_iters = 0
        converged = False
        last_forces: dict[str, ContourForces] = {}
        for lev in levels:
            changes: list[float] = []
            converged = False
            for it in range(cfg.iterations):
                # Re-render the silhouettes every `silhouette_every` iterations; in between, the
                # same contour generators are re-projected at the new pose (their normals kept):
                # contour generators move little within one frame's iterations.
                render = it % cfg.silhouette_every == 0
                seg2world = self.model.tree.segment_transforms(pose)
                per_camera: list[CameraForces] = [cf for group in self._call('forces', lev, seg2world, render, force_cfg)
                                                  for cf in group]
                segs, refs, ns, ms, ws = [], [], [], [], []
                last_forces = {}
                for cf in per_camera:
                    timings['silhouette'] += cf.silhouette_ms
                    timings['forces'] += cf.forces_ms
                    if cf.forces is None:
                        continue
                    fc = cf.forces
                    last_forces[cf.name] = fc
                    segs.append(fc.segments)
                    refs.append(fc.ref_points)
                    ns.append(cf.n)
                    ms.append(cf.m)
                    ws.append(fc.weights)
                if not segs:
                    break
                t0 = time.perf_counter()
                corr = Correspondences(np.concatenate(segs), np.concatenate(refs), np.concatenate(ns), np.concatenate(ms), np.concatenate(ws))
                # The image term is a weighted mean over all cameras' correspondences, so the
                # constraint weights mean the same for 1 or 7 cameras and any resolution.
                prior = None
                if cfg.prior_weight > 0:
                    w = cfg.prior_weight * float(corr.weights.sum()) / self._prior_points.shape[0]
                    prior = (self._prior_segments, self._prior_points, prior_targets,
                             np.full(self._prior_points.shape[0], w))
                stepped, _ = self.stepper.step(pose, corr, prior)
                if DEBUG:
                    print(lev, self.stepper.last_accepted, self.stepper.last_status, self.stepper._lam)
                new_pose, change = self._apply(pose, stepped)
                timings['solve'] += (time.perf_counter() - t0) * 1e3
                pose = new_pose
                total_iters += 1
                changes.append(change)
                # Paper: stop when the average pose change over (up to) three iterations is
                # below epsilon; we require the three (min_iterations) before testing.
                if len(changes) >= cfg.min_iterations and np.mean(changes[-3:]) < cfg.epsilon:
                    converged = True
                    break

        return pose, total_iters, converged, last_forces

    def _contour_agreement(self, forces: Mapping[str, ContourForces]) -> tuple[FloatArray, FloatArray]:
        """Per segment: agreeing contour samples (small shift, confident) and all its samples."""
        nseg = len(self.model.segments)
        agree = np.zeros(nseg)
        count = np.zeros(nseg)
        for fc in forces.values():
            if fc.n == 0:
                continue
            ok = (np.abs(fc.shift) <= 1.5) & (fc.weights > 0.5)
            agree += np.bincount(fc.segments, weights=ok.astype(float), minlength=nseg)
            count += np.bincount(fc.segments, minlength=nseg)
        return agree, count

    def _segment_agreement(self, forces: Mapping[str, ContourForces]) -> FloatArray:
        """Per segment: fraction of its contour samples that agree (1 with too few samples)."""
        agree, count = self._contour_agreement(forces)
        return np.where(count >= self.config.limb_min_samples, agree / np.maximum(count, 1), 1.0)

    @staticmethod
    def _overall_agreement(forces: Mapping[str, ContourForces]) -> float:
        """Fraction of all contour samples whose force is decided and within 1.5 px."""
        agree = count = 0
        for fc in forces.values():
            agree += int(np.count_nonzero((np.abs(fc.shift) <= 1.5) & (fc.weights > 0.5)))
            count += fc.n
        return agree / count if count else 0.0

    def _region_energy(self, pose: Pose, ctx: _Refine) -> float:
        """Sum over the model's pixels in all cameras of ``log p1_s - log p2_s`` (clipped).

        ``s`` is the segment covering the pixel (per-segment densities, as the forces use). Up to a
        constant this is minus the energy of paper eq. 8, so larger is better.
        """
        return float(sum(self._call('region_energy', self.model.tree.segment_transforms(pose))))

    def _limb_search(self, pose: Pose, ctx: _Refine, forces: Mapping[str, ContourForces]) -> tuple[Pose, str] | None:
        """Wider search for limbs whose contour disagrees with the image (the recovery of a limb).

        Segments (with joints) whose contour-sample agreement is below ``limb_agreement`` get a
        coordinate search over their own and their parent's joints (``+-limb_search_deltas`` rad);
        a hypothesis is kept if it raises the region energy by more than ``limb_energy_gain`` of
        the limb's contour length. Returns the new pose and a description, or None.
        """
        cfg = self.config
        tree = self.model.tree
        agree, count = self._contour_agreement(forces)
        frac = np.where(count >= cfg.limb_min_samples, agree / np.maximum(count, 1), 1.0)
        # A limb hidden inside the body's silhouette (e.g. a forearm folded onto the upper arm)
        # has no contour and hence no force: every `limb_hidden_interval` frames, segments with
        # too few samples are searched too (most often legitimately occluded: then no hypothesis
        # gains enough energy and nothing moves).
        if cfg.limb_hidden_interval and self.counters['frames'] % cfg.limb_hidden_interval == 0:
            frac = np.where(count < cfg.limb_min_samples, 0.0, frac)
        frac[0] = 1.0
        low = frac < cfg.limb_agreement
        # Hysteresis: a segment is searched when its agreement drops, then again only every
        # limb_retry_interval frames while it stays low (some segments disagree chronically,
        # e.g. a hand on the handlebar, where searching every frame only costs time).
        frame = self.counters['frames']
        due = low & (~self._limb_low | (frame - self._limb_last >= cfg.limb_retry_interval))
        self._limb_low = low
        candidates = [s for s in np.argsort(frac) if due[s] and tree.segment_joints[s]]
        for c in candidates[: cfg.limb_search_max_segments]:
            self._limb_last[c] = frame
        if not candidates:
            return None
        best_pose, base = pose, self._region_energy(pose, ctx)
        moved = []
        searched: set[int] = set()
        for s in candidates[: cfg.limb_search_max_segments]:
            # The joints of the segment and of up to limb_chain_depth - 1 ancestors, proximal
            # first: a hand that disagrees is often wrong because its shoulder is.
            chain, cur = [], s
            while cur > 0 and len(chain) < cfg.limb_chain_depth:
                chain.insert(0, cur)
                cur = tree.parents[cur]
            if any(c in searched for c in chain):
                continue
            searched.update(chain)
            joints = [j for c in chain for j in tree.segment_joints[c]]
            gain_needed = cfg.limb_energy_gain * max(count[s], 1.0)
            # Coordinate search from the current angles and from the whole chain at the model's
            # neutral angles (several coupled joints can be wrong at once, e.g. a folded, axially
            # twisted arm, which one-joint moves from the current angles cannot undo); the better
            # end point wins. The region energy is sharply peaked, so the neutral start is judged
            # after its search, not before.
            reset = best_pose.theta.copy()
            reset[joints] = np.clip(self._neutral[joints], tree.lower[joints], tree.upper[joints])
            reset_pose = Pose(best_pose.model2world, reset)
            runs = []
            for start, e0, label in ((best_pose, base, []), (reset_pose, self._region_energy(reset_pose, ctx),
                                                             [f'{tree.segment_names[s]} chain reset'])):
                cur_pose, cur_e, cur_moved = start, e0, list(label)
                for j in joints:
                    trial_best = None
                    values = [cur_pose.theta[j] + sign * d for d in cfg.limb_search_deltas for sign in (-1.0, 1.0)]
                    values.append(self._neutral[j])
                    for value in values:
                        theta = cur_pose.theta.copy()
                        theta[j] = np.clip(value, tree.lower[j], tree.upper[j])
                        if abs(theta[j] - cur_pose.theta[j]) < 1e-3:
                            continue
                        trial = Pose(cur_pose.model2world, theta)
                        e = self._region_energy(trial, ctx)
                        if e > cur_e + gain_needed and (trial_best is None or e > trial_best[1]):
                            trial_best = (trial, e)
                    if trial_best is not None:
                        cur_pose, cur_e = trial_best
                        cur_moved.append(tree.joint_names[j])
                runs.append((cur_e, cur_pose, cur_moved))
            e_best, p_best, m_best = max(runs, key=lambda r: r[0])
            if e_best > base + gain_needed and m_best:
                best_pose, base = p_best, e_best
                moved += m_best
        if not moved:
            return None
        return best_pose, ', '.join(moved)

    @staticmethod
    def _agreement(fc: ContourForces) -> npt.NDArray[np.bool_]:
        """Per-sample agreement: the contour split is within 1.5 px and the evidence is decided."""
        return (np.abs(fc.shift) <= 1.5) & (fc.weights > 0.5)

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

    def _result(self, stamp_ns, pose, converged, iters, resid, conf, lost, recovering, used, missing,
                reasons, count, timings, t_start, keep_state=False, levels=0) -> FrameResult:
        if lost:
            self.counters['frames_lost'] += 0 if keep_state else 1
        if not keep_state:
            if lost:
                # Recovery path: restart from the last good pose, no velocity, wider search.
                self._recovering = True
                self._previous = None
                self.pose = self.last_good.copy()
            else:
                self._recovering = False
                self._previous = self.pose
                self.pose = pose.copy()
                self._pose_stamp = int(stamp_ns)
                self.last_good = pose.copy()
        timings = dict(timings)
        timings['total'] = (time.perf_counter() - t_start) * 1e3
        dists = self.model.constraint_distances(pose)
        return FrameResult(
            stamp_ns=int(stamp_ns),
            pose=pose.copy(),
            joint_names=self.model.joint_names,
            joint_angles=np.array(pose.theta, dtype=np.float64),
            segment_frames=self.model.tree.segment_frames(pose),
            converged=bool(converged),
            iterations=int(iters),
            data_residual_px=float(resid),
            constraint_distances_mm={k: float(np.mean(v)) * 1e3 for k, v in dists.items()},
            confidence=float(conf),
            lost=bool(lost),
            recovering=bool(recovering),
            levels=int(levels),
            cameras_used=tuple(used),
            cameras_missing=tuple(missing),
            reasons=tuple(reasons),
            n_correspondences=int(count),
            timings_ms=timings,
        )
