"""BlazePose-33 2D keypoints from MediaPipe's pose models, offline on CPU.

The two TFLite models of MediaPipe's pose solution (``pose_detection.tflite``, a person
detector, and ``pose_landmark_full.tflite``, 39 landmarks in a 256 x 256 crop; Apache-2.0)
run through ``ai-edge-litert``'s interpreter; the pre- and post-processing of MediaPipe's
graphs (``pose_detection_cpu``, ``pose_detection_to_roi``, ``pose_landmark_by_roi_cpu``,
``tensors_to_pose_landmarks_and_segmentation``, ``pose_landmarks_to_roi``) is written here
with numpy and OpenCV. The values (anchor options, thresholds, ROI margins) are those of
the graph the wheel ships, ``mediapipe/modules/pose_landmark/pose_landmark_cpu.binarypb``
with its subgraphs expanded (the wheel has no ``.pbtxt``; mediapipe's repository has the
same values in ``mediapipe/modules/pose_detection/pose_detection_cpu.pbtxt`` and
``mediapipe/modules/pose_landmark/*.pbtxt``, except that the 0.10.14 graph uses a margin of
1.25, not 1.5, for the ROI from landmarks):

1. detector: the image letterboxed to 224 x 224 (values -1..1), 2254 SSD anchors, the
   best-scoring box with its 4 keypoints (0 mid-hip, 1 a point giving body size and
   rotation) after weighted non-maximum suppression;
2. region of interest: a square centred on keypoint 0, side ``2 |k1 - k0| * 1.25``, rotated
   so that ``k0 -> k1`` points up in the crop;
3. landmarks: the ROI warped to 256 x 256 (values 0..1), 39 x 5 outputs ``x y z visibility
   presence`` (sigmoid on the last two), the first 33 are BlazePose-33, refined with the
   64 x 64 heatmaps and mapped back to the image;
4. tracking: landmarks 33 (mid-hip) and 34 (size/rotation point), smoothed by MediaPipe's
   one-euro filter, give the next frame's ROI the same way (scale 1.25), so the detector runs only on the first frame and when tracking is lost
   (pose presence below ``min_presence``).

Pixel convention of every coordinate, in and out: OpenCV's, the centre of the top-left pixel
is ``(0, 0)``; ``u`` to the right, ``v`` down. MediaPipe's warps (``cv2.warpPerspective`` from
the ROI's corners to the tensor's corners) treat its coordinates the same way, so the crops
here are MediaPipe's pixel for pixel and ``u = x * W`` of MediaPipe's normalised ``x``.

"Left" is the subject's left (MediaPipe's convention): for a person facing the camera,
``left_shoulder`` is on the image's right.

The model files are installed by ``make blazepose`` (part of ``make venv``) from the
``mediapipe==0.10.14`` wheel into :func:`default_model_dir`; nothing is downloaded here.
"""

from __future__ import annotations

import hashlib
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.keypoints.errors import KeypointError
from constrained_mocap_ros.keypoints.sets import keypoint_set

__all__ = [
    'BLAZEPOSE33_NAMES',
    'BLAZEPOSE33_SIDES',
    'BLAZEPOSE33_SKELETON',
    'MAKE_TARGET',
    'MODEL_FILES',
    'POSE_DETECTION_ANCHORS',
    'AnchorOptions',
    'BlazePoseConfig',
    'BlazePoseDetector',
    'PersonDetection',
    'Roi',
    'crop_to_image_affine',
    'default_model_dir',
    'install_models_from_wheel',
    'roi_from_alignment_points',
    'ssd_anchors',
    'verify_model_file',
]

#: MediaPipe's landmark order, the one list of :mod:`.sets`.
BLAZEPOSE33_NAMES: tuple[str, ...] = keypoint_set('blazepose33').names

# 'L', 'R' or 'C' (centre: the nose) per keypoint, the subject's side.
BLAZEPOSE33_SIDES: tuple[str, ...] = tuple(
    'L' if name.startswith('left') or name == 'mouth_left'
    else 'R' if name.startswith('right') or name == 'mouth_right'
    else 'C'
    for name in BLAZEPOSE33_NAMES
)  # fmt: skip

