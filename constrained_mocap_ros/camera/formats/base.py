"""What a calibration file format offers: the :class:`CalibrationFormat` protocol and shared helpers."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Protocol

import numpy as np
import numpy.typing as npt

from ..errors import CameraError
from ..rig import Rig

__all__ = ['CalibrationFormat', 'camera_name_token', 'natural_key', 'pose_from_world2camera', 'read_text']

FloatArray = npt.NDArray[np.float64]

_TOKEN_BAD = re.compile(r'[^A-Za-z0-9_]')


class CalibrationFormat(Protocol):
    """A calibration file format (one module per format, registered in ``formats.FORMATS``).

    Attributes:
        name: the ``--format`` value.
        description: one line for ``--help``.
        can_write: whether :meth:`write` is supported (Qualisys files are import-only).
    """

    name: str
    description: str
    can_write: bool

    def read(self, path: Path) -> Rig:
        """Read a calibration file into a rig (sizes as the file states them).

        Raises:
            CameraError: missing file or field, invalid value (the message names file and field).
        """
        ...

    def write(self, rig: Rig, path: Path) -> list[Path]:
        """Write a rig in this format; returns the files written.

        Raises:
            CameraError: the rig cannot be written in this format or the file cannot be written.
        """
        ...


def read_text(path: Path, what: str) -> str:
    """Text of a calibration file.

    Raises:
        CameraError: the file does not exist or cannot be read (names the file).
    """
    from constrained_mocap_ros.safe_yaml import read_text_file

    if not Path(path).exists():
        msg = f'{what} calibration {path}: no such file'
        raise CameraError(msg)
    # Regular files of bounded size only (a /dev/zero or FIFO named by mistake must not hang).
    return read_text_file(path, what=f'{what} calibration', error=CameraError)


def natural_key(text: str) -> list[int | str]:
    """Sort key putting ``cam2`` before ``cam10``."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r'(\d+)', text)]


def camera_name_token(name: str) -> str:
    """A ROS name token for a camera name from a file (``'28345'`` -> ``'cam28345'``, ``'cam-1'`` -> ``'cam_1'``)."""
    token = _TOKEN_BAD.sub('_', str(name).strip())
    if not token or not token[0].isalpha():
        token = f'cam{token}'
    return token


def pose_from_world2camera(rotation: npt.ArrayLike, translation: npt.ArrayLike) -> FloatArray:
    """``camera2world`` (4x4) of an OpenCV extrinsic ``x_cam = R x_world + t``.

    Args:
        rotation: shape (3, 3), world2camera rotation R.
        translation: shape (3,), world2camera translation t (m).

    Returns:
        shape (4, 4), camera2world.
    """
    rot = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    t = np.asarray(translation, dtype=np.float64).reshape(3)
    camera2world = np.eye(4)
    camera2world[:3, :3] = rot.T
    camera2world[:3, 3] = -rot.T @ t
    return camera2world
