"""Conversion between :class:`Camera` and sensor_msgs/CameraInfo records.

The record is a plain ``dict`` whose keys are the sensor_msgs/msg/CameraInfo field names
(``header`` holds ``{'frame_id': ...}``; the publisher sets the stamp). No ROS import: the nodes
convert the dict into an rclpy message, the bag layer into a rosbags message. The reverse
direction, :func:`camera_from_info`, accepts the dict or any message object with those attributes
(an rclpy or a rosbags CameraInfo).

A monocular, unrectified camera is described as ROS' camera_calibration writes it: ``R = I`` and
``P = [K | 0]``; ``K`` and ``D`` describe the raw image.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import CameraError
from .pinhole import DISTORTION_MODELS, Camera

__all__ = ['camera_from_info', 'camera_info_dict']


def camera_info_dict(camera: Camera) -> dict[str, Any]:
    """CameraInfo record of a camera.

    A camera without distortion is written as ``plumb_bob`` with five zero coefficients, the
    convention of ROS camera drivers, which every consumer understands.

    Args:
        camera: the camera.

    Returns:
        dict with keys header, height, width, distortion_model, d, k (9), r (9), p (12),
        binning_x, binning_y, roi (dict: x_offset, y_offset, height, width, do_rectify); numbers
        are Python ints/floats, arrays are lists.
    """
    k = np.asarray(camera.K)
    p = np.zeros((3, 4))
    p[:, :3] = k
    if camera.distortion_model == 'none':
        model, d = 'plumb_bob', [0.0] * 5
    else:
        model, d = camera.distortion_model, [float(x) for x in camera.D]
    return {
        'header': {'frame_id': camera.frame_id},
        'height': camera.height,
        'width': camera.width,
        'distortion_model': model,
        'd': d,
        'k': [float(x) for x in k.reshape(-1)],
        'r': [float(x) for x in np.eye(3).reshape(-1)],
        'p': [float(x) for x in p.reshape(-1)],
        'binning_x': 0,
        'binning_y': 0,
        'roi': {'x_offset': 0, 'y_offset': 0, 'height': 0, 'width': 0, 'do_rectify': False},
    }


def _get(info: Any, key: str) -> Any:
    if isinstance(info, Mapping):
        return info[key]
    return getattr(info, key)


def camera_from_info(
    info: Any,
    *,
    name: str | None = None,
    camera2world: npt.ArrayLike | None = None,
    rate_hz: float = 100.0,
    source: str = 'CameraInfo',
) -> Camera:
    """Camera from a CameraInfo record or message.

    Args:
        info: a dict as made by :func:`camera_info_dict`, or a CameraInfo message object.
        name: camera name; by default the frame id without its ``_optical`` suffix.
        camera2world: shape (4, 4), extrinsics (CameraInfo carries none); identity by default.
        rate_hz: frame rate (Hz).
        source: names the origin (topic or file) in error messages.

    Returns:
        The camera.

    Raises:
        CameraError: missing fields, wrong array lengths, unsupported binning/ROI, or invalid
            intrinsics; the message names the source and field.
    """
    try:
        header = _get(info, 'header')
        frame_id = str(_get(header, 'frame_id'))
        width = int(_get(info, 'width'))
        height = int(_get(info, 'height'))
        model = str(_get(info, 'distortion_model'))
        d = np.asarray(_get(info, 'd'), dtype=np.float64).reshape(-1)
        k = np.asarray(_get(info, 'k'), dtype=np.float64).reshape(-1)
        binning = (int(_get(info, 'binning_x')), int(_get(info, 'binning_y')))
        roi = _get(info, 'roi')
        roi_values = tuple(int(_get(roi, f)) for f in ('x_offset', 'y_offset', 'width', 'height'))
    except (KeyError, AttributeError, TypeError, ValueError) as err:
        msg = f'{source}: malformed CameraInfo ({type(err).__name__}: {err})'
        raise CameraError(msg) from err
    if k.size != 9:
        msg = f'{source}: field k must have 9 values, got {k.size}: {k.tolist()!r}'
        raise CameraError(msg)
    if binning[0] > 1 or binning[1] > 1:
        msg = f'{source}: field binning_x/binning_y = {binning} not supported (expected 0 or 1)'
        raise CameraError(msg)
    if roi_values[:2] != (0, 0) or roi_values[2:] not in {(0, 0), (width, height)}:
        msg = f'{source}: field roi {roi_values} (x, y, w, h) not supported (expected full image)'
        raise CameraError(msg)
    if model == '' and d.size == 0:
        model = 'none'
    if model not in DISTORTION_MODELS or model == 'none' and d.size:
        msg = (
            f'{source}: field distortion_model {model!r} unknown, expected one of '
            f"{sorted(m for m in DISTORTION_MODELS if m != 'none')}"
        )
        raise CameraError(msg)
    if name is None:
        name = frame_id.removesuffix('_optical').lstrip('/') or 'camera'
    try:
        return Camera(
            name=name,
            width=width,
            height=height,
            K=k.reshape(3, 3),
            distortion_model=model,
            D=d,
            camera2world=np.eye(4) if camera2world is None else camera2world,
            rate_hz=rate_hz,
            frame_id=frame_id,
        )
    except CameraError as err:
        msg = f'{source}: {err}'
        raise CameraError(msg) from err
