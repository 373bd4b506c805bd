"""Camera rigs: named, calibrated cameras with extrinsics in one world frame.

Rig file format (YAML, ``config/rigs/<name>.yaml``)::

    name: lab4                    # rig name (default: the file stem)
    world_frame: world            # REP 103 world frame, z up (default 'world')
    description: free text
    defaults:                     # optional; any camera field except name, used when a camera omits it
      width: 640
      height: 480
      rate_hz: 100.0
    cameras:
      - name: cam0                # ROS name token; topics /cam0/image_raw, frame cam0_optical
        width: 640                # image size (px)
        height: 480
        rate_hz: 100.0            # frame rate (Hz)
        frame_id: cam0_optical    # optional, default <name>_optical
        # intrinsics, EITHER inline ...
        intrinsics:
          fx: 520.0               # px
          fy: 520.0
          cx: 319.5               # px, OpenCV convention (centre of the top-left pixel is 0, 0)
          cy: 239.5
          distortion_model: plumb_bob   # plumb_bob (5 coeffs) | rational_polynomial (8) | none
          d: [-0.1, 0.05, 0.0, 0.0, 0.0]
        # ... OR a camera_calibration_parsers file (file://, package:// or a path relative to this file):
        # calibration_url: package://constrained_mocap_ros/config/cameras/lab4_cam0.yaml
        # camera2world: pose of the optical frame (z forward, x right, y down) in the world, ONE of:
        camera2world:
          position: [3.0, 0.0, 1.5]   # camera centre (m)
          look_at: [0.0, 0.0, 1.0]    # point on the optical axis (m)
          up: [0.0, 0.0, 1.0]         # optional: world direction shown up in the image
        # camera2world: {translation: [x, y, z], rotation_xyzw: [qx, qy, qz, qw]}
        # camera2world: {matrix: [[r11, r12, r13, tx], [.., .., .., ty], [.., .., .., tz], [0, 0, 0, 1]]}

Loading validates everything and raises :class:`CameraError` naming file, field and value.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from constrained_mocap_ros.kinematics import matrix_from_quaternion
from constrained_mocap_ros.safe_yaml import read_text_file

from .calibration import load_yaml_mapping, read_calibration
from .errors import CameraError
from .pinhole import DISTORTION_MODELS, Camera, check_rotation, look_at
from .resources import find_package_file, resolve_url

__all__ = ['Rig', 'load_rig', 'parse_rig', 'rig_to_yaml']

#: Tolerance on |q| - 1 of a quaternion in a rig file (it is normalised afterwards).
QUATERNION_NORM_TOL = 1e-3

_CAMERA_KEYS = {'name', 'width', 'height', 'rate_hz', 'frame_id', 'intrinsics', 'calibration_url', 'camera2world'}
_TOP_KEYS = {'name', 'world_frame', 'description', 'defaults', 'cameras'}
_INTRINSIC_KEYS = {'fx', 'fy', 'cx', 'cy', 'distortion_model', 'd'}


@dataclass(frozen=True)
class Rig:
    """A calibrated multi-camera rig.

    Attributes:
        name: rig name.
        cameras: the cameras, in file order (names unique).
        world_frame: the common world frame of every ``camera2world``.
        description: free text.
        source: file the rig was loaded from ('' if built in code).
    """

    name: str
    cameras: tuple[Camera, ...]
    world_frame: str = 'world'
    description: str = ''
    source: str = ''

    def __post_init__(self) -> None:
        object.__setattr__(self, 'cameras', tuple(self.cameras))
        names = [c.name for c in self.cameras]
        if not names:
            msg = f'rig {self.name!r} ({self.source or "in code"}): field cameras is empty'
            raise CameraError(msg)
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            msg = f'rig {self.name!r} ({self.source or "in code"}): duplicate camera name(s) {dupes}'
            raise CameraError(msg)

    @property
    def names(self) -> list[str]:
        """Camera names in rig order."""
        return [c.name for c in self.cameras]

    def camera(self, name: str) -> Camera:
        """The camera called ``name``.

        Raises:
            CameraError: no such camera.
        """
        for cam in self.cameras:
            if cam.name == name:
                return cam
        msg = f'rig {self.name!r}: no camera {name!r} (cameras: {self.names})'
        raise CameraError(msg)

    def __iter__(self) -> Iterator[Camera]:
        """Iterate over the cameras."""
        return iter(self.cameras)

    def __len__(self) -> int:
        """Number of cameras."""
        return len(self.cameras)

    def scaled_to(self, width: int, height: int) -> Rig:
        """The rig with every camera delivering ``width`` x ``height`` images (see Camera.resized)."""
        return Rig(
            name=self.name,
            cameras=tuple(c.resized(width, height) for c in self.cameras),
            world_frame=self.world_frame,
            description=self.description,
            source=self.source,
        )

    def scaled(self, factor: float) -> Rig:
        """The rig with every camera's resolution multiplied by ``factor``."""
        return Rig(
            name=self.name,
            cameras=tuple(c.scaled(factor) for c in self.cameras),
            world_frame=self.world_frame,
            description=self.description,
            source=self.source,
        )

    def subset(self, names: list[str] | tuple[str, ...]) -> Rig:
        """The rig restricted to some cameras, in the given order."""
        return Rig(
            name=self.name,
            cameras=tuple(self.camera(n) for n in names),
            world_frame=self.world_frame,
            description=self.description,
            source=self.source,
        )

    def to_yaml(self) -> str:
        """Self-contained YAML text (inline intrinsics, ``camera2world`` matrices); see rig_to_yaml."""
        return rig_to_yaml(self)


