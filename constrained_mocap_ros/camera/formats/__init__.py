"""Calibration file formats: import other tools' calibrations into a :class:`Rig` and export rigs to them.

One module per format, each with a ``FORMAT`` object satisfying :class:`CalibrationFormat`, all listed in
:data:`FORMATS` (keyed by the ``--format`` name). Callers use :func:`import_calibration` and
:func:`export_calibration`; image sizes that differ from the calibration are fitted by the rule in
:mod:`constrained_mocap_ros.camera.formats.sizes` or refused.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import CameraError
from ..rig import Rig
from . import opencv, qca, ros, toml
from .base import CalibrationFormat
from .sizes import SIZE_RULES, SizeFit, fit_camera_to_size, fit_rig_to_sizes, parse_size

__all__ = [
    'FORMATS',
    'LENGTH_UNITS',
    'SIZE_RULES',
    'CalibrationFormat',
    'SizeFit',
    'calibration_format',
    'export_calibration',
    'fit_camera_to_size',
    'fit_rig_to_sizes',
    'import_calibration',
    'parse_size',
]

#: Every calibration format, by ``--format`` name.
FORMATS: dict[str, CalibrationFormat] = {
    fmt.name: fmt for fmt in (qca.FORMAT, toml.POSE2SIM, toml.ANIPOSE, opencv.FORMAT, ros.FORMAT)
}

#: Length units a calibration file may use for its translations, in metres.
LENGTH_UNITS = {'m': 1.0, 'cm': 0.01, 'mm': 0.001}

#: A camera farther than this from the world origin (m) means the file's unit is not what was assumed.
MAX_CAMERA_DISTANCE_M = 200.0


def calibration_format(name: str) -> CalibrationFormat:
    """The format called ``name``.

    Raises:
        CameraError: no such format (the message lists the known ones).
    """
    try:
        return FORMATS[name]
    except KeyError:
        msg = f'unknown calibration format {name!r}; known: {sorted(FORMATS)}'
        raise CameraError(msg) from None


def import_calibration(
    path: str | Path,
    format: str,  # noqa: A002 - the CLI's --format
    *,
    image_sizes: Mapping[str, tuple[int, int]] | None = None,
    size_rules: Mapping[str, str] | None = None,
    rate_hz: float | Mapping[str, float] | None = None,
    length_unit: str = 'm',
) -> Rig:
    """Read a calibration file of another tool into a rig.

    Args:
        path: the calibration file.
        format: a key of :data:`FORMATS` (``qca``, ...).
        image_sizes: camera name -> ``(width, height)`` of the images it really delivers (px), e.g. the
            video size; fitted by the rule in :mod:`.sizes` (uniform scale accepted, anything else refused
            unless ``size_rules`` says what happened).
        size_rules: camera name -> ``'stretch'``, ``'crop'`` or ``'crop:X,Y'``.
        rate_hz: frame rate of every camera (Hz), or camera name -> rate; the file's (or 100 Hz) otherwise.
        length_unit: unit of the file's translations for formats that do not fix one (Anipose uses its
            board's unit, often ``mm``): ``m``, ``cm`` or ``mm``. Qualisys files are always mm (fixed).

    Returns:
        The rig (camera2world in the file's world frame, metres).

    Raises:
        CameraError: missing file, invalid field, or an image size that does not fit (names file/camera).
    """
    if length_unit not in LENGTH_UNITS:
        msg = f'{path}: unknown length unit {length_unit!r}; expected one of {sorted(LENGTH_UNITS)}'
        raise CameraError(msg)
    rig = calibration_format(format).read(Path(path))
    if format == 'qca' and length_unit != 'm':
        msg = f'{path}: Qualisys files are in mm by definition; do not give a length unit ({length_unit!r})'
        raise CameraError(msg)
    scale = LENGTH_UNITS[length_unit]
    if scale != 1.0:
        cameras = []
        for cam in rig.cameras:
            pose = np.array(cam.camera2world)
            pose[:3, 3] *= scale
            cameras.append(cam.replace(camera2world=pose))
        rig = replace(rig, cameras=tuple(cameras))
    far = [(c.name, float(np.linalg.norm(c.center))) for c in rig.cameras if np.linalg.norm(c.center) > MAX_CAMERA_DISTANCE_M]
    if far:
        msg = (
            f'{path}: camera(s) {[n for n, _ in far]} are {max(d for _, d in far):.4g} {length_unit} from the origin; '
            f'the file is probably not in {length_unit} (give the unit, e.g. --length-unit mm)'
        )
        raise CameraError(msg)
    if rate_hz is not None:
        rates = rate_hz if isinstance(rate_hz, Mapping) else {c.name: float(rate_hz) for c in rig.cameras}
        unknown = sorted(set(rates) - set(rig.names))
        if unknown:
            msg = f'{path}: rate for unknown camera(s) {unknown}; cameras: {rig.names}'
            raise CameraError(msg)
        rig = replace(rig, cameras=tuple(c.replace(rate_hz=rates.get(c.name, c.rate_hz)) for c in rig.cameras))
    if image_sizes or size_rules:
        try:
            rig, _ = fit_rig_to_sizes(rig, image_sizes or {}, size_rules)
        except CameraError as err:
            msg = f'{path}: {err}'
            raise CameraError(msg) from err
    return rig


def export_calibration(rig: Rig, path: str | Path, format: str) -> list[Path]:  # noqa: A002
    """Write a rig in another tool's format.

    Args:
        rig: the rig.
        path: output file (or directory, for formats with one file per camera).
        format: a key of :data:`FORMATS` whose ``can_write`` is true.

    Returns:
        The files written.

    Raises:
        CameraError: the format cannot be written, or the file cannot.
    """
    fmt = calibration_format(format)
    if not fmt.can_write:
        writable = sorted(name for name, f in FORMATS.items() if f.can_write)
        msg = f'calibration format {format!r} is import-only; export formats: {writable}'
        raise CameraError(msg)
    return fmt.write(rig, Path(path))
