"""ROS camera_calibration YAML (camera_calibration_parsers): one file per camera, intrinsics only.

Import: a camera YAML, or a directory of them (one camera each, named by the file stem); these files carry
no extrinsics, so every camera is at the world origin until ``calib extrinsics`` places it. A directory
with a ``rig.yaml`` (what export writes) is read through that rig file, extrinsics included. Export: a directory with ``<camera>.yaml`` per camera and ``rig.yaml`` referencing them by
``calibration_url`` with the extrinsics as ``camera2world`` matrices (what ``load_rig`` and ROS drivers read).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..calibration import parse_calibration, write_calibration
from ..errors import CameraError
from ..rig import Rig, load_rig
from .base import camera_name_token, natural_key, read_text

__all__ = ['FORMAT', 'RosFormat', 'RIG_FILE']

#: Name of the rig file ``calib export --format ros`` writes next to the camera files.
RIG_FILE = 'rig.yaml'


@dataclass(frozen=True)
class RosFormat:
    """camera_calibration_parsers YAML, one file per camera."""

    name: str = 'ros'
    description: str = 'ROS camera_calibration YAML: a camera file or a directory of them (intrinsics only)'
    can_write: bool = True

    def read(self, path: Path) -> Rig:
        """Read one camera YAML, a directory's ``rig.yaml``, or else every camera ``*.yaml``/``*.yml`` of a directory."""
        path = Path(path)
        if path.is_dir() and (path / RIG_FILE).is_file():
            return load_rig(path / RIG_FILE)
        if path.is_dir():
            files = sorted((p for p in path.iterdir() if p.suffix in {'.yaml', '.yml'} and p.name != RIG_FILE),
                           key=lambda p: natural_key(p.stem))
            if not files:
                msg = f'ros calibration {path}: directory has no camera .yaml files'
                raise CameraError(msg)
        else:
            files = [path]
        cameras = []
        for file in files:
            calib = parse_calibration(read_text(file, 'ros'), source=str(file))
            name = calib.camera_name if len(files) == 1 else file.stem
            cameras.append(calib.to_camera(name=camera_name_token(name)))
        return Rig(name=camera_name_token(path.stem), cameras=tuple(cameras),
                   description=f'imported from ROS calibration {path.name} (intrinsics only, cameras at the origin)',
                   source=str(path))

    def write(self, rig: Rig, path: Path) -> list[Path]:
        """Write ``<path>/<camera>.yaml`` per camera and ``<path>/rig.yaml`` referencing them."""
        if path.suffix in {'.yaml', '.yml'}:
            msg = f'ros: output {path} must be a directory (one YAML per camera and {RIG_FILE} are written into it)'
            raise CameraError(msg)
        written = [write_calibration(path / f'{cam.name}.yaml', cam) for cam in rig.cameras]
        cams: list[dict[str, Any]] = []
        for cam in rig.cameras:
            entry: dict[str, Any] = {'name': cam.name, 'rate_hz': cam.rate_hz}
            if cam.frame_id != f'{cam.name}_optical':
                entry['frame_id'] = cam.frame_id
            entry['calibration_url'] = f'{cam.name}.yaml'
            entry['camera2world'] = {'matrix': [[float(x) for x in row] for row in cam.camera2world]}
            cams.append(entry)
        data = {'name': rig.name, 'world_frame': rig.world_frame, 'description': rig.description, 'cameras': cams}
        rig_path = path / RIG_FILE
        try:
            rig_path.write_text('# constrained_mocap_ros rig; intrinsics in the camera files next to it\n'
                                + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120),
                                encoding='utf-8')
        except OSError as err:
            msg = f'ros: cannot write {rig_path}: {err.strerror or err}'
            raise CameraError(msg) from err
        return [rig_path, *written]


FORMAT = RosFormat()
