"""A simulated keypoint detector for synthetic bags: ground-truth projections with stated errors.

For every camera and frame set the model points of the keypoint map (:mod:`.mapping`) at the
bag's ground-truth pose are projected into the camera (with its distortion), then, each drawn
independently with the stated rates from a generator seeded by ``(seed, frame, camera index)``
(so a frame's detections do not depend on which other frames were asked for):

* Gaussian pixel noise of ``noise_px`` per coordinate; confidence uniform in [0.6, 1];
* *dropouts*: a keypoint not found (NaN, confidence 0) with ``dropout_rate``;
* *outliers*: a keypoint anywhere in the image, confidence uniform in [0.3, 0.9], with ``outlier_rate``;
* *left/right swaps*: the whole person mirrored (every left keypoint reported as right and back)
  in one camera with ``swap_rate``;
* an optional *distractor*: a second person, the true pose moved by ``distractor_offset_m``,
  listed before or after the true one at random.

Keypoints behind the camera or outside the image are not found. Self-occlusion is not simulated
(a detector reports a hidden joint with a guess and usually a lower confidence).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model

from .errors import KeypointError
from .mapping import KeypointMap
from .sets import KeypointSet

__all__ = ['SimulatedConfig', 'SimulatedDetector']

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SimulatedConfig:
    """Error rates of the simulated detector.

    Attributes:
        noise_px: standard deviation of the pixel noise per coordinate (px).
        dropout_rate: probability that a keypoint is not found.
        outlier_rate: probability that a keypoint is reported anywhere in the image.
        swap_rate: probability that a camera reports the person left/right mirrored in a frame.
        distractor_offset_m: world offset (m) of a second person (the true pose moved), or None.
        seed: seed of the generator.
    """

    noise_px: float = 2.0
    dropout_rate: float = 0.05
    outlier_rate: float = 0.02
    swap_rate: float = 0.02
    distractor_offset_m: tuple[float, float, float] | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.noise_px >= 0:
            raise KeypointError(f'simulated detector: noise_px = {self.noise_px!r} must be >= 0')
        for name in ('dropout_rate', 'outlier_rate', 'swap_rate'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise KeypointError(f'simulated detector: {name} = {value!r} must be in [0, 1]')


class SimulatedDetector:
    """Simulated detections of one synthetic run.

    Args:
        model: the model of the ground truth.
        cameras: the rig's cameras.
        truth: ground-truth poses by stamp (ns); a frame set gets the pose of the nearest stamp.
        keypoint_map: which model point each keypoint is.
        config: error rates and seed.
    """

    def __init__(self, model: Model, cameras: Sequence, truth: Mapping[int, Pose], keypoint_map: KeypointMap,
                 config: SimulatedConfig | None = None) -> None:
        if not truth:
            raise KeypointError('simulated detector: no ground-truth poses')
        self.model = model
        self.cameras = {c.name: c for c in cameras}
        self._index = {c.name: i for i, c in enumerate(cameras)}
        self.truth = dict(truth)
        self._stamps = np.array(sorted(self.truth), dtype=np.int64)
        self.keypoint_map = keypoint_map
        self.config = config or SimulatedConfig()
        self._perm = keypoint_map.keypoint_set.swap_permutation()

    @property
    def keypoint_set(self) -> KeypointSet:
        return self.keypoint_map.keypoint_set

    def truth_at(self, stamp_ns: int) -> Pose:
        """The ground-truth pose nearest ``stamp_ns``."""
        i = int(np.clip(np.searchsorted(self._stamps, stamp_ns), 1, len(self._stamps) - 1)) if len(self._stamps) > 1 else 0
        if i and abs(self._stamps[i - 1] - stamp_ns) <= abs(self._stamps[i] - stamp_ns):
            i -= 1
        return self.truth[int(self._stamps[i])]

    def _project(self, camera, pose: Pose) -> FloatArray:
        kset = self.keypoint_map.keypoint_set
        out = np.full((len(kset), 3), np.nan)
        px = camera.project(self.keypoint_map.world_points(self.model, pose))
        seen = np.isfinite(px).all(axis=1) & camera.in_image(px)
        rows = self.keypoint_map.indices
        out[rows, :2] = np.where(seen[:, None], px, np.nan)
        out[rows, 2] = np.where(seen, 1.0, 0.0)
        out[np.isnan(out[:, 2]), 2] = 0.0
        return out

    def _perturb(self, clean: FloatArray, camera, rng: np.random.Generator) -> FloatArray:
        cfg = self.config
        k = clean.shape[0]
        kp = clean.copy()
        kp[:, :2] += rng.normal(0.0, cfg.noise_px, (k, 2))
        kp[:, 2] = np.where(kp[:, 2] > 0, rng.uniform(0.6, 1.0, k), 0.0)
        outlier = rng.random(k) < cfg.outlier_rate
        kp[outlier, 0] = rng.uniform(0, camera.width, int(outlier.sum()))
        kp[outlier, 1] = rng.uniform(0, camera.height, int(outlier.sum()))
        kp[outlier, 2] = rng.uniform(0.3, 0.9, int(outlier.sum()))
        dropped = (rng.random(k) < cfg.dropout_rate) | ((clean[:, 2] <= 0) & ~outlier)
        kp[dropped, :2] = np.nan
        kp[dropped, 2] = 0.0
        if rng.random() < cfg.swap_rate:
            kp = kp[self._perm]
        return kp

    def people(self, camera: str, frame: int, stamp_ns: int = 0, image: object = None) -> FloatArray:
        """The simulated people of one camera and frame set, shape (P, K, 3) (P is 1, or 2 with a distractor)."""
        cam = self.cameras.get(camera)
        if cam is None:
            msg = f'simulated detector: no camera {camera!r} (rig has {sorted(self.cameras)})'
            raise KeypointError(msg)
        rng = np.random.default_rng([self.config.seed, int(frame), self._index[camera]])
        pose = self.truth_at(stamp_ns)
        people = [self._perturb(self._project(cam, pose), cam, rng)]
        if self.config.distractor_offset_m is not None:
            moved = pose.model2world.copy()
            moved[:3, 3] += np.asarray(self.config.distractor_offset_m, dtype=np.float64)
            other = self._perturb(self._project(cam, Pose(moved, pose.theta)), cam, rng)
            people.insert(int(rng.integers(0, 2)), other)
        out = np.stack(people)
        return out[np.isfinite(out[:, :, 0]).any(axis=1)]
