"""Qualisys Track Manager calibration export (``.qca.txt``, XML), import only.

Convention (the one Pose2Sim's ``calibration.read_qca`` + ``calib_qca_fun`` use, checked on real data by
triangulating markers over four views, see the README's "Calibration" section):

* ``<transform>``: ``x, y, z`` is the camera centre in the world (mm). The nine ``r11 .. r33`` read row by
  row form a matrix ``M`` that maps world vectors to Qualisys camera axes; the Qualisys camera looks along
  its -z with y up, so the OpenCV/ROS optical frame (z forward, y down) is that frame turned by pi about x:
  ``world2camera = diag(1, -1, -1) @ M``.
* ``<intrinsic>``: ``focalLengthU/V`` and ``centerPointU/V`` are in 1/64 px of the full sensor;
  ``fx = focalLengthU / 64`` and ``cx = centerPointU / 64 - fov_video.left`` (same for v with ``top``).
* ``radialDistortion1..3``, ``tangentalDistortion1..2`` are OpenCV's ``k1, k2, k3, p1, p2`` (plumb_bob) as they
  stand. Pose2Sim divides them by 64 too; that is not followed here: OpenCV checkerboard calibrations of the
  demo's four cameras give k1 = -0.050 .. -0.054 and k2 = 0.10 .. 0.16 (k3 fixed) against the file's -0.046 .. -0.048 and
  0.135 .. 0.140 (divided by 64 they would be 64 times too small).
* The image size is the ``<fov_video>`` window, ``right - left + 1`` by ``bottom - top + 1`` px.
* Only video cameras (``model`` contains ``video`` or is ``none``) are imported, in natural name order
  (marker-only cameras deliver no images). A ``viewrotation`` other than 0 is refused.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CameraError
from ..pinhole import Camera
from ..rig import Rig
from .base import camera_name_token, natural_key, pose_from_world2camera, read_text

__all__ = ['FORMAT', 'QcaFormat', 'SUBPIXELS_PER_PIXEL']

#: QTM stores focal length and principal point in sub-pixels, 64 per pixel.
SUBPIXELS_PER_PIXEL = 64.0


#: Qualisys camera axes (y up, looking along -z) -> ROS optical axes (y down, looking along +z).
QUALISYS_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])

#: mm -> m.
MM = 1e-3


def _float(node: ET.Element, key: str, where: str) -> float:
    value = node.get(key)
    if value is None:
        msg = f'{where}: missing attribute {key!r}'
        raise CameraError(msg)
    try:
        number = float(value)
    except ValueError as err:
        msg = f'{where}: attribute {key}={value!r} is not a number'
        raise CameraError(msg) from err
    if not np.isfinite(number):
        msg = f'{where}: attribute {key}={value!r} is not finite'
        raise CameraError(msg)
    return number


def _child(node: ET.Element, tag: str, where: str) -> ET.Element:
    child = node.find(tag)
    if child is None:
        msg = f'{where}: missing element <{tag}>'
        raise CameraError(msg)
    return child


def _camera(node: ET.Element, index: int, source: str) -> Camera:
    serial = node.get('serial', f'{index}')
    where = f'{source}: cameras/camera[{index}] (serial {serial})'
    rotation_view = node.get('viewrotation', '0')
    if rotation_view not in ('0', '0.0', ''):
        msg = (
            f'{where}: viewrotation={rotation_view!r}; rotated camera views are not supported '
            '(export the calibration with viewrotation 0)'
        )
        raise CameraError(msg)
    fov = _child(node, 'fov_video', where)
    fov_where = f'{where}/fov_video'
    left, right = _float(fov, 'left', fov_where), _float(fov, 'right', fov_where)
    top, bottom = _float(fov, 'top', fov_where), _float(fov, 'bottom', fov_where)
    width, height = right - left + 1, bottom - top + 1
    if width < 1 or height < 1 or width != int(width) or height != int(height):
        msg = f'{fov_where}: window left={left} right={right} top={top} bottom={bottom} is not a valid image size'
        raise CameraError(msg)

    intr = _child(node, 'intrinsic', where)
    iw = f'{where}/intrinsic'
    fx = _float(intr, 'focalLengthU', iw) / SUBPIXELS_PER_PIXEL
    fy = _float(intr, 'focalLengthV', iw) / SUBPIXELS_PER_PIXEL
    cx = _float(intr, 'centerPointU', iw) / SUBPIXELS_PER_PIXEL - left
    cy = _float(intr, 'centerPointV', iw) / SUBPIXELS_PER_PIXEL - top
    skew = float(intr.get('skew', '0') or 0)
    if skew != 0:
        msg = f'{iw}: skew={skew} is not supported (the camera model has no skew)'
        raise CameraError(msg)
    k1, k2, k3 = (_float(intr, f'radialDistortion{i}', iw) for i in (1, 2, 3))
    p1, p2 = (_float(intr, f'tangentalDistortion{i}', iw) for i in (1, 2))

    tf = _child(node, 'transform', where)
    tw = f'{where}/transform'
    centre = np.array([_float(tf, axis, tw) for axis in ('x', 'y', 'z')]) * MM
    m = np.array([[_float(tf, f'r{i}{j}', tw) for j in (1, 2, 3)] for i in (1, 2, 3)])
    world2camera_rot = QUALISYS_TO_OPTICAL @ m
    try:
        return Camera(
            name=camera_name_token(serial),
            width=int(width),
            height=int(height),
            K=[[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]],
            distortion_model='plumb_bob',
            D=[k1, k2, p1, p2, k3],
            camera2world=pose_from_world2camera(world2camera_rot, -world2camera_rot @ centre),
        )
    except CameraError as err:
        msg = f'{where}: {err}'
        raise CameraError(msg) from err


@dataclass(frozen=True)
class QcaFormat:
    """Qualisys ``.qca.txt`` (import only)."""

    name: str = 'qca'
    description: str = 'Qualisys Track Manager calibration (.qca.txt, XML); import only'
    can_write: bool = False

    def read(self, path: Path) -> Rig:
        """Read a ``.qca.txt`` file (convention in this module's docstring)."""
        text = read_text(path, 'qca')
        try:
            root = ET.fromstring(text)
        except ET.ParseError as err:
            msg = f'qca calibration {path}: invalid XML: {err}'
            raise CameraError(msg) from err
        nodes = root.findall('cameras/camera')
        if not nodes:
            msg = f'qca calibration {path}: no <cameras>/<camera> elements'
            raise CameraError(msg)
        video = [
            (i, n) for i, n in enumerate(nodes)
            if any(word in n.get('model', 'none').lower() for word in ('video', 'none'))
        ]
        if not video:
            models = sorted({n.get('model', '') for n in nodes})
            msg = f'qca calibration {path}: no video camera (model containing "video" or "none"); models: {models}'
            raise CameraError(msg)
        cameras = [_camera(n, i, str(path)) for i, n in video]
        cameras.sort(key=lambda c: natural_key(c.name))
        name = Path(path).name.split('.')[0] or 'qca'
        return Rig(name=camera_name_token(name), cameras=tuple(cameras),
                   description=f'imported from Qualisys calibration {Path(path).name}', source=str(path))

    def write(self, rig: Rig, path: Path) -> list[Path]:
        """Not offered: QTM reads its own calibrations only."""
        msg = f'qca: export is not supported (writing {path}); use pose2sim, opencv or ros'
        raise CameraError(msg)


FORMAT = QcaFormat()