# Index pairs of MediaPipe's pose connections (the body, hands and feet).
BLAZEPOSE33_SKELETON: tuple[tuple[int, int], ...] = (
    (0, 1), (1, 2), (2, 3), (3, 7), (0, 4), (4, 5), (5, 6), (6, 8), (9, 10),
    (11, 12), (11, 13), (13, 15), (15, 17), (15, 19), (15, 21), (17, 19),
    (12, 14), (14, 16), (16, 18), (16, 20), (16, 22), (18, 20),
    (11, 23), (12, 24), (23, 24), (23, 25), (24, 26), (25, 27), (26, 28),
    (27, 29), (28, 30), (29, 31), (30, 32), (27, 31), (28, 32),
)  # fmt: skip

# File name -> SHA-256 of the models inside the mediapipe==0.10.14 wheel.
MODEL_FILES: dict[str, str] = {
    'pose_detection.tflite': '9ba9dd3d42efaaba86b4ff0122b06f29c4122e756b329d89dca1e297fd8f866c',
    'pose_landmark_full.tflite': 'e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f',
}
DETECTOR_FILE = 'pose_detection.tflite'
LANDMARK_FILE = 'pose_landmark_full.tflite'
MAKE_TARGET = 'make blazepose'

DETECTOR_INPUT_SIZE = 224
LANDMARK_INPUT_SIZE = 256
NUM_LANDMARKS = 39  # 33 BlazePose landmarks + 2 auxiliary (ROI) + 4 unused
NUM_KEYPOINTS = 33
AUX_CENTER, AUX_SCALE = 33, 34  # mid-hip and the size/rotation point
# Detector output: per anchor x y w h, then 4 keypoints x y (224-pixel offsets from the anchor).
DETECTOR_NUM_COORDS = 12
DETECTOR_NUM_KEYPOINTS = 4
SCORE_CLIP = 100.0  # logits clipped before the sigmoid (TensorsToDetections' score_clipping_thresh)


def default_model_dir() -> Path:
    """Where ``make blazepose`` installs the model files: ``<venv>/share/.../models/blazepose``."""
    return Path(sys.prefix) / 'share' / 'constrained_mocap_ros' / 'models' / 'blazepose'


def verify_model_file(path: Path) -> None:
    """Check that ``path`` is the model file MediaPipe 0.10.14 ships.

    Args:
        path: A file whose name is a key of :data:`MODEL_FILES`.

    Raises:
        KeypointError: the file is missing or its SHA-256 is not the expected one.
    """
    expected = MODEL_FILES[path.name]
    if not path.is_file():
        msg = f'BlazePose model file {path} not found; install it with `{MAKE_TARGET}`'
        raise KeypointError(msg)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    if digest != expected:
        msg = (
            f'BlazePose model file {path}: SHA-256 {digest} is not the one of mediapipe 0.10.14 '
            f'({expected}); reinstall it with `{MAKE_TARGET}`'
        )
        raise KeypointError(msg)


# Where the model files and the licence sit inside the mediapipe==0.10.14 wheel.
WHEEL_MEMBERS: dict[str, str] = {
    DETECTOR_FILE: 'mediapipe/modules/pose_detection/pose_detection.tflite',
    LANDMARK_FILE: 'mediapipe/modules/pose_landmark/pose_landmark_full.tflite',
}
WHEEL_LICENSE = 'mediapipe-0.10.14.dist-info/LICENSE'
LICENSE_NOTE = """The two model files here come unchanged from the mediapipe==0.10.14 wheel on PyPI
(mediapipe/modules/pose_detection/pose_detection.tflite and
mediapipe/modules/pose_landmark/pose_landmark_full.tflite), Copyright Google LLC, under the
Apache License 2.0; the licence text of the wheel is LICENSE.mediapipe next to this file.
Model card: BlazePose GHUM 3D (MediaPipe). Installed by `make blazepose` of constrained_mocap_ros.
"""


