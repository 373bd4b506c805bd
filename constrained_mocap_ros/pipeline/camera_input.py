"""What the tracker node checks of each camera's input, and its adapter to the tracker core (no rclpy).

* :func:`camera_info_problem`: why a CameraInfo cannot be used ('' = usable);
* :func:`decode_camera_image`: a serialized sensor_msgs/Image or CompressedImage as RGB, or None
  with the kind of problem counted in the camera's :class:`~.diagnostics.CameraStats`;
* :func:`build_core`, :func:`close_core`, :func:`run_core`: the one place that knows the tracker
  core's constructor and call.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from .diagnostics import CameraStats

__all__ = ['build_core', 'camera_info_problem', 'close_core', 'decode_camera_image', 'run_core']


def camera_info_problem(k: Sequence[float], d: Sequence[float], p: Sequence[float], width: int, height: int,
                        camera: Any = None) -> str:
    """Why a CameraInfo (``k``, ``d``, ``p``, image size) is unusable for ``camera`` (None: rig not known yet)."""
    values = np.concatenate([np.asarray(k, float), np.asarray(d, float), np.asarray(p, float)])
    if not np.all(np.isfinite(values)):
        return 'CameraInfo has NaN/inf in k, d or p'
    if k[0] <= 0 or k[4] <= 0:
        return f'CameraInfo focal lengths k[0]={k[0]}, k[4]={k[4]} not positive'
    if camera is not None and (width, height) != (camera.width, camera.height):
        return f'CameraInfo size {width}x{height} != rig camera {camera.width}x{camera.height}'
    return ''


def decode_camera_image(raw: bytes, typestore: Any, image_type: str, camera: Any, stats: CameraStats,
                        topic: str) -> tuple[np.ndarray | None, str]:
    """Decode one camera's image message; returns ``(rgb, '')`` or ``(None, warning)``.

    An image is not used (counted in ``stats.malformed`` by kind) when the camera's CameraInfo is
    unusable (``bad_calibration``, no warning: the CameraInfo check already said why), when it does not
    decode (``encoding`` for an unsupported encoding, else ``undecodable``), or when its size is not
    the rig camera's or the last CameraInfo's (``size_mismatch``).
    """
    from constrained_mocap_ros.bag import rgb_from_msg

    if stats.info_problem and stats.info_problem != 'no CameraInfo yet':
        stats.malformed['bad_calibration'] += 1
        return None, ''
    try:
        rgb = rgb_from_msg(typestore.deserialize_cdr(raw, image_type), topic=topic)
    except Exception as err:  # noqa: BLE001 - BagError or a CDR error: count and report, never raise
        kind = 'encoding' if 'encoding' in str(err) else 'undecodable'
        stats.malformed[kind] += 1
        return None, f'{kind}: image not usable: {err}'
    size = (rgb.shape[1], rgb.shape[0])
    if size != (camera.width, camera.height) or (stats.info_size is not None and size != stats.info_size):
        stats.malformed['size_mismatch'] += 1
        return None, (f'size_mismatch: image {size[0]}x{size[1]} does not match CameraInfo {stats.info_size} / rig '
                      f'{camera.width}x{camera.height}; not used')
    return rgb, ''


def build_core(model: Any, cameras: list[Any], values: dict[str, Any], initial_pose: Any) -> Any:
    """Build the tracker core.

    Args:
        model: The model (:class:`~constrained_mocap_ros.model.types.Model`).
        cameras: The tracked cameras (rig order).
        values: TrackerConfig field values.
        initial_pose: Starting pose or None (the model's).
    """
    from constrained_mocap_ros.region import Tracker, TrackerConfig

    config = TrackerConfig.from_mapping(values, source='tracker parameters')
    return Tracker(model, cameras, config, initial_pose)


def close_core(core: Any) -> None:
    """Release the core's worker processes (a core without ``close`` or None is left alone)."""
    close = getattr(core, 'close', None)
    if close is not None:
        close()


def run_core(core: Any, images: dict[str, np.ndarray], stamp_ns: int, keypoints: Any = None,
             clock_ns: int | None = None) -> Any:
    """Track one frame set (camera -> RGB uint8 (H, W, 3)) with its keypoint rows (or None); returns the FrameResult.

    ``clock_ns``: the set's time on its take's own clock when that is not its stamp (an in-process
    file source's ``SourceSet.clock_ns``: the stamp without the source's wait for the first
    result); the core predicts the motion with it, the result keeps ``stamp_ns``.
    """
    at = stamp_ns if clock_ns is None else clock_ns
    result = core.process(images, at, keypoints) if keypoints is not None else core.process(images, at)
    if at != stamp_ns and dataclasses.is_dataclass(result):
        result = dataclasses.replace(result, stamp_ns=stamp_ns)
    return result
