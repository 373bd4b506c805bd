"""The BlazePose-33 detector: anchors, ROI geometry, real frames, tracking, model files."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest

from constrained_mocap_ros.keypoints.blazepose import (
    BLAZEPOSE33_NAMES,
    MODEL_FILES,
    BlazePoseConfig,
    BlazePoseDetector,
    Roi,
    crop_to_image_affine,
    default_model_dir,
    install_models_from_wheel,
    roi_from_alignment_points,
    ssd_anchors,
)
from constrained_mocap_ros.keypoints.errors import KeypointError

DATA = Path(__file__).resolve().parent / 'data'
CAM01 = DATA / 'demo_singleperson_cam01_frame000_544x960.jpg'  # the subject faces the camera
CAM03 = DATA / 'demo_singleperson_cam03_frame045_544x960.jpg'
K = {name: index for index, name in enumerate(BLAZEPOSE33_NAMES)}
BODY = [K[n] for n in ('nose', 'left_shoulder', 'right_shoulder', 'left_elbow', 'right_elbow',
                       'left_wrist', 'right_wrist', 'left_hip', 'right_hip', 'left_knee',
                       'right_knee', 'left_ankle', 'right_ankle')]  # fmt: skip


def _rgb(path: Path) -> np.ndarray:
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


def _height(keypoints: np.ndarray) -> float:
    """Nose-to-ankle extent in px: the scale of the tolerances."""
    return float(np.ptp(keypoints[BODY, 1]))


def test_anchors_are_mediapipes_2254_for_224_pose_detection() -> None:
    anchors = ssd_anchors()
    # 28x28 cells x 2 (stride 8) + 14x14 x 2 (stride 16) + 7x7 x 6 (three stride-32 layers).
    assert anchors.shape == (2254, 4)
    np.testing.assert_allclose(anchors[0, :2], [0.5 / 28, 0.5 / 28])
    np.testing.assert_allclose(anchors[1, :2], anchors[0, :2])  # two anchors per stride-8 cell
    np.testing.assert_allclose(anchors[2, :2], [1.5 / 28, 0.5 / 28])  # row-major: x first
    np.testing.assert_allclose(anchors[1568, :2], [0.5 / 14, 0.5 / 14])
    np.testing.assert_allclose(anchors[1960:1966, :2], np.tile([0.5 / 7, 0.5 / 7], (6, 1)))
    np.testing.assert_allclose(anchors[-1, :2], [6.5 / 7, 6.5 / 7])
    np.testing.assert_array_equal(anchors[:, 2:], 1.0)  # fixed_anchor_size


def test_roi_points_the_body_axis_up_in_the_crop() -> None:
    centre = np.array([300.0, 200.0])
    # Body axis pointing to the image's right (a person lying, head right).
    roi = roi_from_alignment_points(centre, centre + [100.0, 0.0], 1.25)
    assert roi.size == pytest.approx(250.0)
    assert roi.rotation == pytest.approx(math.pi / 2)
    crop2image = crop_to_image_affine(roi, 256)
    image2crop = cv2.invertAffineTransform(crop2image)
    head = image2crop @ np.array([*(centre + [100.0, 0.0]), 1.0])
    # Straight above the crop's centre, 100 px * 256 / 250 up.
    np.testing.assert_allclose(head, [128.0, 128.0 - 100.0 * 256 / 250], atol=1e-9)
    # The ROI's corners are the crop's corners (MediaPipe's ImageToTensorCalculator).
    np.testing.assert_allclose(crop2image @ [0.0, 0.0, 1.0], centre + [125.0, -125.0], atol=1e-9)
    upright = roi_from_alignment_points(centre, centre - [0.0, 80.0], 1.0)
    assert upright.rotation == pytest.approx(0.0)


def test_warp_and_map_back_agree_under_a_rotated_crop() -> None:
    image = np.zeros((480, 640, 3), np.uint8)
    dot = (412.0, 133.0)
    cv2.circle(image, (412, 133), 4, (255, 255, 255), -1)
    roi = Roi(np.array([380.0, 170.0]), 300.0, 0.7)
    crop2image = crop_to_image_affine(roi, 256)
    crop = cv2.warpAffine(image, crop2image, (256, 256), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    grey = crop[:, :, 0].astype(np.float64)
    rows, cols = np.mgrid[0:256, 0:256]
    found = np.array([(cols * grey).sum(), (rows * grey).sum()]) / grey.sum()
    back = crop2image[:, :2] @ found + crop2image[:, 2]
    np.testing.assert_allclose(back, dot, atol=0.3)
    # The dot lies off the crop's centre: the rotation matters for the test to mean anything.
    assert np.linalg.norm(found - 128.0) > 20


@pytest.mark.parametrize('path', [CAM01, CAM03], ids=['cam01', 'cam03'])
def test_landmarks_match_mediapipe_on_a_real_frame(path: Path) -> None:
    keypoints = BlazePoseDetector().detect(_rgb(path))
    reference = np.load(path.with_name(path.name.replace('.jpg', '.mediapipe.npy')))
    assert keypoints.shape == (33, 3) and keypoints.dtype == np.float64
    height = _height(reference)
    assert height > 200  # the subject fills the frame's height
    error = np.linalg.norm(keypoints[:, :2] - reference[:, :2], axis=1)
    # Same crops as MediaPipe's: ~0.2 px apart (the interpreters' arithmetic differs).
    assert np.median(error) < 0.005 * height, error
    assert error[BODY].max() < 0.02 * height, error
    np.testing.assert_allclose(keypoints[:, 2], reference[:, 2], atol=0.05)
    # Not swapped: each side is nearer MediaPipe's same side than the other one.
    for left, right in (('left_shoulder', 'right_shoulder'), ('left_hip', 'right_hip'),
                        ('left_knee', 'right_knee')):  # fmt: skip
        same = np.linalg.norm(keypoints[K[left], :2] - reference[K[left], :2])
        swapped = np.linalg.norm(keypoints[K[left], :2] - reference[K[right], :2])
        assert same < swapped, left
    assert np.all((keypoints[:, 2] >= 0.0) & (keypoints[:, 2] <= 1.0))


def test_landmarks_land_on_the_person_with_the_subjects_left() -> None:
    rgb = _rgb(CAM01)
    keypoints = BlazePoseDetector().detect(rgb)
    u, v, visibility = keypoints.T
    assert v[K['nose']] < v[K['left_shoulder']] < v[K['left_hip']] < v[K['left_knee']] < v[K['left_ankle']]
    assert v[K['nose']] < v[K['right_shoulder']] < v[K['right_hip']] < v[K['right_knee']]
    # The subject faces cam01: their left is on the image's right.
    assert u[K['left_shoulder']] > u[K['right_shoulder']]
    assert u[K['left_hip']] > u[K['right_hip']]
    assert u[K['left_eye']] > u[K['right_eye']]
    assert np.all(visibility[[K['left_shoulder'], K['right_shoulder'], K['left_hip'], K['right_hip']]] > 0.5)
    # Inside the image, on the person (not the grey floor mat or the walls around).
    assert np.all((u[BODY] > 0) & (u[BODY] < rgb.shape[1]) & (v[BODY] > 0) & (v[BODY] < rgb.shape[0]))


@pytest.mark.parametrize('turns', [1, 3], ids=['90cw', '90ccw'])
def test_a_rotated_frame_gives_the_rotated_landmarks(turns: int) -> None:
    rgb = _rgb(CAM01)
    height, width = rgb.shape[:2]
    upright = BlazePoseDetector().detect(rgb)
    rotated = BlazePoseDetector().detect(np.ascontiguousarray(np.rot90(rgb, k=-turns)))
    # np.rot90(k=-1) turns clockwise: pixel (u, v) goes to (H - 1 - v, u).
    u, v = upright[:, 0], upright[:, 1]
    expected = np.stack([height - 1 - v, u], axis=1) if turns == 1 else np.stack([v, width - 1 - u], axis=1)
    error = np.linalg.norm(rotated[:, :2] - expected, axis=1)
    assert error[BODY].max() < 0.05 * _height(upright), error


def test_tracking_skips_the_detector_and_falls_back_when_lost() -> None:
    rgb = _rgb(CAM01)
    detector = BlazePoseDetector()
    first = detector.detect(rgb)
    second = detector.detect(rgb)
    third = detector.detect(rgb)
    assert (detector.detector_runs, detector.landmark_runs) == (1, 3)
    assert detector.tracking
    # The crop from the previous landmarks finds the same person.
    assert np.linalg.norm(third[BODY, :2] - first[BODY, :2], axis=1).max() < 0.05 * _height(first)
    assert np.isfinite(second).all()
    # An empty image: the tracked crop sees no person, the detector neither.
    empty = detector.detect(np.zeros_like(rgb))
    assert np.isnan(empty[:, :2]).all() and np.all(empty[:, 2] == 0.0)
    assert not detector.tracking
    assert detector.detector_runs == 2
    again = detector.detect(rgb)
    assert detector.detector_runs == 3 and np.isfinite(again).all()


def test_without_tracking_the_detector_runs_every_frame() -> None:
    rgb = _rgb(CAM01)
    detector = BlazePoseDetector(config=BlazePoseConfig(track=False))
    for _ in range(2):
        detector.detect(rgb)
    assert (detector.detector_runs, detector.landmark_runs) == (2, 2)


def test_detect_rejects_an_image_that_is_not_rgb_uint8() -> None:
    detector = BlazePoseDetector()
    with pytest.raises(KeypointError, match=r'\(H, W, 3\) uint8'):
        detector.detect(np.zeros((64, 64), np.uint8))
    with pytest.raises(KeypointError, match='float32'):
        detector.detect(np.zeros((64, 64, 3), np.float32))


def test_missing_model_names_the_file_and_the_make_target(tmp_path: Path) -> None:
    with pytest.raises(KeypointError, match=r'pose_detection\.tflite not found.*make blazepose'):
        BlazePoseDetector(tmp_path)
    (tmp_path / 'pose_detection.tflite').write_bytes(b'not a model')
    with pytest.raises(KeypointError, match=r'pose_detection\.tflite: SHA-256'):
        BlazePoseDetector(tmp_path)


def test_models_install_from_a_wheel_with_their_licence(tmp_path: Path) -> None:
    wheel = tmp_path / 'mediapipe-0.10.14-cp311-cp311-linux_x86_64.whl'
    with zipfile.ZipFile(wheel, 'w') as archive:
        archive.write(default_model_dir() / 'pose_detection.tflite',
                      'mediapipe/modules/pose_detection/pose_detection.tflite')  # fmt: skip
        archive.write(default_model_dir() / 'pose_landmark_full.tflite',
                      'mediapipe/modules/pose_landmark/pose_landmark_full.tflite')  # fmt: skip
        archive.writestr('mediapipe-0.10.14.dist-info/LICENSE', 'Apache License Version 2.0')
    target = tmp_path / 'models'
    written = install_models_from_wheel(wheel, target)
    assert {p.name for p in written} == {*MODEL_FILES, 'LICENSE.mediapipe', 'NOTICE.txt'}
    assert 'Apache License 2.0' in (target / 'NOTICE.txt').read_text(encoding='utf-8')
    assert np.isfinite(BlazePoseDetector(target).detect(_rgb(CAM01))).all()

    broken = tmp_path / 'broken.whl'
    with zipfile.ZipFile(broken, 'w') as archive:
        archive.writestr('mediapipe/modules/pose_detection/pose_detection.tflite', b'garbage')
    with pytest.raises(KeypointError, match='SHA-256'):
        install_models_from_wheel(broken, tmp_path / 'other')
    with pytest.raises(KeypointError, match='cannot read the wheel'):
        install_models_from_wheel(tmp_path / 'absent.whl', tmp_path / 'other')


def test_the_tracking_crop_filter_lags_small_moves_and_follows_fast_ones() -> None:
    from constrained_mocap_ros.keypoints.blazepose import _OneEuroFilter

    config = BlazePoseConfig()
    one_euro = _OneEuroFilter(config.roi_filter_min_cutoff, config.roi_filter_beta,
                              config.roi_filter_derivate_cutoff, config.roi_filter_rate_hz)  # fmt: skip
    start = np.array([[100.0, 200.0]])
    np.testing.assert_array_equal(one_euro.apply(start, 1.0 / 500.0), start)
    jitter = one_euro.apply(start + [[1.0, 0.0]], 1.0 / 500.0)  # 1 px on a 500 px body
    assert 100.0 < jitter[0, 0] < 100.5
    one_euro.reset()
    one_euro.apply(start, 1.0 / 500.0)
    jump = one_euro.apply(start + [[100.0, 0.0]], 1.0 / 500.0)  # a fifth of the body in 1/30 s
    assert jump[0, 0] > 150.0
