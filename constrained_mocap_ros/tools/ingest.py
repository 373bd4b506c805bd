"""``constrained-mocap ingest``: synchronised videos or image folders of a calibrated rig -> rosbag2.

The bag is what ``track`` (and ``run --bag``) read: ``/<cam>/image_raw`` (or ``/compressed``),
``/<cam>/camera_info``, ``/mocap/model`` and ``/mocap/rig``, stamped by video time
(:mod:`constrained_mocap_ros.video`).
"""
from __future__ import annotations

import argparse
import json
import sys

__all__ = ['add_parser', 'parse_camera_items', 'run']


def parse_camera_items(items: list[str], flag: str) -> dict[str, str]:
    """``CAM=VALUE`` items as a dict (a camera given twice is an error).

    Raises:
        VideoError: an item without ``=`` or a repeated camera, naming ``flag``.
    """
    from constrained_mocap_ros.video import VideoError

    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition('=')
        if not sep or not name.strip() or not value.strip():
            msg = f'{flag} {item!r}: expected CAM=VALUE'
            raise VideoError(msg)
        if name.strip() in out:
            msg = f'{flag}: camera {name.strip()!r} given twice'
            raise VideoError(msg)
        out[name.strip()] = value.strip()
    return out


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``ingest`` subcommand."""
    from constrained_mocap_ros.tools.synth import parse_resolution

    p = subparsers.add_parser(
        'ingest',
        help='write synchronised videos / image folders of a calibrated rig into a bag (video-time stamps)',
        description='Read one video file or image folder per camera in lockstep and write a rosbag2 '
        'with /<cam>/image_raw (or /compressed), /<cam>/camera_info (calibration adjusted for the '
        'resize), /mocap/model and /mocap/rig, stamped by video time (container timestamps, else '
        'frame index / fps). A frame size that differs from the calibration is refused.',
    )
    p.add_argument('--video', action='append', default=[], required=True, metavar='CAM=PATH',
                   help='camera name = video file, image folder or glob pattern (repeatable, one per camera)')
    p.add_argument('--rig', required=True, help='rig name or YAML file (e.g. written by calib import)')
    p.add_argument('--model', default='human', help='model name or YAML stored on /mocap/model (default human)')
    p.add_argument('--out', required=True, help='bag directory to create (must not exist)')
    size = p.add_mutually_exclusive_group()
    size.add_argument('--resolution', type=parse_resolution, default=None, metavar='WxH',
                      help='resize every image (and its calibration) to WxH')
    size.add_argument('--scale', type=float, default=None, metavar='S',
                      help="resize every image (and its calibration) by S, e.g. 0.25")
    p.add_argument('--offset', action='append', default=[], metavar='CAM=FRAMES',
                   help='skip the first FRAMES frames of CAM (align sources that started earlier; repeatable)')
    p.add_argument('--frames', type=int, default=None, metavar='N', help='at most N frame sets (default: all)')
    p.add_argument('--fps', type=float, default=None,
                   help="frame rate of image folders (default: the rig camera's rate_hz)")
    p.add_argument('--start', type=float, default=1.0, metavar='S',
                   help='stamp of the first frame set (s, default 1: tf2 reads a stamp of 0 as "latest")')
    p.add_argument('--compressed', action='store_true', help='write JPEG CompressedImage instead of rgb8')
    p.add_argument('--jpeg-quality', type=int, default=90, help='JPEG quality with --compressed (default 90)')
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='rosbag2 storage')
    p.add_argument('--json', action='store_true', help='print the summary as JSON (no progress bar)')
    return p


def run(args: argparse.Namespace) -> int:
    """Ingest with a progress bar; print frames, size, speed and the stored camera sizes."""
    from tqdm import tqdm

    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.model.loader import load_model
    from constrained_mocap_ros.video import VideoError, ingest_videos

    sources = parse_camera_items(args.video, '--video')
    offsets = {}
    for name, value in parse_camera_items(args.offset, '--offset').items():
        try:
            offsets[name] = int(value)
        except ValueError as err:
            msg = f'--offset {name}={value}: FRAMES must be an integer'
            raise VideoError(msg) from err
    if not args.start >= 0:
        msg = f'--start must be >= 0 s, got {args.start!r}'
        raise VideoError(msg)
    rig = load_rig(args.rig)
    model = load_model(args.model)
    with tqdm(total=None, unit='frame', desc='ingest', file=sys.stderr, disable=args.json) as bar:
        def progress(done: int, total: int | None) -> None:
            if total is not None and bar.total != total:
                bar.total = total
                bar.refresh()
            bar.update(done - bar.n)

        result = ingest_videos(
            sources, rig, args.out, model=model, resolution=args.resolution, scale=args.scale, offsets=offsets,
            frames=args.frames, compressed=args.compressed, jpeg_quality=args.jpeg_quality,
            start_ns=round(args.start * 1e9), fps=args.fps, storage=args.storage, progress=progress,
        )
    summary = {
        'path': str(result.path),
        'frames': result.frames,
        'images': result.images,
        'fps': result.fps,
        'seconds': round(result.seconds, 3),
        'frames_per_s': round(result.frames_per_s, 3),
        'images_per_s': round(result.images / max(result.seconds, 1e-9), 3),
        'bytes': result.bytes,
        'ended_by': result.ended_by,
        'cameras': {c.name: {'source': result.sources[c.name].path, 'size': f'{c.width}x{c.height}',
                             'source_size': f'{result.sources[c.name].width}x{result.sources[c.name].height}',
                             'stamp_fallbacks': result.stamp_fallbacks[c.name]} for c in result.rig},
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        sizes = ', '.join(f'{n} {c["source_size"]} -> {c["size"]}' for n, c in summary['cameras'].items())
        print(f'wrote {summary["path"]}: {result.frames} frame sets at {result.fps:g} fps, {result.images} images, '
              f'{result.bytes / 1e6:.2f} MB in {result.seconds:.1f} s = {result.frames_per_s:.2f} frame sets/s '
              f'({summary["images_per_s"]:.1f} images/s); {sizes}')
        fallbacks = {n: c['stamp_fallbacks'] for n, c in summary['cameras'].items() if c['stamp_fallbacks']}
        if fallbacks:
            print(f'note: frames stamped index/fps for want of container timestamps: {fallbacks}')
    return 0
