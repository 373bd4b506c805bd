"""``constrained-mocap calib``: import, export, compute and check camera calibrations.

Verbs (``constrained-mocap calib VERB --help``):

* ``import FILE --format F [--out RIG.yaml] [--video cam=VIDEO | --video-size cam=WxH] [--size-rule cam=RULE]``:
  another tool's calibration -> the project's rig YAML plus one ROS camera_calibration YAML per camera.
* ``export RIG --format F --out PATH``: a rig -> Pose2Sim/Anipose TOML, OpenCV FileStorage or ROS YAML files.
* ``intrinsics IMAGES_OR_VIDEO... --board checkerboard:COLSxROWS:SQUARE_M --out CAM.yaml``: OpenCV checkerboard
  calibration of one camera, with reprojection RMS, parameter uncertainties and warnings.
* ``extrinsics RIG (--board B --images cam=IMG[,IMG..] ... | --points POINTS.yaml) --out RIG.yaml``: camera
  poses from a board seen by several cameras (or surveyed points), bundle-adjusted over all cameras.
* ``check RIG --images cam=IMG ... [--point cam01=u,v cam02=u,v ...] --out check.png``: world axes, floor grid,
  the other cameras and triangulated points drawn over the images, with per-view reprojection errors.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from constrained_mocap_ros.camera.errors import CameraError
from constrained_mocap_ros.tools.ingest import parse_camera_items

__all__ = ['add_parser', 'board_images', 'run', 'video_properties', 'write_rig']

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

    p = verbs.add_parser(
        'intrinsics', help='calibrate one camera from checkerboard images or a video',
        description='Find the checkerboard (cv2.findChessboardCorners + cornerSubPix) in every image (or every '
        '--step-th video frame), calibrate (cv2.calibrateCameraExtended, or cv2.fisheye.calibrate for '
        'equidistant), print the reprojection RMS, the standard deviation of every parameter and warnings, '
        'and write a ROS camera_calibration YAML.',
    )
    p.add_argument('inputs', nargs='+', type=Path, metavar='IMAGES_OR_VIDEO',
                   help='image files, directories of images, or videos')
    p.add_argument('--board', required=True,
                   help='checkerboard:COLSxROWS:SQUARE_M (inner corners) or charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] (squares); m')
    p.add_argument('--out', type=Path, required=True, help='camera YAML to write')
    p.add_argument('--model', default='plumb_bob', choices=('plumb_bob', 'rational_polynomial', 'equidistant'),
                   help='distortion model (equidistant = fisheye)')
    p.add_argument('--fix-k3', action='store_true', help='keep k3 = 0 (advisable with few or flat views)')
    p.add_argument('--name', default=None, help='camera name (default: the --out file stem)')
    p.add_argument('--step', type=int, default=15, help='use every STEP-th frame of a video (default 15)')
    p.add_argument('--max-views', type=int, default=60, help='use at most this many views (evenly spread)')

    p = verbs.add_parser(
        'extrinsics', help='camera poses from a board seen by several cameras, or from surveyed points',
        description='With --board/--images: the i-th image (or --step-th video frame) of every camera shows the '
        'board at the same moment (snapshot i). With --points: a YAML with world: {name: [x, y, z]} (m) and '
        'pixels: {camera: {name: [u, v]}} (px). Poses come from solvePnP, chained over shared snapshots, then '
        'bundle-adjusted over all cameras and snapshots (scipy least_squares, Huber loss). Intrinsics are kept.',
    )
    p.add_argument('rig', help='rig with the intrinsics (path, shipped rig name or URL)')
    p.add_argument('--board', default=None, help='checkerboard:COLSxROWS:SQUARE_M or charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]')
    p.add_argument('--images', nargs='+', default=[], metavar='CAM=IMG[,IMG...]',
                   help='board images (or a video) per camera, in snapshot order')
    p.add_argument('--points', type=Path, default=None, help='YAML of surveyed world points and their pixels')
    p.add_argument('--step', type=int, default=30, help='use every STEP-th frame of videos (default 30)')
    p.add_argument('--out', type=Path, required=True, help='rig YAML to write (plus <stem>_cameras/)')

    p = verbs.add_parser(
        'check', help='draw the rig (axes, floor grid, other cameras, triangulated points) over real images',
        description='Draw the world axes, a floor grid and where the other cameras are over one image (or video '
        'frame) per camera, and triangulate the points given with --point (one --point per 3D point, with its '
        'pixel in two or more cameras), printing and drawing the reprojection error in every view.',
    )
    p.add_argument('rig', help='rig YAML (path, shipped rig name or URL)')
    p.add_argument('--images', nargs='+', required=True, metavar='CAM=IMG', help='an image or video per camera')
    p.add_argument('--frame', type=int, default=0, help='frame of the videos to use (default 0)')
    p.add_argument('--point', nargs='+', action='append', default=[], metavar='CAM=U,V',
                   help='one 3D point: its pixel in two or more cameras (repeat --point for more points)')
    p.add_argument('--out', type=Path, required=True, help='PNG to write')
    p.add_argument('--grid', type=float, default=3.0, help='floor grid half size (m, default 3)')
    p.add_argument('--grid-step', type=float, default=0.5, help='floor grid spacing (m, default 0.5)')
    p.add_argument('--floor-z', type=float, default=0.0, help='height of the floor grid (m, default 0)')
    p.add_argument('--height', type=int, default=960, help='height of each view in the PNG (px)')
    return parser


def video_properties(path: Path) -> tuple[int, int, float]:
    """``(width, height, fps)`` of a video (:mod:`constrained_mocap_ros.video` reader) or an image (fps 0).

    Raises:
        CameraError: an image OpenCV cannot read; VideoError: a missing or unreadable video.
    """
    from constrained_mocap_ros.video import open_frames

    if path.suffix.lower() in _image_suffixes():
        image = _read_image(path)
        return int(image.shape[1]), int(image.shape[0]), 0.0
    with open_frames(path, fps=1.0) as reader:
        return reader.info.width, reader.info.height, reader.info.fps


def _image_suffixes() -> tuple[str, ...]:
    from constrained_mocap_ros.video import IMAGE_SUFFIXES

    return IMAGE_SUFFIXES


def _read_image(path: Path):  # noqa: ANN202 - BGR image
    import cv2

    if not path.is_file():
        msg = f'{path}: no such file'
        raise CameraError(msg)
    image = cv2.imread(str(path))
    if image is None:
        msg = f'{path}: OpenCV cannot read this image'
        raise CameraError(msg)
    return image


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


def board_images(inputs: Sequence[Path], *, step: int = 15):  # noqa: ANN201 - yields (source, image)
    """``(source, BGR image)`` of every image file, image in a directory, and ``step``-th video frame.

    Images of a directory are named by file (so that a user sees which ones the board was not found in);
    videos are read by :func:`constrained_mocap_ros.video.open_frames`.

    Raises:
        CameraError: a missing input or an unreadable image; VideoError: an unreadable video.
    """
    from constrained_mocap_ros.video import open_frames

    suffixes = _image_suffixes()
    for path in inputs:
        if path.is_dir():
            files = sorted(p for p in path.iterdir() if p.suffix.lower() in suffixes)
            if not files:
                msg = f'{path}: directory has no images ({", ".join(suffixes)})'
                raise CameraError(msg)
        elif path.is_file():
            files = [path]
        else:
            msg = f'{path}: no such file or directory'
            raise CameraError(msg)
        for file in files:
            if file.suffix.lower() in suffixes:
                yield str(file.name), _read_image(file)
                continue
            with open_frames(file, fps=1.0) as reader:
                for frame in reader:
                    if frame.index % max(1, step) == 0:
                        yield f'{file.name}#{frame.index}', frame.image


def _run_intrinsics(args: argparse.Namespace) -> int:
    from constrained_mocap_ros.camera import write_calibration
    from constrained_mocap_ros.camera.board import calibrate_intrinsics, find_board, parse_board

    board = parse_board(args.board)
    detections, missed, size = [], [], None
    for source, image in board_images(args.inputs, step=args.step):
        image_size = (image.shape[1], image.shape[0])
        if size is None:
            size = image_size
        elif image_size != size:
            msg = f'{source}: image is {image_size[0]}x{image_size[1]}, the first was {size[0]}x{size[1]}; one camera, one size'
            raise CameraError(msg)
        points = find_board(image, board, source)
        if points is None:
            missed.append(source)
        else:
            detections.append(points)
    if len(detections) > args.max_views:
        keep = {round(i) for i in np.linspace(0, len(detections) - 1, args.max_views)}
        detections = [d for i, d in enumerate(detections) if i in keep]
    print(f'{board}: found in {len(detections)} image(s), not found in {len(missed)}' + (f' ({", ".join(missed[:8])}{" ..." if len(missed) > 8 else ""})' if missed else ''))
    if size is None:
        msg = 'intrinsics: no image in the inputs'
        raise CameraError(msg)
    result = calibrate_intrinsics(detections, size, model=args.model, name=args.name or _token(args.out.stem),
                                  fix_k3=args.fix_k3)
    print(result.report())
    path = write_calibration(args.out, result.camera)
    print(f'wrote {path}')
    return 0


def _token(text: str) -> str:
    from constrained_mocap_ros.camera.formats.base import camera_name_token

    return camera_name_token(text)


def _board_observations(rig, board, items: dict[str, str], step: int) -> list:  # noqa: ANN001
    from constrained_mocap_ros.camera.board import find_board
    from constrained_mocap_ros.camera.extrinsics import Observation

    observations = []
    for cam_name, value in items.items():
        cam = rig.camera(cam_name)
        paths = [Path(p) for p in value.split(',') if p]
        found = 0
        for snapshot, (source, image) in enumerate(board_images(paths, step=step)):
            if (image.shape[1], image.shape[0]) != cam.size:
                msg = (f'--images {cam_name}: {source} is {image.shape[1]}x{image.shape[0]} but camera {cam_name!r} '
                       f'is calibrated for {cam.width}x{cam.height} (fit the rig first: calib import --video-size)')
                raise CameraError(msg)
            points = find_board(image, board, source)
            if points is not None:
                observations.append(Observation(cam_name, snapshot, points.object_points, points.pixels, source))
                found += 1
        print(f'  {cam_name}: board found in {found} image(s)')
    return observations


def _point_observations(rig, path: Path) -> list:  # noqa: ANN001
    from constrained_mocap_ros.camera.calibration import load_yaml_mapping
    from constrained_mocap_ros.camera.extrinsics import Observation

    from constrained_mocap_ros.safe_yaml import read_text_file

    data = load_yaml_mapping(read_text_file(path, what='--points file', error=CameraError), str(path))
    world, pixels = data.get('world'), data.get('pixels')
    if not isinstance(world, dict) or not isinstance(pixels, dict):
        msg = f'{path}: expected mappings world: {{point: [x, y, z]}} and pixels: {{camera: {{point: [u, v]}}}}'
        raise CameraError(msg)
    observations = []
    for cam_name, seen in pixels.items():
        rig.camera(cam_name)
        if not isinstance(seen, dict):
            msg = f'{path}: pixels.{cam_name} must map point names to [u, v]'
            raise CameraError(msg)
        unknown = sorted(set(seen) - set(world))
        if unknown:
            msg = f'{path}: pixels.{cam_name} names point(s) {unknown} missing from world'
            raise CameraError(msg)
        names = sorted(seen)
        try:
            obj = np.array([world[n] for n in names], dtype=np.float64).reshape(-1, 3)
            px = np.array([seen[n] for n in names], dtype=np.float64).reshape(-1, 2)
        except (TypeError, ValueError) as err:
            msg = f'{path}: pixels.{cam_name} / world: points must be [x, y, z] (m) and pixels [u, v] (px)'
            raise CameraError(msg) from err
        observations.append(Observation(cam_name, 0, obj, px, str(path)))
    return observations


def _run_extrinsics(args: argparse.Namespace) -> int:
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.camera.board import parse_board
    from constrained_mocap_ros.camera.extrinsics import board_world_z_towards_cameras, calibrate_extrinsics

    rig = load_rig(args.rig)
    if (args.points is None) == (not args.images):
        msg = 'extrinsics: give either --board with --images, or --points'
        raise CameraError(msg)
    if args.points is not None:
        observations = _point_observations(rig, args.points)
        result = calibrate_extrinsics(rig, observations)
    else:
        if args.board is None:
            msg = 'extrinsics: --images needs --board'
            raise CameraError(msg)
        board = parse_board(args.board)
        if not board.orientation_is_unique:
            msg = (f'--board {args.board}: {board.cols} + {board.rows} inner corners is even, so the board looks the same '
                   'after a half turn and cameras cannot agree on its frame; use a board with cols + rows odd (e.g. 4x7)')
            raise CameraError(msg)
        observations = _board_observations(rig, board, parse_camera_items(args.images, '--images'), args.step)
        anchor = min((o.snapshot for o in observations), default=0,
                     key=lambda s: (-sum(o.snapshot == s for o in observations), s))
        result = board_world_z_towards_cameras(calibrate_extrinsics(rig, observations, anchor=anchor))
        print(f'world frame: the board in snapshot {anchor} (seen by '
              f'{sum(o.snapshot == anchor for o in observations)} camera(s)), origin at its first inner corner, '
              'x along its first row, z towards the cameras')
    print(result.report())
    written = write_rig(result.rig, args.out)
    print(f'wrote {written[0]}')
    return 0


def _frame(path: Path, frame: int):  # noqa: ANN202 - BGR image
    from constrained_mocap_ros.video import open_frames

    if path.suffix.lower() in _image_suffixes():
        return _read_image(path)
    with open_frames(path, fps=1.0) as reader:
        reader.skip(frame)
        found = reader.read()
    if found is None:
        msg = f'{path}: cannot read frame {frame}'
        raise CameraError(msg)
    return found.image


def _run_check(args: argparse.Namespace) -> int:
    import cv2

    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.camera.check import CheckStyle, check_sheet, draw_check, triangulate_picks
    from constrained_mocap_ros.tools.pose import parse_points

    rig = load_rig(args.rig)
    images = {cam: _frame(Path(p), args.frame) for cam, p in parse_camera_items(args.images, '--images').items()}
    for cam in images:
        rig.camera(cam)
    points = triangulate_picks(rig, [parse_points(items) for items in args.point])
    style = CheckStyle(grid_half_size_m=args.grid, grid_step_m=args.grid_step, floor_z_m=args.floor_z)
    drawn = [draw_check(image, rig.camera(cam), rig, points=points, style=style) for cam, image in images.items()]
    sheet = check_sheet(drawn, height=args.height, style=style)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), sheet):
        msg = f'{args.out}: cannot write the PNG'
        raise CameraError(msg)
    print(f'{rig.source or args.rig}: drew {len(images)} view(s) {list(images)}')
    for pt in points:
        errs = ', '.join(f'{cam} {e:.1f}' for cam, e in zip(pt.pixels, pt.result.errors))
        print(f'  {pt.label}: world {np.round(pt.result.point, 3).tolist()} m; reprojection error px: {errs}; '
              f'RMS {float(np.sqrt(np.mean(pt.result.errors ** 2))):.2f} px')
    if points:
        all_errors = np.concatenate([p.result.errors for p in points])
        print(f'  all points: RMS {float(np.sqrt(np.mean(all_errors ** 2))):.2f} px, max {float(all_errors.max()):.2f} px '
              f'over {len(all_errors)} view(s)')
    print(f'wrote {args.out}')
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
    verbs = {'import': _run_import, 'export': _run_export, 'intrinsics': _run_intrinsics, 'extrinsics': _run_extrinsics,
             'check': _run_check}
    return verbs[args.calib_verb](args)
