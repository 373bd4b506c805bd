"""``constrained-mocap demo``: the main job (what ``make demo`` runs).

Replays the shipped sample bags (seven-camera snowboarder, then four-camera cyclist) through
bag_player -> tracker -> recorder as separate ROS 2 processes, with and without constraints,
evaluates both against the ground truth and writes one HTML report. ``--full`` first generates
and then tracks the longer 300-frame VGA sequences.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

__all__ = ['add_parser', 'run']


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``demo`` subcommand."""
    p = subparsers.add_parser(
        'demo', help='track the sample bags with and without constraints and write the report',
        description='Replay the sample bags through the ROS 2 pipeline (separate processes) with and '
        'without constraints, evaluate against ground truth, and write out/demo/report.html.')
    p.add_argument('--out', default=None, help='output folder (default: out/demo, with --real out/demo_real)')
    p.add_argument('--full', action='store_true',
                   help='generate and track the 300-frame VGA sequences instead of the 30-frame samples')
    p.add_argument('--bag', action='append', default=[], metavar='BAG',
                   help='track this bag instead of the samples (repeatable; synthetic bags with ground truth)')
    real = p.add_argument_group('real footage (--real: Pose2Sim\'s public recording, see tools/demo_real.py)')
    real.add_argument('--real', action='store_true',
                      help='fetch, calibrate, ingest, initialise and track the real 4-camera recording instead')
    real.add_argument('--data', default=None, metavar='DIR',
                      help='the unzipped Pose2Sim/Demo_SinglePerson folder (skips the download)')
    real.add_argument('--cache', default=None, metavar='DIR', help='download cache (default: OUT/cache)')
    real.add_argument('--init', default='auto', choices=('auto', 'manual'),
                      help='initialisation: auto (default: BlazePose keypoints triangulated and fitted, which then '
                      'also enter every solve) or manual (the committed clicks, silhouettes only)')
    real.add_argument('--frames', type=int, default=None, metavar='N', help='track at most N frame sets')
    real.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                      help='tracker parameter over the real-footage settings (repeatable)')
    real.add_argument('--cameras', default=None, metavar='CAM,CAM,...',
                      help='track with these cameras only (default: all four); the others are held out: the model is '
                      'projected into them and compared with their BlazePose detections in the report')
    real.add_argument('--scale', type=float, default=None,
                      help='ingest scale of the 1088x1920 videos (default 0.125)')
    real.add_argument('--keypoints-from', default='video', choices=('bag', 'video'),
                      help='keypoints of --init auto and of the keypoint rows: video (default: BlazePose on the full-size '
                      'videos) or bag (BlazePose on the ingested, scaled images)')
    real.add_argument('--scale-subject', action=argparse.BooleanOptionalAction, default=None,
                      help='scale the model to the subject from the keypoints first (model scale) and track that model '
                      '(default: with --init auto)')
    real.add_argument('--no-keypoint-check', action='store_true',
                      help='skip BlazePose on the full-size videos and the keypoint agreement of the result')
    return p


def run(args: argparse.Namespace) -> int:
    """Run the demo; prints progress, the wall time and the report path."""
    from constrained_mocap_ros.report.demo import DemoScene, full_scenes, run_demo, sample_scenes

    start = time.monotonic()
    if args.real:
        from constrained_mocap_ros.tools.demo_real import run_real_demo

        report = run_real_demo(Path(args.out or 'out/demo_real'), data_dir=args.data, cache_dir=args.cache,
                               frames=args.frames, overrides=args.set, init=args.init,
                               cameras=[c.strip() for c in args.cameras.split(',')] if args.cameras else (),
                               scale=args.scale, keypoint_check=not args.no_keypoint_check,
                               keypoints_from=args.keypoints_from, scale_subject=args.scale_subject,
                               progress=lambda line: print(line, flush=True))
        print(f'[demo-real] finished in {time.monotonic() - start:.1f} s wall time')
        print(f'[demo-real] report: {report}')
        return 0
    out = Path(args.out or 'out/demo')
    if args.bag:
        scenes = tuple(DemoScene(Path(b).name, Path(b).name, Path(b).resolve(), closeups=True) for b in args.bag)
    elif args.full:
        scenes = full_scenes(out)
    else:
        scenes = sample_scenes()
    report = run_demo(out, scenes, progress=lambda line: print(line, flush=True))
    print(f'[demo] finished in {time.monotonic() - start:.1f} s wall time')
    print(f'[demo] report: {report}')
    return 0
