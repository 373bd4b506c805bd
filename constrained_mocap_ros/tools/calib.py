"""``constrained-mocap calib``: import, export, compute and check camera calibrations.

Verbs (``constrained-mocap calib VERB --help``):

* ``import FILE --format F [--out RIG.yaml] [--video cam=VIDEO | --video-size cam=WxH] [--size-rule cam=RULE]``:
  another tool's calibration -> the project's rig YAML plus one ROS camera_calibration YAML per camera.
* ``export RIG --format F --out PATH``: a rig -> Pose2Sim/Anipose TOML, OpenCV FileStorage or ROS YAML files.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from constrained_mocap_ros.camera.errors import CameraError

__all__ = ['add_parser', 'parse_camera_items', 'run', 'video_properties', 'write_rig']

IMPORT_FORMATS = ('qca', 'pose2sim', 'anipose', 'opencv', 'ros')
EXPORT_FORMATS = ('pose2sim', 'anipose', 'opencv', 'ros')


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``calib`` subcommand and its verbs."""
    parser = subparsers.add_parser(
        'calib',
        help='import/export/compute/check camera calibrations (Qualisys, Pose2Sim, OpenCV, ROS)',
        description='Camera calibration tools. See the README section "Calibration".',
    )
    verbs = parser.add_subparsers(dest='calib_verb', metavar='VERB', required=True)

    p = verbs.add_parser(
        'import', help="another tool's calibration -> rig YAML + per-camera ROS YAML",
        description='Read a calibration file and write the rig YAML (self-contained) and, in '
        '<RIG stem>_cameras/, one camera_calibration_parsers YAML per camera. Image sizes given with '
        '--video/--video-size are fitted by the size rule (README "Calibration"): a uniform scale is '
        'applied to K, anything else is refused unless --size-rule says what happened.',
    )
    p.add_argument('file', type=Path, help='calibration file')
    p.add_argument('--format', required=True, choices=IMPORT_FORMATS, help='file format')
    p.add_argument('--out', type=Path, default=None, help='rig YAML to write (default: <file stem>_rig.yaml)')
    p.add_argument('--video', action='append', default=[], metavar='CAM=VIDEO',
                   help='video (or image) of a camera: its size is fitted, its frame rate used (repeatable)')
    p.add_argument('--video-size', action='append', default=[], metavar='CAM=WxH',
                   help='size of the images a camera delivers, px (repeatable)')
    p.add_argument('--size-rule', action='append', default=[], metavar='CAM=RULE',
                   help='what happened when a size is not a uniform scale: stretch, crop or crop:X,Y (repeatable)')
    p.add_argument('--rate', type=float, default=None, help='frame rate of every camera (Hz; default: the video\'s or 100)')
    p.add_argument('--name', default=None, help='rig name (default: from the file)')
    p.add_argument('--length-unit', default='m', choices=('m', 'cm', 'mm'),
                   help='unit of the translations in the file (Anipose: its board unit); qca is always mm')

    p = verbs.add_parser(
        'export', help='a rig -> Pose2Sim/Anipose TOML, OpenCV FileStorage or ROS camera YAML',
        description='Write a rig (file, package rig name or URL) in another tool\'s format. ros writes a directory '
        'with one camera_calibration YAML per camera and a rig.yaml referencing them.',
    )
    p.add_argument('rig', help='rig YAML (path, bare name of a shipped rig, or URL)')
    p.add_argument('--format', required=True, choices=EXPORT_FORMATS, help='output format')
    p.add_argument('--out', type=Path, required=True,
                   help='output file (.toml; .yml/.yaml/.xml for opencv) or directory (ros)')
    return parser


def parse_camera_items(items: Sequence[str], flag: str) -> dict[str, str]:
    """``CAM=VALUE`` items -> dict.

    Raises:
        CameraError: an item without ``=`` or a camera given twice (names the flag).
    """
    out: dict[str, str] = {}
    for item in items:
        cam, sep, value = item.partition('=')
        if not sep or not cam or not value:
            msg = f'{flag} {item!r}: expected CAM=VALUE'
            raise CameraError(msg)
        if cam in out:
            msg = f'{flag}: camera {cam!r} given twice'
            raise CameraError(msg)
        out[cam] = value
    return out