def install_models_from_wheel(wheel: Path | str, model_dir: Path | str) -> list[Path]:
    """Unpack the two model files and the licence from the mediapipe 0.10.14 wheel.

    Args:
        wheel: Path of ``mediapipe-0.10.14-*.whl`` (any platform: the models are the same).
        model_dir: Directory to write ``pose_detection.tflite``, ``pose_landmark_full.tflite``,
            ``LICENSE.mediapipe`` and ``NOTICE.txt`` into (created).

    Returns:
        The paths written.

    Raises:
        KeypointError: the wheel is missing, not a zip file, lacks a member, or a model's
            SHA-256 is not the expected one.
    """
    import zipfile

    wheel, model_dir = Path(wheel), Path(model_dir)
    model_dir.mkdir(parents=True, exist_ok=True)
    written = []
    try:
        with zipfile.ZipFile(wheel) as archive:
            for name, member in (*WHEEL_MEMBERS.items(), ('LICENSE.mediapipe', WHEEL_LICENSE)):
                try:
                    data = archive.read(member)
                except KeyError as err:
                    msg = f'{wheel}: no {member} (expected the mediapipe==0.10.14 wheel)'
                    raise KeypointError(msg) from err
                target = model_dir / name
                partial = target.with_suffix(target.suffix + '.part')
                partial.write_bytes(data)
                partial.replace(target)
                if name in MODEL_FILES:
                    verify_model_file(target)
                written.append(target)
    except (OSError, zipfile.BadZipFile) as err:
        msg = f'{wheel}: cannot read the wheel ({err})'
        raise KeypointError(msg) from err
    notice = model_dir / 'NOTICE.txt'
    notice.write_text(LICENSE_NOTE, encoding='utf-8')
    written.append(notice)
    return written


# --------------------------------------------------------------------------- anchors


@dataclass(frozen=True)
class AnchorOptions:
    """Options of MediaPipe's ``SsdAnchorsCalculator`` (names as in its proto).

    Attributes:
        num_layers: Number of output feature maps.
        min_scale: Anchor scale of the first layer, relative to the input size.
        max_scale: Anchor scale of the last layer.
        input_size_height: Model input height in px.
        input_size_width: Model input width in px.
        anchor_offset_x: Anchor centre inside its cell, 0..1.
        anchor_offset_y: Anchor centre inside its cell, 0..1.
        strides: Stride in px of each layer's feature map, shape ``(num_layers,)``.
        aspect_ratios: Aspect ratios of the anchors per cell.
        fixed_anchor_size: Anchors of width and height 1 (the model regresses sizes).
        reduce_boxes_in_lowest_layer: Three fixed boxes in layer 0 (not used by BlazePose).
        interpolated_scale_aspect_ratio: Aspect ratio of the extra anchor of scale
            ``sqrt(scale_i * scale_i+1)``; 0 for none.
    """

    num_layers: int
    min_scale: float
    max_scale: float
    input_size_height: int
    input_size_width: int
    anchor_offset_x: float
    anchor_offset_y: float
    strides: tuple[int, ...]
    aspect_ratios: tuple[float, ...]
    fixed_anchor_size: bool
    reduce_boxes_in_lowest_layer: bool = False
    interpolated_scale_aspect_ratio: float = 1.0


# From mediapipe/modules/pose_detection/pose_detection_cpu.pbtxt (0.10.14).
POSE_DETECTION_ANCHORS = AnchorOptions(
    num_layers=5,
    min_scale=0.1484375,
    max_scale=0.75,
    input_size_height=DETECTOR_INPUT_SIZE,
    input_size_width=DETECTOR_INPUT_SIZE,
    anchor_offset_x=0.5,
    anchor_offset_y=0.5,
    strides=(8, 16, 32, 32, 32),
    aspect_ratios=(1.0,),
    fixed_anchor_size=True,
)


def _anchor_scale(options: AnchorOptions, layer: int) -> float:
    if options.num_layers == 1:
        return (options.min_scale + options.max_scale) / 2.0
    return options.min_scale + (options.max_scale - options.min_scale) * layer / (options.num_layers - 1)


