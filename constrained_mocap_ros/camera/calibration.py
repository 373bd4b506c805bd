"""camera_calibration_parsers YAML files (the format ROS camera drivers and camera_calibration use).

Example (what :func:`write_calibration` writes)::

    image_width: 640
    image_height: 480
    camera_name: cam0
    camera_matrix:
      rows: 3
      cols: 3
      data: [520.0, 0.0, 319.5, 0.0, 520.0, 239.5, 0.0, 0.0, 1.0]
    distortion_model: plumb_bob
    distortion_coefficients:
      rows: 1
      cols: 5
      data: [-0.1, 0.05, 0.0, 0.0, 0.0]
    rectification_matrix:
      rows: 3
      cols: 3
      data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    projection_matrix:
      rows: 3
      cols: 4
      data: [520.0, 0.0, 319.5, 0.0, 0.0, 520.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.safe_yaml import parse_yaml, read_text_file

from .errors import CameraError
from .pinhole import DISTORTION_MODELS, Camera, check_intrinsics_plausible
from .resources import resolve_url

__all__ = [
    'Calibration',
    'calibration_to_yaml',
    'parse_calibration',
    'read_calibration',
    'write_calibration',
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Calibration:
    """Contents of a calibration file.

    Attributes:
        camera_name: name stored in the file.
        width: image width (px).
        height: image height (px).
        K: shape (3, 3), intrinsic matrix (px).
        distortion_model: ``plumb_bob``, ``rational_polynomial`` or ``none``.
        D: shape (0,), (5,) or (8,), distortion coefficients.
        R: shape (3, 3), rectification matrix.
        P: shape (3, 4), projection matrix (px).
        source: file the calibration was read from ('' if not read from a file).
    """

    camera_name: str
    width: int
    height: int
    K: FloatArray
    distortion_model: str
    D: FloatArray
    R: FloatArray
    P: FloatArray
    source: str = ''

    @classmethod
    def from_camera(cls, camera: Camera) -> Calibration:
        """Calibration of a camera (``R = I``, ``P = [K | 0]``)."""
        p = np.zeros((3, 4))
        p[:, :3] = camera.K
        return cls(
            camera_name=camera.name,
            width=camera.width,
            height=camera.height,
            K=np.array(camera.K),
            distortion_model=camera.distortion_model,
            D=np.array(camera.D),
            R=np.eye(3),
            P=p,
        )

    def to_camera(
        self,
        *,
        name: str | None = None,
        camera2world: npt.ArrayLike | None = None,
        rate_hz: float = 100.0,
    ) -> Camera:
        """Camera with these intrinsics.

        Args:
            name: camera name; ``camera_name`` of the file by default.
            camera2world: shape (4, 4), extrinsics; identity by default.
            rate_hz: frame rate (Hz).

        Returns:
            The camera.

        Raises:
            CameraError: invalid intrinsics (the message names the source file).
        """
        try:
            return Camera(
                name=name or self.camera_name,
                width=self.width,
                height=self.height,
                K=self.K,
                distortion_model=self.distortion_model,
                D=self.D,
                camera2world=np.eye(4) if camera2world is None else camera2world,
                rate_hz=rate_hz,
            )
        except CameraError as err:
            msg = f'{self.source or "calibration"}: {err}'
            raise CameraError(msg) from err


def _matrix(data: dict[str, Any], key: str, shape: tuple[int, int] | None, source: str) -> FloatArray:
    if key not in data:
        msg = f'{source}: missing field {key!r}'
        raise CameraError(msg)
    node = data[key]
    if not isinstance(node, dict) or not {'rows', 'cols', 'data'} <= node.keys():
        msg = f'{source}: field {key!r} must be a mapping with rows, cols and data, got {node!r}'
        raise CameraError(msg)
    try:
        rows, cols = int(node['rows']), int(node['cols'])
        values = np.asarray(node['data'] if node['data'] is not None else [], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        msg = f'{source}: field {key!r} is not numeric: {node!r}'
        raise CameraError(msg) from err
    if values.size != rows * cols:
        msg = f'{source}: field {key}.data has {values.size} values, but rows x cols = {rows} x {cols}'
        raise CameraError(msg)
    if shape is not None and (rows, cols) != shape:
        msg = f'{source}: field {key!r} must be {shape[0]}x{shape[1]}, got {rows}x{cols}'
        raise CameraError(msg)
    if not np.all(np.isfinite(values)):
        msg = f'{source}: field {key!r} has non-finite values: {values.tolist()!r}'
        raise CameraError(msg)
    return values.reshape(rows, cols) if shape is not None else values


def load_yaml_mapping(text: str, source: str) -> dict[str, Any]:
    """Parse YAML text whose top level must be a mapping (calibration and rig files).

    Raises:
        CameraError: invalid YAML or another top-level type (the message names ``source``).
    """
    data = parse_yaml(text, source, error=CameraError)
    if not isinstance(data, dict):
        msg = f'{source}: expected a mapping at the top level, got {type(data).__name__}'
        raise CameraError(msg)
    return data


def parse_calibration(text: str, *, source: str = '<string>') -> Calibration:
    """Parse the text of a calibration YAML file.

    Args:
        text: YAML text in the camera_calibration_parsers format.
        source: file name for error messages.

    Returns:
        The calibration.

    Raises:
        CameraError: invalid YAML or a missing/invalid field (the message names source and field).
    """
    data = load_yaml_mapping(text, source)
    for key in ('image_width', 'image_height'):
        value = data.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            msg = f'{source}: field {key!r} must be a positive integer, got {value!r}'
            raise CameraError(msg)
    model = data.get('distortion_model', 'plumb_bob')
    if model not in DISTORTION_MODELS:
        msg = (
            f'{source}: field distortion_model: unknown model {model!r}, expected one of '
            f'{sorted(DISTORTION_MODELS)}'
        )
        raise CameraError(msg)
    k = _matrix(data, 'camera_matrix', (3, 3), source)
    if k[0, 0] > 0 and k[1, 1] > 0:  # the sign is checked with the rest of K by Camera
        check_intrinsics_plausible(k, data['image_width'], data['image_height'], where=f'{source}: field camera_matrix')
    if 'distortion_coefficients' in data:
        d = _matrix(data, 'distortion_coefficients', None, source)
    elif model == 'none':
        d = np.zeros(0)
    else:
        msg = f'{source}: missing field distortion_coefficients'
        raise CameraError(msg)
    if d.size != DISTORTION_MODELS[model]:
        msg = (
            f'{source}: field distortion_coefficients has {d.size} values, distortion_model '
            f'{model!r} needs {DISTORTION_MODELS[model]}'
        )
        raise CameraError(msg)
    r = _matrix(data, 'rectification_matrix', (3, 3), source) if 'rectification_matrix' in data else np.eye(3)
    if 'projection_matrix' in data:
        p = _matrix(data, 'projection_matrix', (3, 4), source)
    else:
        p = np.zeros((3, 4))
        p[:, :3] = k
    if k[0, 0] <= 0 or k[1, 1] <= 0:
        msg = f'{source}: field camera_matrix: focal lengths must be positive, got fx={k[0, 0]}, fy={k[1, 1]}'
        raise CameraError(msg)
    return Calibration(
        camera_name=str(data.get('camera_name', 'camera')),
        width=data['image_width'],
        height=data['image_height'],
        K=k,
        distortion_model=model,
        D=d,
        R=r,
        P=p,
        source=source,
    )


def read_calibration(url: str | Path, *, base_dir: Path | str | None = None, camera_name: str | None = None) -> Calibration:
    """Read a calibration file.

    Args:
        url: ``file://`` or ``package://`` URL, or a path (see :func:`resolve_url`).
        base_dir: directory for relative paths.
        camera_name: value of ``${NAME}`` in the URL.

    Returns:
        The calibration (``source`` is the resolved path).

    Raises:
        CameraError: unreadable file or invalid contents.
    """
    path = resolve_url(str(url), base_dir=base_dir, camera_name=camera_name)
    text = read_text_file(path, what=f'calibration {url}', error=CameraError)
    return parse_calibration(text, source=str(path))


def _flow(values: npt.ArrayLike) -> str:
    # repr() of a Python float round-trips exactly.
    return '[' + ', '.join(repr(float(v)) for v in np.asarray(values).reshape(-1)) + ']'


def calibration_to_yaml(calibration: Calibration | Camera) -> str:
    """YAML text of a calibration in the camera_calibration_parsers layout.

    A camera without distortion is written as ``plumb_bob`` with zero coefficients, as ROS does.

    Args:
        calibration: a Calibration, or a Camera (``R = I``, ``P = [K | 0]``).

    Returns:
        The YAML text.
    """
    calib = Calibration.from_camera(calibration) if isinstance(calibration, Camera) else calibration
    model, d = calib.distortion_model, np.asarray(calib.D).reshape(-1)
    if model == 'none':
        model, d = 'plumb_bob', np.zeros(5)
    lines = [
        f'image_width: {calib.width}',
        f'image_height: {calib.height}',
        f'camera_name: {calib.camera_name}',
        'camera_matrix:',
        '  rows: 3',
        '  cols: 3',
        f'  data: {_flow(calib.K)}',
        f'distortion_model: {model}',
        'distortion_coefficients:',
        '  rows: 1',
        f'  cols: {d.size}',
        f'  data: {_flow(d)}',
        'rectification_matrix:',
        '  rows: 3',
        '  cols: 3',
        f'  data: {_flow(calib.R)}',
        'projection_matrix:',
        '  rows: 3',
        '  cols: 4',
        f'  data: {_flow(calib.P)}',
    ]
    return '\n'.join(lines) + '\n'


def write_calibration(url: str | Path, calibration: Calibration | Camera) -> Path:
    """Write a calibration file (parent directories are created).

    Args:
        url: ``file://`` URL or path of the file.
        calibration: a Calibration or a Camera.

    Returns:
        The path written.

    Raises:
        CameraError: the file cannot be written.
    """
    path = resolve_url(str(url))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(calibration_to_yaml(calibration), encoding='utf-8')
    except OSError as err:
        msg = f'calibration {url}: cannot write {path}: {err.strerror or err}'
        raise CameraError(msg) from err
    return path
