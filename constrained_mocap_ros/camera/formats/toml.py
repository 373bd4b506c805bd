"""Pose2Sim and Anipose ``Calib.toml`` files (read with the standard library's ``tomllib``).

Both write one table per camera with ``name``, ``size = [w, h]`` (px), ``matrix`` (K, px),
``distortions`` (OpenCV order: ``k1, k2, p1, p2[, k3]``; with ``fisheye = true`` the four ``cv2.fisheye``
coefficients), ``rotation`` (Rodrigues vector) and ``translation``: the OpenCV world2camera extrinsic
``x_cam = R x_world + t``, plus a ``[metadata]`` table. Pose2Sim names the tables after the cameras and uses
metres; Anipose names them ``cam_0, cam_1, ...`` and uses the unit its board was measured in (often mm:
``calib import --length-unit mm``).
"""
from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..errors import CameraError
from ..pinhole import Camera
from ..rig import Rig
from .base import camera_name_token, natural_key, pose_from_world2camera, read_text

__all__ = ['ANIPOSE', 'POSE2SIM', 'TomlFormat']

_CAMERA_KEYS = {'name', 'size', 'matrix', 'distortions', 'rotation', 'translation', 'fisheye'}


def _numbers(table: Mapping[str, Any], key: str, shape: tuple[int, ...], where: str) -> np.ndarray:
    if key not in table:
        msg = f'{where}: missing field {key!r}'
        raise CameraError(msg)
    try:
        arr = np.asarray(table[key], dtype=np.float64)
    except (TypeError, ValueError) as err:
        msg = f'{where}.{key} must be numbers, got {table[key]!r}'
        raise CameraError(msg) from err
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        msg = f'{where}.{key} must be {" x ".join(map(str, shape))} finite numbers, got {table[key]!r}'
        raise CameraError(msg)
    return arr


def _camera(section: str, table: Any, where: str) -> Camera:
    if not isinstance(table, Mapping):
        msg = f'{where} must be a table, got {table!r}'
        raise CameraError(msg)
    size = _numbers(table, 'size', (2,), where)
    if np.any(size != np.round(size)) or np.any(size <= 0):
        msg = f'{where}.size must be two positive whole numbers (px), got {table["size"]!r}'
        raise CameraError(msg)
    k = _numbers(table, 'matrix', (3, 3), where)
    d = np.asarray(table.get('distortions', []), dtype=np.float64).reshape(-1)
    fisheye = bool(table.get('fisheye', False))
    if fisheye:
        if d.size != 4:
            msg = f'{where}.distortions: a fisheye camera needs 4 coefficients, got {d.tolist()!r}'
            raise CameraError(msg)
        model = 'equidistant'
    elif d.size in (4, 5):
        model, d = 'plumb_bob', np.concatenate([d, np.zeros(5 - d.size)])
    elif d.size == 8:
        model = 'rational_polynomial'
    elif d.size == 0:
        model = 'none'
    else:
        msg = f'{where}.distortions must have 4, 5 or 8 coefficients (k1, k2, p1, p2[, k3..]), got {d.size}'
        raise CameraError(msg)
    rvec = _numbers(table, 'rotation', (3,), where)
    tvec = _numbers(table, 'translation', (3,), where)
    rot = cv2.Rodrigues(rvec)[0]
    try:
        return Camera(
            name=camera_name_token(str(table.get('name', section))),
            width=int(size[0]), height=int(size[1]), K=k, distortion_model=model, D=d,
            camera2world=pose_from_world2camera(rot, tvec),
        )
    except CameraError as err:
        msg = f'{where}: {err}'
        raise CameraError(msg) from err


def _flow(values: Any) -> str:
    # repr() of a float round-trips exactly, and is valid TOML for finite values.
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 1:
        return '[ ' + ', '.join(repr(float(v)) for v in arr) + ']'
    return '[ ' + ', '.join(_flow(row) for row in arr) + ']'


@dataclass(frozen=True)
class TomlFormat:
    """``Calib.toml`` as Pose2Sim (``table_per_camera='name'``) or Anipose (``'cam_i'``) writes it."""

    name: str
    description: str
    table_names: str
    can_write: bool = True

    def read(self, path: Path) -> Rig:
        """Read a ``Calib.toml`` (either flavour: tables named after cameras or ``cam_i``)."""
        text = read_text(path, self.name)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            msg = f'{self.name} calibration {path}: invalid TOML: {err}'
            raise CameraError(msg) from err
        sections = [s for s in data if s != 'metadata']
        if not sections:
            msg = f'{self.name} calibration {path}: no camera tables (only {sorted(data)})'
            raise CameraError(msg)
        cameras = [_camera(s, data[s], f'{path}: [{s}]') for s in sections]
        if self.table_names == 'name':
            cameras.sort(key=lambda c: natural_key(c.name))
        return Rig(name=camera_name_token(Path(path).name.split('.')[0] or self.name), cameras=tuple(cameras),
                   description=f'imported from {self.name} calibration {Path(path).name}', source=str(path))

    def write(self, rig: Rig, path: Path) -> list[Path]:
        """Write a ``Calib.toml`` (metres, the rig's world frame)."""
        blocks = []
        for i, cam in enumerate(rig.cameras):
            section = cam.name if self.table_names == 'name' else f'cam_{i}'
            w2c = cam.world2camera
            rvec = cv2.Rodrigues(w2c[:3, :3])[0].reshape(3)
            if cam.distortion_model == 'plumb_bob' and cam.D[4] == 0.0 and self.name == 'pose2sim':
                dist = cam.D[:4]  # Pose2Sim's own files carry k1, k2, p1, p2
            else:
                dist = cam.D
            blocks.append('\n'.join([
                f'[{section}]',
                f'name = "{cam.name}"',
                f'size = [ {float(cam.width)}, {float(cam.height)}]',
                f'matrix = {_flow(cam.K)}',
                f'distortions = {_flow(dist)}',
                f'rotation = {_flow(rvec)}',
                f'translation = {_flow(w2c[:3, 3])}',
                f'fisheye = {"true" if cam.distortion_model == "equidistant" else "false"}',
            ]))
        blocks.append('[metadata]\nadjusted = false\nerror = 0.0')
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text('\n\n'.join(blocks) + '\n', encoding='utf-8')
        except OSError as err:
            msg = f'{self.name}: cannot write {path}: {err.strerror or err}'
            raise CameraError(msg) from err
        return [path]


POSE2SIM = TomlFormat('pose2sim', 'Pose2Sim Calib.toml (tables named after the cameras, metres)', 'name')
ANIPOSE = TomlFormat('anipose', 'Anipose calibration.toml (tables cam_0, cam_1, ...; board units)', 'cam_i')