def ssd_anchors(options: AnchorOptions = POSE_DETECTION_ANCHORS) -> npt.NDArray[np.float64]:
    """Generate SSD anchors the way MediaPipe's ``SsdAnchorsCalculator`` does.

    Consecutive layers of equal stride share one feature map; each cell gets one anchor per
    aspect ratio and scale of those layers (plus the interpolated-scale anchor), in the
    order the model's outputs use.

    Args:
        options: The anchor options; default those of BlazePose's detector.

    Returns:
        Anchors, shape ``(N, 4)``: ``x_center y_center width height``, normalised to 0..1
        of the input size (width = height = 1 with ``fixed_anchor_size``).
    """
    blocks = []
    layer = 0
    while layer < options.num_layers:
        heights, widths = [], []
        last = layer
        while last < options.num_layers and options.strides[last] == options.strides[layer]:
            scale = _anchor_scale(options, last)
            if last == 0 and options.reduce_boxes_in_lowest_layer:
                pairs = [(1.0, 0.1), (2.0, scale), (0.5, scale)]
            else:
                pairs = [(ratio, scale) for ratio in options.aspect_ratios]
                if options.interpolated_scale_aspect_ratio > 0.0:
                    next_scale = (
                        1.0 if last == options.num_layers - 1 else _anchor_scale(options, last + 1)
                    )
                    pairs.append((options.interpolated_scale_aspect_ratio, math.sqrt(scale * next_scale)))
            for ratio, anchor_scale in pairs:
                heights.append(anchor_scale / math.sqrt(ratio))
                widths.append(anchor_scale * math.sqrt(ratio))
            last += 1
        stride = options.strides[layer]
        rows = math.ceil(options.input_size_height / stride)
        cols = math.ceil(options.input_size_width / stride)
        y, x = np.mgrid[0:rows, 0:cols]
        per_cell = len(heights)
        x_center = np.repeat(((x + options.anchor_offset_x) / cols).ravel(), per_cell)
        y_center = np.repeat(((y + options.anchor_offset_y) / rows).ravel(), per_cell)
        if options.fixed_anchor_size:
            width = np.ones_like(x_center)
            height = np.ones_like(x_center)
        else:
            width = np.tile(widths, rows * cols)
            height = np.tile(heights, rows * cols)
        blocks.append(np.stack([x_center, y_center, width, height], axis=1))
        layer = last
    return np.concatenate(blocks, axis=0)


# --------------------------------------------------------------------------- geometry


class Roi(NamedTuple):
    """A square, rotated region of interest in the image.

    Attributes:
        center: Centre in px, shape ``(2,)``.
        size: Side length in px.
        rotation: Angle in rad by which the crop's axes are turned clockwise in the image
            (y down); 0 is an upright crop.
    """

    center: npt.NDArray[np.float64]
    size: float
    rotation: float


class PersonDetection(NamedTuple):
    """The detector's best person.

    Attributes:
        score: Detection score 0..1.
        face_box: Face box ``x_min y_min x_max y_max`` in px, shape ``(4,)``.
        keypoints: The detector's 4 keypoints in px, shape ``(4, 2)``:
            mid-hip, full-body size/rotation point, mid-shoulder, upper-body point.
    """

    score: float
    face_box: npt.NDArray[np.float64]
    keypoints: npt.NDArray[np.float64]


def roi_from_alignment_points(
    center: npt.ArrayLike, scale_point: npt.ArrayLike, scale: float
) -> Roi:
    """The ROI MediaPipe's ``AlignmentPointsRectsCalculator`` + ``RectTransformation`` give.

    Args:
        center: Centre point in px, shape ``(2,)`` (mid-hip).
        scale_point: Point at half the box size from the centre whose direction is the
            body's "up", shape ``(2,)``.
        scale: Margin factor applied to the side (1.25 in MediaPipe 0.10.14).

    Returns:
        A square ROI of side ``2 |scale_point - center| * scale`` centred on ``center``,
        rotated so that ``center -> scale_point`` points up in the crop.
    """
    c = np.asarray(center, dtype=np.float64)
    s = np.asarray(scale_point, dtype=np.float64)
    dx, dy = s - c
    size = 2.0 * math.hypot(dx, dy) * scale
    # Target angle 90 deg: the rotation that turns the centre->scale vector to straight up.
    rotation = math.pi / 2.0 - math.atan2(-dy, dx)
    rotation = (rotation + math.pi) % (2.0 * math.pi) - math.pi
    return Roi(c, size, rotation)


def crop_to_image_affine(roi: Roi, crop_size: int) -> npt.NDArray[np.float64]:
    """The affine map from crop pixels to image pixels for a ``crop_size`` square crop of ``roi``.

    The ROI's corners go to the crop's corners ``(0, 0)`` and ``(crop_size, crop_size)`` as
    MediaPipe's ``ImageToTensorCalculator`` maps them, so the matrix is both the one
    :func:`cv2.warpAffine` takes with ``WARP_INVERSE_MAP`` and the one that maps the landmark
    model's outputs (crop px) back to the image.

    Args:
        roi: The region of interest.
        crop_size: Side of the crop in px.

    Returns:
        Matrix ``crop2image``, shape ``(2, 3)``: ``[u v] = A @ [i j] + b``.
    """
    cos, sin = math.cos(roi.rotation), math.sin(roi.rotation)
    rotation = np.array([[cos, -sin], [sin, cos]])
    linear = rotation * (roi.size / crop_size)
    offset = roi.center - rotation @ np.full(2, roi.size / 2.0)  # where crop (0, 0) lands
    return np.hstack([linear, offset[:, None]])


