"""``constrained-mocap synth``: render a synthetic multi-camera rosbag2 with ground truth."""

from __future__ import annotations

import argparse
import json
import re

__all__ = ['add_parser', 'parse_resolution', 'run']

_RESOLUTION = re.compile(r'^(\d+)[xX](\d+)$')


def parse_resolution(text: str) -> tuple[int, int]:
    """``'WxH'`` -> ``(W, H)``; argparse type (raises ArgumentTypeError on bad text)."""
    m = _RESOLUTION.match(text.strip())
    if not m:
        msg = f'resolution must look like 640x480, got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    return int(m.group(1)), int(m.group(2))


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``synth`` subcommand."""
    parser = subparsers.add_parser(
        'synth',
        help='render a synthetic multi-camera rosbag2 (cyclist or snowboarder) with ground truth',
        description='Render the cyclist (lab) or snowboarder (outdoors) scene with exact ground truth '
        '(constraints hold to < 0.1 mm) in a calibrated rig and write a rosbag2: /<cam>/image_raw '
        '(or /compressed), /<cam>/camera_info, /ground_truth/joint_states, /ground_truth/tf, '
        '/mocap/model, /mocap/rig.',
    )
    parser.add_argument('--scene', choices=('cyclist', 'snowboard'), default='cyclist', help='scene (default cyclist)')
    parser.add_argument('--rig', default=None, help="rig name or file (default: lab4 for cyclist, outdoor7 for snowboard)")
    parser.add_argument('--frames', type=int, default=100, help='frame sets at the rig rate (default 100)')
    parser.add_argument('--resolution', type=parse_resolution, default=None, metavar='WxH',
                        help="image size, e.g. 320x240 (default: the rig's)")
    parser.add_argument('--out', required=True, help='bag directory to create (must not exist)')
    parser.add_argument('--seed', type=int, default=0, help='seed of motion variation, textures, noise (default 0)')
    parser.add_argument('--jitter-ms', type=float, default=0.0, help='per-camera stamp jitter std (ms, default 0)')
    parser.add_argument('--drop-rate', type=float, default=0.0, help='probability of dropping a camera frame')
    parser.add_argument('--compressed', action='store_true', help='write JPEG CompressedImage instead of rgb8')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='rosbag2 storage')
    parser.add_argument('--motion-blur', type=int, default=None, metavar='N',
                        help='sub-frame renders averaged per image (default: scene default; 1 = off)')
    parser.add_argument('--cadence-rpm', type=float, default=70.0, help='cyclist cadence (rpm, default 70)')
    parser.add_argument('--noise', type=float, default=3.0, help='sensor noise std (8-bit DN, default 3)')
    parser.add_argument('--jpeg-quality', type=int, default=90, help='JPEG quality with --compressed (default 90)')
    parser.add_argument('--contact-sheet', default=None, metavar='PNG',
                        help='also write one frame set (all cameras) as a PNG contact sheet')
    parser.add_argument('--sheet-frame', type=int, default=None, metavar='K',
                        help='frame set on the contact sheet (default: the middle one)')
    parser.add_argument('--perturb', default='none', metavar='NAME[+NAME]',
                        help='perturb the take (synth/perturb.py; details drawn from --perturb-seed, listed in the '
                        'summary): light = a step in every camera\'s exposure (gain 0.35-0.65) and colour cast '
                        '(0.75-1.25 per channel) at a frame in the 2nd quarter; noise = sensor noise 12 DN instead of '
                        '--noise; missing-camera = one camera delivers no images over the middle half of the take '
                        '(missing-camera-all: the whole take); combine with +, e.g. light+noise (default none)')
    parser.add_argument('--perturb-seed', type=int, default=None, metavar='S',
                        help='seed of the perturbation details: which camera, frame, gains (default --seed)')
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    return parser


def run(args: argparse.Namespace) -> int:
    """Generate the bag with a tqdm progress bar; print frames/s, size and GT constraint violation."""
    from tqdm import tqdm

    from constrained_mocap_ros.synth.scene import synthesize

    with tqdm(total=args.frames, unit='frame', desc=f'synth {args.scene}', disable=args.json) as bar:
        def progress(done: int) -> None:
            bar.update(done - bar.n)

        result = synthesize(
            args.scene, args.rig, args.frames, args.resolution, args.out, seed=args.seed,
            jitter_ms=args.jitter_ms, drop_rate=args.drop_rate, compressed=args.compressed,
            storage=args.storage, motion_blur=args.motion_blur, noise_sigma=args.noise,
            jpeg_quality=args.jpeg_quality, cadence_rpm=args.cadence_rpm, contact_sheet=args.contact_sheet, sheet_frame=args.sheet_frame,
            progress=progress, perturb=args.perturb, perturb_seed=args.perturb_seed,
        )
    summary = {
        'path': str(result.path),
        'frames': result.frames,
        'images': result.images,
        'seconds': round(result.seconds, 3),
        'frames_per_s': round(result.frames_per_s, 3),
        'images_per_s': round(result.images / max(result.seconds, 1e-9), 3),
        'bytes': result.bytes,
        'max_constraint_violation_mm': result.max_constraint_violation_m * 1e3,
        'perturbation': result.perturbation,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f'wrote {summary["path"]}: {result.frames} frame sets, {result.images} images, '
              f'{result.bytes / 1e6:.2f} MB in {result.seconds:.1f} s = {result.frames_per_s:.2f} frame sets/s '
              f'({summary["images_per_s"]:.1f} images/s); ground-truth max constraint violation '
              f'{summary["max_constraint_violation_mm"]:.2e} mm')
        if result.perturbation and result.perturbation['name'] != 'none':
            print(f'perturbation: {json.dumps(result.perturbation)}')
    return 0
