"""``constrained-mocap track``: run the region tracker offline over a bag and write a result bag.

The result bag holds, per frame set, the messages the tracker node publishes
(:func:`~constrained_mocap_ros.pipeline.frame_messages`): ``/joint_states`` (sensor_msgs/JointState,
every model joint), ``/tf`` (tf2_msgs/TFMessage, world -> every segment frame),
``/mocap/root_pose`` (geometry_msgs/PoseStamped), ``/mocap/constraint_residuals``
(sensor_msgs/JointState, m), ``/mocap/diagnostics`` (std_msgs/String, one JSON object per frame:
confidence, iterations, residuals, constraint distances, lost flag, cameras used/missing, reasons,
timings), with ``--marker-every N`` also ``/mocap/markers``; and the model and rig YAML on
``/mocap/model`` and ``/mocap/rig``. It runs the same :class:`~constrained_mocap_ros.region.Tracker`
the ROS tracker node runs, from the same inputs
(:func:`~constrained_mocap_ros.pipeline.resolve_tracking_inputs`).

Initial pose, first match wins: ``--initial-pose FILE``; else, if the bag carries ground truth
and ``--no-truth-init`` is not given, the first ground-truth frame (the stand-in for the paper's
manual initialisation on synthetic bags); else the model's ``initial_pose``.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path
from typing import Any

from constrained_mocap_ros.sync import DEFAULT_SLOP_S

__all__ = ['DEFAULT_SLOP_MS', 'SKIPPED_IMAGE_KINDS', 'add_parser', 'run', 'track_bag']

#: Images skipped (and counted in the summary's ``skipped_images``) as the tracker node skips them:
#: a stamp not after the camera's previous one (also a duplicate), an unsupported encoding, bytes that
#: do not decode (a corrupt JPEG).
SKIPPED_IMAGE_KINDS = ('out_of_order', 'encoding', 'undecodable')

#: Default ``--slop`` (ms): the tracker node's ``slop`` default (:data:`constrained_mocap_ros.sync.DEFAULT_SLOP_S`),
#: so a software-synchronised bag (``synth --jitter-ms``) is grouped into frame sets offline as in the ROS pipeline.
DEFAULT_SLOP_MS = DEFAULT_SLOP_S * 1e3


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``track`` subcommand."""
    p = subparsers.add_parser(
        'track',
        help='track a bag offline with the region-based tracker and write a result bag',
        description='Run the region-based multi-camera tracker over BAG and write /joint_states, '
        '/tf and per-frame diagnostics (/mocap/diagnostics, JSON strings) to RESULT_BAG.',
    )
    p.add_argument('bag', help='input bag (directory or file)')
    p.add_argument('--out', required=True, help='result bag to create')
    p.add_argument('--model', help="model name or YAML file (default: the model stored in the bag)")
    p.add_argument('--rig', help="rig name or YAML file (default: the rig stored in the bag)")
    p.add_argument('--config', help='tracker parameter YAML (TrackerConfig keys)')
    p.add_argument('--no-constraints', action='store_true', help='switch all soft constraints off')
    p.add_argument('--initial-pose', help='initial-pose YAML file (see region/initial_pose.py)')
    p.add_argument('--no-truth-init', action='store_true',
                   help="do not initialise from the bag's first ground-truth frame")
    p.add_argument('--save-initial-pose', help='write the pose the run starts from as an initial-pose file')
    p.add_argument('--max-frames', type=int, default=0, help='stop after this many frame sets (0: all)')
    p.add_argument('--slop', type=float, default=DEFAULT_SLOP_MS, metavar='MS',
                   help='images of different cameras less than this apart form one frame set, grouped as the '
                   f'tracker node groups them (message_filters ApproximateTime; ms, default {DEFAULT_SLOP_MS:g} '
                   'as the tracker node; 0: equal stamps only)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override one tracker parameter (YAML value), repeatable')
    p.add_argument('--marker-every', type=int, default=0, metavar='N',
                   help='also write /mocap/markers every N-th frame set, as the tracker node publishes them (0: never)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def track_bag(args: argparse.Namespace) -> dict[str, Any]:
    """Run the tracker as the command does; returns a summary dict."""
    from dataclasses import replace

    from constrained_mocap_ros.bag import BagReader, BagWriter
    from constrained_mocap_ros.pipeline import frame_messages, resolve_tracking_inputs
    from constrained_mocap_ros.pipeline.markers import marker_geometry
    from constrained_mocap_ros.pipeline.parameters import parse_overrides
    from constrained_mocap_ros.region import Tracker, TrackerConfig, write_initial_pose
    from constrained_mocap_ros.region.errors import RegionError

    out = Path(args.out)
    if out.exists():
        msg = f'output {out} already exists'
        raise RegionError(msg)
    slop_ms = float(getattr(args, 'slop', DEFAULT_SLOP_MS))
    if not slop_ms >= 0.0:
        msg = f'--slop must be >= 0 ms, got {slop_ms!r}'
        raise RegionError(msg)
    marker_every = int(getattr(args, 'marker_every', 0))
    if marker_every < 0:
        msg = f'--marker-every must be >= 0, got {marker_every}'
        raise RegionError(msg)
    inputs = resolve_tracking_inputs(model=args.model, rig=args.rig, bag=args.bag,
                                     initial_pose_file=args.initial_pose, truth_init=not args.no_truth_init)
    model, rig, initial = inputs.model, inputs.rig, inputs.initial_pose
    with BagReader(args.bag) as bag:
        cfg = TrackerConfig.from_yaml(args.config) if args.config else TrackerConfig()
        over = parse_overrides(args.set)
        if over:
            cfg = TrackerConfig.from_mapping({**cfg.to_dict(), **over}, source='--set')
        if args.no_constraints:
            cfg = replace(cfg, use_constraints=False)
        if args.save_initial_pose:
            write_initial_pose(args.save_initial_pose, model, initial or model.tree.zero_pose())
        tracker = Tracker(model, list(inputs.cameras), cfg, initial)
        markers = marker_geometry(model) if marker_every else None
        total = bag.message_counts().get(f'/{rig.names[0]}/image_raw') or bag.message_counts().get(
            f'/{rig.names[0]}/image_raw/compressed') or None
        if args.max_frames:
            total = min(total or args.max_frames, args.max_frames)
        bar = None
        if not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(total=total, unit='frame', desc='track', file=sys.stderr)
        n = lost = 0
        conf_sum = 0.0
        world = rig.world_frame
        skipped = dict.fromkeys(SKIPPED_IMAGE_KINDS, 0)
        # Written under a temporary name and renamed when complete: a failed run leaves no
        # partial bag at --out that would block the rerun.
        partial = out.with_name(f'.{out.name}.partial-{os.getpid()}')
        try:
            with BagWriter(partial) as writer:
                writer.write_description(bag.start_ns, model_yaml=model.yaml_text or None, rig_yaml=rig.to_yaml())
                for fs in bag.iter_frame_sets(rig.names, complete_only=False, slop_ns=round(slop_ms * 1e6),
                                              skipped=skipped):
                    frame = dict(fs.messages)
                    res = tracker.process(frame, fs.stamp_ns)
                    # The tracker node counts the set before it publishes: the 1st, (N+1)th, ... get markers.
                    due = markers if marker_every and n % marker_every == 0 else None
                    writer.write_all(frame_messages(res, model, world_frame=world, markers=due).by_topic(), fs.stamp_ns)
                    n += 1
                    lost += int(res.lost)
                    conf_sum += res.confidence
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(conf=f'{res.confidence:.2f}', lost=lost)
                    if args.max_frames and n >= args.max_frames:
                        break
            partial.rename(out)
        except BaseException:
            shutil.rmtree(partial, ignore_errors=True)
            raise
        finally:
            groups = tracker.group_cameras
            tracker.close()  # its camera worker processes
        if bar is not None:
            bar.close()
    return {
        'frames': n,
        'frames_lost': lost,
        'mean_confidence': conf_sum / n if n else 0.0,
        'initial_pose': inputs.initial_pose_source,
        'constraints': [c.name for c in tracker.constraint_sets],
        'counters': dict(tracker.counters),
        'skipped_images': skipped,
        'camera_groups': groups,
        'solver_backend': tracker.stepper.backend,
        'slop_ms': slop_ms,
        'out': str(out),
    }


def run(args: argparse.Namespace) -> int:
    """Run ``track``; prints a JSON summary."""
    summary = track_bag(args)
    print(json.dumps(summary, indent=2))
    return 0