def rig_to_yaml(rig: Rig) -> str:
    """Self-contained YAML of a rig that :func:`parse_rig` reads back exactly.

    Intrinsics are written inline and extrinsics as ``camera2world.matrix``, with floats in
    ``repr`` form, so the text round-trips bit for bit (this is what bags store on ``/mocap/rig``).

    Args:
        rig: the rig.

    Returns:
        YAML text.
    """
    cams = []
    for cam in rig.cameras:
        entry: dict[str, Any] = {
            'name': cam.name,
            'width': cam.width,
            'height': cam.height,
            'rate_hz': cam.rate_hz,
        }
        if cam.frame_id != f'{cam.name}_optical':
            entry['frame_id'] = cam.frame_id
        entry['intrinsics'] = {
            'fx': cam.fx,
            'fy': cam.fy,
            'cx': cam.cx,
            'cy': cam.cy,
            'distortion_model': cam.distortion_model,
            'd': [float(x) for x in cam.D],
        }
        entry['camera2world'] = {'matrix': [[float(x) for x in row] for row in cam.camera2world]}
        cams.append(entry)
    data = {
        'name': rig.name,
        'world_frame': rig.world_frame,
        'description': rig.description,
        'cameras': cams,
    }
    header = '# constrained_mocap_ros rig (self-contained: inline intrinsics, camera2world matrices)\n'
    return header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120)


def _vector(value: Any, size: int, where: str) -> npt.NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        msg = f'{where} must be {size} numbers, got {value!r}'
        raise CameraError(msg) from err
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        msg = f'{where} must be {size} finite numbers, got {value!r}'
        raise CameraError(msg)
    return arr


def _parse_pose(node: Any, where: str) -> npt.NDArray[np.float64]:
    if not isinstance(node, Mapping):
        msg = f'{where} must be a mapping (position+look_at, translation+rotation_xyzw or matrix), got {node!r}'
        raise CameraError(msg)
    keys = set(node)
    pose = np.eye(4)
    if keys <= {'position', 'look_at', 'up'} and {'position', 'look_at'} <= keys:
        position = _vector(node['position'], 3, f'{where}.position')
        target = _vector(node['look_at'], 3, f'{where}.look_at')
        up = _vector(node.get('up', [0.0, 0.0, 1.0]), 3, f'{where}.up')
        try:
            return look_at(position, target, up)
        except CameraError as err:
            msg = f'{where}: {err}'
            raise CameraError(msg) from err
    if keys == {'translation', 'rotation_xyzw'}:
        quat = _vector(node['rotation_xyzw'], 4, f'{where}.rotation_xyzw')
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > QUATERNION_NORM_TOL:
            msg = f'{where}.rotation_xyzw must be a unit quaternion (|q| = {norm:.6g}), got {node["rotation_xyzw"]!r}'
            raise CameraError(msg)
        pose[:3, :3] = matrix_from_quaternion(quat)
        pose[:3, 3] = _vector(node['translation'], 3, f'{where}.translation')
        return pose
    if keys == {'matrix'}:
        try:
            mat = np.asarray(node['matrix'], dtype=np.float64)
        except (TypeError, ValueError) as err:
            msg = f'{where}.matrix must be a 4x4 matrix, got {node["matrix"]!r}'
            raise CameraError(msg) from err
        if mat.shape != (4, 4) or not np.all(np.isfinite(mat)):
            msg = f'{where}.matrix must be a finite 4x4 matrix, got {node["matrix"]!r}'
            raise CameraError(msg)
        if not np.allclose(mat[3], [0, 0, 0, 1], atol=0):
            msg = f'{where}.matrix last row must be [0, 0, 0, 1], got {mat[3].tolist()!r}'
            raise CameraError(msg)
        check_rotation(mat[:3, :3], where=f'{where}.matrix')
        return mat
    msg = (
        f'{where} has keys {sorted(keys)}; expected position + look_at (+ up), '
        'translation + rotation_xyzw, or matrix'
    )
    raise CameraError(msg)


