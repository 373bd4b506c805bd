"""``constrained-mocap track``: run the region tracker offline over a bag and write a result bag.

The result bag holds ``/joint_states`` (sensor_msgs/JointState, every model joint),
``/tf`` (tf2_msgs/TFMessage, world -> every segment frame), ``/mocap/diagnostics``
(std_msgs/String, one JSON object per frame: confidence, iterations, residuals, constraint
distances, lost flag, cameras used/missing, reasons, timings) and the model and rig YAML on
``/mocap/model`` and ``/mocap/rig``. It runs the same :class:`~constrained_mocap_ros.region.Tracker`
the ROS tracker node runs.

Initial pose, first match wins: ``--initial-pose FILE``; else, if the bag carries ground truth
and ``--no-truth-init`` is not given, the first ground-truth frame (the stand-in for the paper's
manual initialisation on synthetic bags); else the model's ``initial_pose``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from constrained_mocap_ros.sync import DEFAULT_SLOP_S

__all__ = ['DEFAULT_SLOP_MS', 'add_parser', 'load_model_for_bag', 'run', 'track_bag']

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
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def load_model_for_bag(bag: Any, name_or_path: str | None) -> Any:
    """The model: ``name_or_path`` (model name or YAML file) or the YAML stored in the bag."""
    from constrained_mocap_ros.model.loader import load_model, load_model_text
    from constrained_mocap_ros.region.errors import RegionError

    if name_or_path:
        return load_model(name_or_path)
    model_yaml, _ = bag.description()
    if model_yaml is None:
        msg = f'bag {bag.path}: no model stored on /mocap/model; pass --model'
        raise RegionError(msg)
    return load_model_text(model_yaml, source=f'{bag.path}:/mocap/model')


def parse_overrides(items: list[str], flag: str = '--set') -> dict[str, Any]:
    """``KEY=VALUE`` tracker-parameter items (YAML values) as a dict.

    Raises:
        RegionError: an item without ``=``, naming ``flag``.
    """
    import yaml

    from constrained_mocap_ros.region.errors import RegionError

    out = {}
    for item in items:
        if '=' not in item:
            msg = f'{flag} {item!r}: expected KEY=VALUE'
            raise RegionError(msg)
        key, value = item.split('=', 1)
        out[key.strip()] = yaml.safe_load(value)
    return out


def track_bag(args: argparse.Namespace) -> dict[str, Any]:
    """Run the tracker as the command does; returns a summary dict."""
    from dataclasses import replace

    from constrained_mocap_ros.bag import (
        GROUND_TRUTH_JOINT_STATES_TOPIC,
        GROUND_TRUTH_TF_TOPIC,
        BagReader,
        BagWriter,
        joint_state_to_msg,
        string_to_msg,
        tf_message_from_transforms,
    )
    from constrained_mocap_ros.bag.topics import DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, TF_TOPIC
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.eval.poses import read_pose_track
    from constrained_mocap_ros.region import Tracker, TrackerConfig, read_initial_pose, write_initial_pose
    from constrained_mocap_ros.region.errors import RegionError

    out = Path(args.out)
    if out.exists():
        msg = f'output {out} already exists'
        raise RegionError(msg)
    slop_ms = float(getattr(args, 'slop', DEFAULT_SLOP_MS))
    if not slop_ms >= 0.0:
        msg = f'--slop must be >= 0 ms, got {slop_ms!r}'
        raise RegionError(msg)
    with BagReader(args.bag) as bag:
        model = load_model_for_bag(bag, args.model)
        rig = load_rig(args.rig) if args.rig else bag.rig()
        if rig is None:
            msg = f'bag {args.bag}: no rig stored on /mocap/rig; pass --rig'
            raise RegionError(msg)
        cfg = TrackerConfig.from_yaml(args.config) if args.config else TrackerConfig()
        over = parse_overrides(args.set)
        if over:
            cfg = TrackerConfig.from_mapping({**cfg.to_dict(), **over}, source='--set')
        if args.no_constraints:
            cfg = replace(cfg, use_constraints=False)
        init_source = 'model initial_pose'
        initial = model.initial_pose
        has_truth = GROUND_TRUTH_JOINT_STATES_TOPIC in bag.topics and GROUND_TRUTH_TF_TOPIC in bag.topics
        if args.initial_pose:
            initial = read_initial_pose(args.initial_pose, model)
            init_source = f'initial-pose file {args.initial_pose}'
        elif has_truth and not args.no_truth_init:
            truth = read_pose_track(args.bag, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC,
                                    tf_topic=GROUND_TRUTH_TF_TOPIC)
            if truth:
                initial = truth[min(truth)]
                init_source = 'first ground-truth frame (manual initialisation stand-in)'
        if args.save_initial_pose:
            write_initial_pose(args.save_initial_pose, model, initial or model.tree.zero_pose())
        tracker = Tracker(model, list(rig), cfg, initial)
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
        try:
            with BagWriter(out) as writer:
                writer.write_description(bag.start_ns, model_yaml=model.yaml_text or None, rig_yaml=rig.to_yaml())
                for fs in bag.iter_frame_sets(rig.names, complete_only=False, slop_ns=round(slop_ms * 1e6)):
                    frame = dict(fs.messages)
                    res = tracker.process(frame, fs.stamp_ns)
                    stamp = fs.stamp_ns
                    writer.write(JOINT_STATES_TOPIC, joint_state_to_msg(model.joint_names, res.joint_angles, stamp), stamp)
                    writer.write(TF_TOPIC, tf_message_from_transforms(
                        {name: res.segment_frames[i] for i, name in enumerate(model.tree.segment_names)},
                        parent=world, stamp_ns=stamp), stamp)
                    writer.write(DIAGNOSTICS_TOPIC, string_to_msg(json.dumps(res.diagnostics())), stamp)
                    n += 1
                    lost += int(res.lost)
                    conf_sum += res.confidence
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(conf=f'{res.confidence:.2f}', lost=lost)
                    if args.max_frames and n >= args.max_frames:
                        break
        finally:
            groups = tracker.group_cameras
            tracker.close()  # its camera worker processes
        if bar is not None:
            bar.close()
    return {
        'frames': n,
        'frames_lost': lost,
        'mean_confidence': conf_sum / n if n else 0.0,
        'initial_pose': init_source,
        'constraints': [c.name for c in tracker.constraint_sets],
        'counters': dict(tracker.counters),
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