def _letterbox_affine(width: int, height: int, size: int) -> tuple[float, npt.NDArray[np.float64]]:
    """Scale and padding fitting a ``width x height`` image into ``size x size``.

    Returns:
        ``scale`` and ``padding`` (image px, shape ``(2,)``): ``tensor = scale * (image + padding)``.
    """
    side = max(width, height)
    return size / side, np.array([(side - width) / 2.0, (side - height) / 2.0])


def _sigmoid(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return 1.0 / (1.0 + np.exp(-x))


def _iou(box: npt.NDArray[np.float64], boxes: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """IoU of one ``x_min y_min x_max y_max`` box with each row of ``boxes`` (shape ``(N, 4)``)."""
    x0 = np.maximum(box[0], boxes[:, 0])
    y0 = np.maximum(box[1], boxes[:, 1])
    x1 = np.minimum(box[2], boxes[:, 2])
    y1 = np.minimum(box[3], boxes[:, 3])
    inter = np.clip(x1 - x0, 0.0, None) * np.clip(y1 - y0, 0.0, None)
    area = (box[2] - box[0]) * (box[3] - box[1])
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    union = area + areas - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0.0)


# --------------------------------------------------------------------------- detector


@dataclass(frozen=True)
class BlazePoseConfig:
    """Thresholds and options of :class:`BlazePoseDetector` (MediaPipe's values by default).

    Attributes:
        min_detection_score: Detector score 0..1 below which no person is found.
        nms_iou: IoU above which detections are merged (weighted non-maximum suppression).
        min_presence: Pose presence 0..1 below which the landmarks are rejected and tracking
            is lost.
        detection_roi_scale: Margin of the ROI built from a detection.
        tracking_roi_scale: Margin of the ROI built from the previous frame's landmarks.
        track: Use the previous frame's landmarks as the next crop (skipping the detector).
        refine_with_heatmap: Refine landmark positions with the model's 64 x 64 heatmaps.
        heatmap_kernel: Side in heatmap cells of the refinement window.
        heatmap_min_confidence: Heatmap peak 0..1 needed to refine a landmark.
        smooth_tracking_roi: Smooth the two landmarks that place the next crop with MediaPipe's
            one-euro filter (the output landmarks are never smoothed).
        roi_filter_min_cutoff: One-euro minimum cutoff frequency in Hz.
        roi_filter_beta: One-euro speed coefficient (per object size per second).
        roi_filter_derivate_cutoff: One-euro cutoff of the speed estimate in Hz.
        roi_filter_rate_hz: Frame rate the filter assumes; MediaPipe's Python solution stamps
            frames 1/30 s apart whatever the video's rate, hence 30.
        num_threads: Interpreter threads per model.
    """

    min_detection_score: float = 0.5
    nms_iou: float = 0.3
    min_presence: float = 0.5
    detection_roi_scale: float = 1.25
    tracking_roi_scale: float = 1.25
    track: bool = True
    refine_with_heatmap: bool = True
    heatmap_kernel: int = 7
    heatmap_min_confidence: float = 0.5
    smooth_tracking_roi: bool = True
    roi_filter_min_cutoff: float = 0.01
    roi_filter_beta: float = 10.0
    roi_filter_derivate_cutoff: float = 1.0
    roi_filter_rate_hz: float = 30.0
    num_threads: int = 1


class _OneEuroFilter:
    """MediaPipe's one-euro filter (``OneEuroFilter``) on an array of values, fixed rate.

    Speeds are scaled by ``value_scale`` (1 / object size in px), so the cutoff adapts to how
    fast the person moves relative to their size.
    """

    def __init__(self, min_cutoff: float, beta: float, derivate_cutoff: float, rate_hz: float) -> None:
        self.min_cutoff, self.beta, self.derivate_cutoff, self.rate_hz = min_cutoff, beta, derivate_cutoff, rate_hz
        self._value: npt.NDArray[np.float64] | None = None  # filtered
        self._raw: npt.NDArray[np.float64] | None = None
        self._speed: npt.NDArray[np.float64] | None = None  # filtered speed

    def reset(self) -> None:
        self._value = self._raw = self._speed = None

    def _alpha(self, cutoff: npt.ArrayLike) -> npt.NDArray[np.float64]:
        tau = 1.0 / (2.0 * math.pi * np.asarray(cutoff, dtype=np.float64))
        return 1.0 / (1.0 + tau * self.rate_hz)

    def apply(self, value: npt.NDArray[np.float64], value_scale: float) -> npt.NDArray[np.float64]:
        if self._value is None or self._raw is None or self._speed is None:
            self._value, self._raw, self._speed = value.copy(), value.copy(), np.zeros_like(value)
            return value.copy()
        speed = (value - self._raw) * value_scale * self.rate_hz
        alpha = self._alpha(self.derivate_cutoff)
        self._speed = alpha * speed + (1.0 - alpha) * self._speed
        alpha = self._alpha(self.min_cutoff + self.beta * np.abs(self._speed))
        self._value = alpha * value + (1.0 - alpha) * self._value
        self._raw = value.copy()
        return self._value.copy()


def _load_interpreter(path: Path, num_threads: int) -> Any:
    verify_model_file(path)
    try:
        from ai_edge_litert.interpreter import Interpreter
    except ImportError as err:
        msg = (
            'the BlazePose detector needs ai-edge-litert (requirements-keypoints.txt, '
            f'extra "keypoints"); install it with `{MAKE_TARGET}`'
        )
        raise KeypointError(msg) from err
    interpreter = Interpreter(model_path=str(path), num_threads=num_threads)
    interpreter.allocate_tensors()
    return interpreter


class BlazePoseDetector:
    """BlazePose-33 keypoints of one person per image; one instance per camera.

    The instance keeps the previous frame's landmarks and uses them as the next crop
    (MediaPipe's tracking); the person detector runs on the first frame, after
    :meth:`reset`, and whenever the landmark model loses the person.

    Attributes:
        keypoint_set: ``'blazepose33'``; rows of :meth:`detect` follow :data:`BLAZEPOSE33_NAMES`.
        config: The thresholds in use.
        detector_runs: How many times the person detector ran.
        landmark_runs: How many times the landmark model ran.
    """

    keypoint_set = 'blazepose33'

    def __init__(self, model_dir: Path | str | None = None, *, config: BlazePoseConfig | None = None) -> None:
        """Load both models.

        Args:
            model_dir: Directory holding ``pose_detection.tflite`` and
                ``pose_landmark_full.tflite``; default :func:`default_model_dir`.
            config: Thresholds and options; default :class:`BlazePoseConfig`.

        Raises:
            KeypointError: a model file is missing or not the expected one, or
                ai-edge-litert is not installed.
        """
        self.model_dir = Path(model_dir) if model_dir is not None else default_model_dir()
        self.config = config if config is not None else BlazePoseConfig()
        self._detector = _load_interpreter(self.model_dir / DETECTOR_FILE, self.config.num_threads)
        self._landmarker = _load_interpreter(self.model_dir / LANDMARK_FILE, self.config.num_threads)
        self._detector_in = self._detector.get_input_details()[0]['index']
        out = {d['name']: d['index'] for d in self._detector.get_output_details()}
        self._detector_boxes, self._detector_scores = out['Identity'], out['Identity_1']
        self._landmarker_in = self._landmarker.get_input_details()[0]['index']
        out = {d['name']: d['index'] for d in self._landmarker.get_output_details()}
        # tensors_to_pose_landmarks_and_segmentation: landmarks, pose flag, segmentation,
        # heatmap, world landmarks.
        self._landmarks_out, self._presence_out, self._heatmap_out = (
            out['Identity'], out['Identity_1'], out['Identity_3'],
        )  # fmt: skip
        self._anchors = ssd_anchors(POSE_DETECTION_ANCHORS)
        self._tracking_roi: Roi | None = None
        self._roi_filter = _OneEuroFilter(
            self.config.roi_filter_min_cutoff, self.config.roi_filter_beta,
            self.config.roi_filter_derivate_cutoff, self.config.roi_filter_rate_hz,
        )  # fmt: skip
        self._image_shape: tuple[int, int] | None = None
        self.detector_runs = 0
        self.landmark_runs = 0

    def reset(self) -> None:
        """Forget the tracked person: the next :meth:`detect` runs the person detector."""
        self._tracking_roi = None
        self._roi_filter.reset()

    @property
    def tracking(self) -> bool:
        """Whether the next :meth:`detect` starts from the previous landmarks."""
        return self._tracking_roi is not None

    def detect(self, rgb: npt.NDArray[np.uint8]) -> npt.NDArray[np.float64]:
        """BlazePose-33 keypoints of the person in one image.

        Args:
            rgb: Image, shape ``(H, W, 3)``, uint8, RGB.

        Returns:
            Keypoints, shape ``(33, 3)``: ``u v`` in px (pixel centres at integers) and the
            landmark visibility 0..1; ``u v`` are NaN and visibility 0 when no person is found.

        Raises:
            KeypointError: ``rgb`` is not an ``(H, W, 3)`` uint8 image.
        """
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            msg = f'BlazePoseDetector.detect: expected an (H, W, 3) uint8 RGB image, got {rgb.shape} {rgb.dtype}'
            raise KeypointError(msg)
        if self._image_shape != rgb.shape[:2]:
            self._image_shape = rgb.shape[:2]
            self.reset()
        landmarks = None
        if self.config.track and self._tracking_roi is not None:
            landmarks = self.landmarks_in_roi(rgb, self._tracking_roi)
        if landmarks is None:
            self.reset()
            person = self.detect_person(rgb)
            if person is not None:
                roi = roi_from_alignment_points(
                    person.keypoints[0], person.keypoints[1], self.config.detection_roi_scale
                )
                landmarks = self.landmarks_in_roi(rgb, roi)
        if landmarks is None:
            keypoints = np.zeros((NUM_KEYPOINTS, 3))
            keypoints[:, :2] = np.nan
            return keypoints
        aux = landmarks[[AUX_CENTER, AUX_SCALE], :2]
        if self.config.smooth_tracking_roi:
            # PoseLandmarkFiltering: speeds relative to the unsmoothed body size 2 |aux1 - aux0|.
            size = 2.0 * float(np.linalg.norm(aux[1] - aux[0]))
            aux = self._roi_filter.apply(aux, 1.0 / size) if size > 1e-6 else aux
        self._tracking_roi = roi_from_alignment_points(aux[0], aux[1], self.config.tracking_roi_scale)
        return landmarks[:NUM_KEYPOINTS, :3].copy()

    def detect_person(self, rgb: npt.NDArray[np.uint8]) -> PersonDetection | None:
        """Run the person detector on the whole image.

        Args:
            rgb: Image, shape ``(H, W, 3)``, uint8, RGB.

        Returns:
            The best detection after weighted non-maximum suppression, in px of ``rgb``, or ``None`` when no score reaches ``min_detection_score``.
        """
        height, width = rgb.shape[:2]
        size = DETECTOR_INPUT_SIZE
        scale, padding = _letterbox_affine(width, height, size)
        image2tensor = np.array([[scale, 0.0, scale * padding[0]], [0.0, scale, scale * padding[1]]])
        tensor = cv2.warpAffine(rgb, image2tensor, (size, size), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0)  # fmt: skip
        # MediaPipe's BORDER_ZERO pads the uint8 image with black, i.e. -1 after scaling.
        normalised = tensor.astype(np.float32) / np.float32(127.5) - np.float32(1.0)
        self._detector.set_tensor(self._detector_in, normalised[None])
        self._detector.invoke()
        self.detector_runs += 1
        raw = self._detector.get_tensor(self._detector_boxes)[0].astype(np.float64)
        logits = self._detector.get_tensor(self._detector_scores)[0, :, 0].astype(np.float64)
        scores = _sigmoid(np.clip(logits, -SCORE_CLIP, SCORE_CLIP))
        candidates = np.flatnonzero(scores >= self.config.min_detection_score)
        if candidates.size == 0:
            return None
        anchors = self._anchors[candidates]
        coords = raw[candidates] / size  # normalised offsets
        # reverse_output_order: x y w h; keypoints x y; offsets from the anchor centre.
        centers = coords[:, 0:2] * anchors[:, 2:4] + anchors[:, 0:2]
        sizes = coords[:, 2:4] * anchors[:, 2:4]
        boxes = np.hstack([centers - sizes / 2.0, centers + sizes / 2.0])
        points = coords[:, 4:].reshape(-1, DETECTOR_NUM_KEYPOINTS, 2) * anchors[:, None, 2:4]
        points += anchors[:, None, 0:2]
        best = int(np.argmax(scores[candidates]))
        # Weighted NMS for the best cluster: the score-weighted mean of every candidate
        # overlapping the best box by more than nms_iou.
        cluster = _iou(boxes[best], boxes) > self.config.nms_iou
        cluster[best] = True
        weights = scores[candidates][cluster]
        weights = weights / weights.sum()
        box = (weights[:, None] * boxes[cluster]).sum(axis=0)
        keypoints = (weights[:, None, None] * points[cluster]).sum(axis=0)
        # Normalised tensor -> tensor px -> image px.
        box_px = box * size / scale - np.tile(padding, 2)
        keypoints_px = keypoints * size / scale - padding
        return PersonDetection(float(scores[candidates][best]), box_px, keypoints_px)

    def landmarks_in_roi(self, rgb: npt.NDArray[np.uint8], roi: Roi) -> npt.NDArray[np.float64] | None:
        """Run the landmark model on one region of interest.

        Args:
            rgb: Image, shape ``(H, W, 3)``, uint8, RGB.
            roi: The crop, in px of ``rgb``.

        Returns:
            All 39 landmarks, shape ``(39, 4)``: ``u v`` in image px (pixel centres at
            integers), visibility and presence 0..1; ``None`` when the pose presence is
            below ``min_presence`` or the ROI is degenerate.
        """
        if not (roi.size > 1.0 and np.all(np.isfinite(roi.center))):
            return None
        size = LANDMARK_INPUT_SIZE
        crop2image = crop_to_image_affine(roi, size)
        crop = cv2.warpAffine(rgb, crop2image, (size, size),
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        self._landmarker.set_tensor(self._landmarker_in, (crop.astype(np.float32) / np.float32(255.0))[None])
        self._landmarker.invoke()
        self.landmark_runs += 1
        presence = float(self._landmarker.get_tensor(self._presence_out).ravel()[0])
        if not presence >= self.config.min_presence:
            return None
        raw = self._landmarker.get_tensor(self._landmarks_out).reshape(NUM_LANDMARKS, 5).astype(np.float64)
        normalised = raw[:, 0:2] / size  # x y in 0..1 of the crop
        if self.config.refine_with_heatmap:
            heatmap = self._landmarker.get_tensor(self._heatmap_out)[0]
            normalised = _refine_from_heatmap(
                normalised, heatmap, self.config.heatmap_kernel, self.config.heatmap_min_confidence
            )
        uv = (normalised * size) @ crop2image[:, :2].T + crop2image[:, 2]
        return np.hstack([uv, _sigmoid(raw[:, 3:5])])


def _refine_from_heatmap(
    normalised: npt.NDArray[np.float64],
    heatmap: npt.NDArray[np.float32],
    kernel: int,
    min_confidence: float,
) -> npt.NDArray[np.float64]:
    """MediaPipe's ``RefineLandmarksFromHeatmapCalculator``.

    Args:
        normalised: Landmarks ``x y`` in 0..1 of the crop, shape ``(L, 2)``.
        heatmap: Heatmap logits, shape ``(h, w, L)``.
        kernel: Window side in cells.
        min_confidence: Peak sigmoid needed in the window to move a landmark.

    Returns:
        Refined ``x y``, shape ``(L, 2)``: the confidence-weighted mean cell of the window
        (cell index over cells, as MediaPipe computes it).
    """
    rows, cols, _ = heatmap.shape
    half = (kernel - 1) // 2
    refined = normalised.copy()
    for index, (x, y) in enumerate(normalised):
        col, row = int(x * cols), int(y * rows)  # truncation toward zero, as in C++
        if not (0 <= col < cols and 0 <= row < rows):
            continue
        r0, r1 = max(0, row - half), min(rows, row + half + 1)
        c0, c1 = max(0, col - half), min(cols, col + half + 1)
        confidence = _sigmoid(heatmap[r0:r1, c0:c1, index].astype(np.float64))
        total = confidence.sum()
        if confidence.max() >= min_confidence and total > 0.0:
            rr, cc = np.mgrid[r0:r1, c0:c1]
            refined[index] = ((cc * confidence).sum() / cols / total, (rr * confidence).sum() / rows / total)
    return refined