def _parse_camera(node: Any, index: int, defaults: Mapping[str, Any], source: str, base_dir: Path | None) -> Camera:
    where = f'{source}: cameras[{index}]'
    if not isinstance(node, Mapping):
        msg = f'{where} must be a mapping, got {node!r}'
        raise CameraError(msg)
    unknown = set(node) - _CAMERA_KEYS
    if unknown:
        msg = f'{where}: unknown field(s) {sorted(unknown)}; allowed: {sorted(_CAMERA_KEYS)}'
        raise CameraError(msg)
    cfg = {**defaults, **node}
    name = cfg.get('name')
    if not isinstance(name, str):
        msg = f'{where}.name must be a string, got {name!r}'
        raise CameraError(msg)
    where = f'{source}: cameras[{index}] ({name})'
    for key in ('width', 'height'):
        if key in cfg and (isinstance(cfg[key], bool) or not isinstance(cfg[key], int) or cfg[key] <= 0):
            msg = f'{where}.{key} must be a positive integer, got {cfg[key]!r}'
            raise CameraError(msg)
    rate = cfg.get('rate_hz', 100.0)
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
        msg = f'{where}.rate_hz must be a positive number, got {rate!r}'
        raise CameraError(msg)
    if 'camera2world' not in cfg:
        msg = f'{where}: missing field camera2world'
        raise CameraError(msg)
    camera2world = _parse_pose(cfg['camera2world'], f'{where}.camera2world')

    has_inline, has_url = 'intrinsics' in cfg, 'calibration_url' in cfg
    if has_inline == has_url:
        msg = f'{where}: give exactly one of intrinsics or calibration_url'
        raise CameraError(msg)
    if has_url:
        try:
            calib = read_calibration(str(cfg['calibration_url']), base_dir=base_dir, camera_name=name)
        except CameraError as err:
            msg = f'{where}.calibration_url: {err}'
            raise CameraError(msg) from err
        for key, value in (('width', calib.width), ('height', calib.height)):
            if key in cfg and cfg[key] != value:
                msg = (
                    f'{where}.{key} = {cfg[key]} disagrees with {key} {value} of calibration file '
                    f'{calib.source}'
                )
                raise CameraError(msg)
        width, height = calib.width, calib.height
        k, model, d = calib.K, calib.distortion_model, calib.D
    else:
        intr = cfg['intrinsics']
        if not isinstance(intr, Mapping):
            msg = f'{where}.intrinsics must be a mapping, got {intr!r}'
            raise CameraError(msg)
        unknown = set(intr) - _INTRINSIC_KEYS
        missing = {'fx', 'fy', 'cx', 'cy'} - set(intr)
        if unknown or missing:
            msg = f'{where}.intrinsics: unknown field(s) {sorted(unknown)}, missing field(s) {sorted(missing)}'
            raise CameraError(msg)
        for key in ('fx', 'fy', 'cx', 'cy'):
            value = intr[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                msg = f'{where}.intrinsics.{key} must be a number, got {value!r}'
                raise CameraError(msg)
            if key in {'fx', 'fy'} and value <= 0:
                msg = f'{where}.intrinsics.{key} must be positive (focal length in px), got {value!r}'
                raise CameraError(msg)
        if 'width' not in cfg or 'height' not in cfg:
            msg = f'{where}: missing field width/height (needed with inline intrinsics)'
            raise CameraError(msg)
        width, height = cfg['width'], cfg['height']
        k = np.array([[intr['fx'], 0.0, intr['cx']], [0.0, intr['fy'], intr['cy']], [0.0, 0.0, 1.0]], dtype=np.float64)
        model = intr.get('distortion_model', 'none')
        d = intr.get('d', [])
        if not isinstance(d, list):
            msg = f'{where}.intrinsics.d must be a list of numbers, got {d!r}'
            raise CameraError(msg)
        if model not in DISTORTION_MODELS:
            msg = (
                f'{where}.intrinsics.distortion_model: unknown distortion_model {model!r}, '
                f'expected one of {sorted(DISTORTION_MODELS)}'
            )
            raise CameraError(msg)
        if len(d) != DISTORTION_MODELS[model]:
            msg = (
                f'{where}.intrinsics.d: distortion_model {model!r} needs '
                f'{DISTORTION_MODELS[model]} coefficients in D, got {len(d)}: {d!r}'
            )
            raise CameraError(msg)
    try:
        return Camera(
            name=name,
            width=width,
            height=height,
            K=k,
            distortion_model=model,
            D=np.asarray(d, dtype=np.float64),
            camera2world=camera2world,
            rate_hz=float(rate),
            frame_id=str(cfg.get('frame_id', '')),
        )
    except (CameraError, ValueError, TypeError) as err:
        msg = f'{where}: {err}'
        raise CameraError(msg) from err


def parse_rig(text: str, *, source: str = '<string>', base_dir: Path | str | None = None, name: str | None = None) -> Rig:
    """Parse the text of a rig file.

    Args:
        text: YAML text (format in this module's docstring).
        source: file name for error messages.
        base_dir: directory for relative calibration paths.
        name: default rig name if the file has none.

    Returns:
        The rig.

    Raises:
        CameraError: invalid YAML, field or value (the message names source and field).
    """
    data = load_yaml_mapping(text, source)
    unknown = set(data) - _TOP_KEYS
    if unknown:
        msg = f'{source}: unknown field(s) {sorted(unknown)}; allowed: {sorted(_TOP_KEYS)}'
        raise CameraError(msg)
    defaults = data.get('defaults') or {}
    if not isinstance(defaults, Mapping) or 'name' in defaults or set(defaults) - _CAMERA_KEYS:
        msg = f'{source}: field defaults must map camera fields (except name) to values, got {defaults!r}'
        raise CameraError(msg)
    cams_node = data.get('cameras')
    if not isinstance(cams_node, list) or not cams_node:
        msg = f'{source}: field cameras must be a non-empty list, got {cams_node!r}'
        raise CameraError(msg)
    base = Path(base_dir) if base_dir is not None else None
    cameras = tuple(_parse_camera(node, i, defaults, source, base) for i, node in enumerate(cams_node))
    names = [c.name for c in cameras]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        msg = f'{source}: field cameras: duplicate camera name(s) {dupes}'
        raise CameraError(msg)
    world_frame = data.get('world_frame', 'world')
    if not isinstance(world_frame, str) or not world_frame:
        msg = f'{source}: field world_frame must be a non-empty string, got {world_frame!r}'
        raise CameraError(msg)
    rig_name = data.get('name', name or 'rig')
    return Rig(
        name=str(rig_name),
        cameras=cameras,
        world_frame=world_frame,
        description=str(data.get('description', '') or ''),
        source=source,
    )


def load_rig(name_or_path: str | Path) -> Rig:
    """Load a rig by bare name (``lab4`` -> the package's ``config/rigs/lab4.yaml``), path or URL.

    Args:
        name_or_path: a bare rig name, a path to a YAML file, or a ``file://`` / ``package://`` URL.

    Returns:
        The rig.

    Raises:
        CameraError: the file is not found or invalid.
    """
    text = str(name_or_path)
    if '://' in text:
        path = resolve_url(text)
    elif isinstance(name_or_path, Path) or '/' in text or text.endswith(('.yaml', '.yml')):
        path = Path(text).expanduser()
    else:
        path = find_package_file(f'config/rigs/{text}.yaml')
    content = read_text_file(path, what=f'rig {name_or_path}', error=CameraError)
    return parse_rig(content, source=str(path), base_dir=path.parent, name=path.stem)
