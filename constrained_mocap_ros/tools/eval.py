"""``constrained-mocap eval``: accuracy of a tracking result bag against a ground-truth bag, or
its agreement with 2D keypoints on real footage.

With ``--truth``: prints and writes ``DIR/metrics.json`` and the plots of paper Figs. 10 and 12; what
is computed, how result and truth frames are matched and what counts as lost or missing is
described in :mod:`constrained_mocap_ros.eval.evaluation`
(:func:`~constrained_mocap_ros.eval.evaluation.evaluate`).

With ``--keypoints SRC --bag BAG`` (real footage, no ground truth): the model's joint centres
against the all-camera triangulation of the keypoints, and for every camera of BAG that the result
was tracked without (``track --cameras``) the model projected into it against its detections;
prints and writes ``DIR/keypoint_agreement.json`` and overlays of the fastest-moving frames
(:mod:`constrained_mocap_ros.eval.keypoint_agreement`). This module is the command.
"""
from __future__ import annotations

import argparse
import json

from constrained_mocap_ros.eval.evaluation import evaluate, expected_stamps, match_stamps, pedal_circles, stamp_tolerance_ns

__all__ = ['add_parser', 'evaluate', 'expected_stamps', 'match_stamps', 'pedal_circles', 'run', 'run_keypoint_agreement',
           'stamp_tolerance_ns']


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``eval`` subcommand."""
    p = subparsers.add_parser(
        'eval',
        help='evaluate a tracking result bag against ground truth (metrics.json + plots)',
        description='Compare /joint_states and /tf of RESULT_BAG with /ground_truth/* of the truth bag.',
    )
    p.add_argument('result', help='result bag written by `constrained-mocap track`')
    against = p.add_mutually_exclusive_group(required=True)
    against.add_argument('--truth', help='bag with /ground_truth/joint_states and /ground_truth/tf')
    against.add_argument('--keypoints', metavar='DIR|DETECTOR',
                         help='real footage: compare with 2D keypoints instead (a detector name such as blazepose, run on '
                         "--bag's images, or a folder of OpenPose JSON per camera, frame k = the bag's k-th frame set)")
    p.add_argument('--out', help='directory for metrics.json (keypoint_agreement.json) and the PNG plots (default: print only)')
    p.add_argument('--compare', help='second result bag (e.g. tracked with --no-constraints) for side-by-side numbers and Fig. 12')
    p.add_argument('--model', help='model name or YAML (default: from the result or truth bag)')
    p.add_argument('--stamp-tolerance', type=float, default=None, metavar='MS',
                   help='a result frame matches the nearest ground-truth stamp less than this away (ms; default '
                   'half the ground-truth frame period; 0: equal stamps only). A software-synchronised bag '
                   '(synth --jitter-ms) has image stamps off the ground-truth ones')
    kp = p.add_argument_group('keypoint agreement (with --keypoints)')
    kp.add_argument('--bag', help='the tracked input bag (frame sets, images, rig); required with --keypoints')
    kp.add_argument('--keypoint-rig', metavar='RIG',
                    help="rig YAML whose pixels the keypoint files are in (default: the bag's rig), e.g. the full-size "
                    '`calib import` rig when the JSON comes from `keypoints detect --video` on the full-size videos')
    kp.add_argument('--holdout', action='append', default=None, metavar='CAM',
                    help="camera to project the model into (repeatable; default: the bag's cameras the result was not "
                    'tracked with)')
    kp.add_argument('--within', type=float, default=100.0, metavar='MM',
                    help='a joint agrees in a frame when within this distance of the triangulation (mm, default 100)')
    kp.add_argument('--fast-frames', type=int, default=3, metavar='N',
                    help='with --out: overlays of the N frames where a limb moves fastest (default 3; 0: none)')
    kp.add_argument('--max-frames', type=int, default=0, metavar='N',
                    help="only the bag's first N frame sets (0: all), e.g. for a `track --max-frames N` result")
    kp.add_argument('--reference', choices=('leave-one-out', 'pairs'), default='leave-one-out',
                    help='the triangulation of the detections the model is compared with: leave-one-out (default: '
                    'view pairs, all views and views dropped one at a time, 15 px or 5 cm at the point) or pairs '
                    '(view pairs within 15 px only: the reference before 2026-12-23), keypoints/triangulate.py')
    kp.add_argument('--slop', type=float, default=None, metavar='MS',
                    help='frame-set grouping of the tracking run (ms; default the tracker\'s)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def run_keypoint_agreement(args: argparse.Namespace) -> dict:
    """``eval RESULT --keypoints SRC --bag BAG``: the numbers (and, with ``--out``, the JSON and overlays)."""
    from pathlib import Path

    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.eval.errors import EvalError
    from constrained_mocap_ros.eval.keypoint_agreement import evaluate_keypoint_agreement
    from constrained_mocap_ros.pipeline import resolve_tracking_inputs
    from constrained_mocap_ros.sync import DEFAULT_SLOP_S

    if not args.bag:
        raise EvalError('--keypoints needs --bag: the input bag the result was tracked from')
    if not args.within > 0:
        raise EvalError(f'--within {args.within}: expected a distance > 0 (mm)')
    slop_ms = DEFAULT_SLOP_S * 1e3 if args.slop is None else args.slop
    tracked = resolve_tracking_inputs(model=args.model, bag=args.result, truth_init=False)
    bag_rig = resolve_tracking_inputs(model=tracked.model, bag=args.bag, truth_init=False).rig
    holdout = args.holdout if args.holdout is not None else [c for c in bag_rig.names if c not in tracked.rig.names]
    keypoint_rig = load_rig(args.keypoint_rig) if args.keypoint_rig else None
    numbers, track = evaluate_keypoint_agreement(
        args.result, args.bag, args.keypoints, model=tracked.model, keypoint_rig=keypoint_rig, holdout=holdout,
        slop_ns=round(slop_ms * 1e6), within_m=args.within * 1e-3, max_frames=max(int(getattr(args, 'max_frames', 0) or 0), 0),
        reference=getattr(args, 'reference', 'leave-one-out'))
    numbers['tracked_cameras'] = list(tracked.rig.names)
    if args.out:
        import json

        from constrained_mocap_ros.report.real import fast_frame_overlays

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        if args.fast_frames > 0:
            numbers['fast_frames'] = fast_frame_overlays(args.bag, args.result, track, tracked.model, bag_rig, out,
                                                         count=args.fast_frames, slop_ns=round(slop_ms * 1e6))
        (out / 'keypoint_agreement.json').write_text(json.dumps(numbers, indent=2), encoding='utf-8')
    return numbers


def run(args: argparse.Namespace) -> int:
    """Run ``eval``; prints the metrics JSON (progress on stderr unless ``--no-progress``)."""
    args.progress = not getattr(args, 'no_progress', True)  # a Namespace built by hand: quiet
    if getattr(args, 'keypoints', None):
        print(json.dumps(run_keypoint_agreement(args), indent=2))
        return 0
    print(json.dumps(evaluate(args), indent=2))
    return 0