def video_properties(path: Path) -> tuple[int, int, float]:
    """``(width, height, fps)`` of a video or an image (fps 0 for an image).

    Raises:
        CameraError: the file is missing or OpenCV cannot read it.
    """
    import cv2

    if not path.is_file():
        msg = f'video {path}: no such file'
        raise CameraError(msg)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED) if path.suffix.lower() in {'.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff'} else None
    if image is not None:
        return int(image.shape[1]), int(image.shape[0]), 0.0
    capture = cv2.VideoCapture(str(path))
    try:
        ok, frame = capture.read()
        if not ok or frame is None:
            msg = f'video {path}: OpenCV cannot read a frame'
            raise CameraError(msg)
        fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
        return int(frame.shape[1]), int(frame.shape[0]), fps
    finally:
        capture.release()


def write_rig(rig, out: Path) -> list[Path]:  # noqa: ANN001 - Rig imported lazily
    """Write the rig YAML and one ROS camera YAML per camera in ``<out stem>_cameras/``.

    Returns:
        The files written (rig first).
    """
    from constrained_mocap_ros.camera import write_calibration

    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(rig.to_yaml(), encoding='utf-8')
    except OSError as err:
        msg = f'rig {out}: cannot write: {err.strerror or err}'
        raise CameraError(msg) from err
    camera_dir = out.parent / f'{out.stem}_cameras'
    return [out] + [write_calibration(camera_dir / f'{cam.name}.yaml', cam) for cam in rig.cameras]


def _run_import(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from constrained_mocap_ros.camera.formats import fit_rig_to_sizes, import_calibration, parse_size

    sizes = {cam: parse_size(v, f'--video-size {cam}') for cam, v in parse_camera_items(args.video_size, '--video-size').items()}
    rates: dict[str, float] = {}
    for cam, video in parse_camera_items(args.video, '--video').items():
        if cam in sizes:
            msg = f'camera {cam!r}: give --video or --video-size, not both'
            raise CameraError(msg)
        width, height, fps = video_properties(Path(video))
        sizes[cam] = (width, height)
        if fps > 0:
            rates[cam] = fps
    rules = parse_camera_items(args.size_rule, '--size-rule')
    rig = import_calibration(args.file, args.format, rate_hz=args.rate if args.rate is not None else (rates or None),
                             length_unit=args.length_unit)
    if args.name:
        rig = replace(rig, name=args.name)
    try:
        rig, actions = fit_rig_to_sizes(rig, sizes, rules)
    except CameraError as err:
        msg = f'{args.file}: {err}'
        raise CameraError(msg) from err
    out = args.out or args.file.parent / f'{args.file.name.split(".")[0]}_rig.yaml'
    written = write_rig(rig, out)
    print(f'{args.file} ({args.format}): {len(rig)} camera(s) {rig.names}')
    for cam in rig.cameras:
        print(f'  {cam!r}')
    for action in actions:
        print(f'  size: {action}')
    unsized = [c.name for c in rig.cameras if c.name not in sizes]
    if unsized:
        print(f'  size: not checked against images for {unsized} (give --video or --video-size)')
    print(f'wrote {written[0]} and {len(written) - 1} camera file(s) in {written[1].parent if len(written) > 1 else "-"}')
    return 0


def _run_export(args: argparse.Namespace) -> int:
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.camera.formats import export_calibration

    rig = load_rig(args.rig)
    written = export_calibration(rig, args.out, args.format)
    print(f'{rig.source or args.rig}: {len(rig)} camera(s) {rig.names} -> {args.format}')
    for path in written:
        print(f'  wrote {path}')
    return 0


def run(args: argparse.Namespace) -> int:
    """Run a ``calib`` verb."""
    return {'import': _run_import, 'export': _run_export}[args.calib_verb](args)
