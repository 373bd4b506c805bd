"""``constrained-mocap track``: run the region tracker offline over a bag and write a result bag.

The result bag holds, per frame set, the messages the tracker node publishes
(:func:`~constrained_mocap_ros.pipeline.frame_messages`): ``/joint_states`` (sensor_msgs/JointState,
every model joint), ``/tf`` (tf2_msgs/TFMessage, world -> every segment frame),
``/mocap/root_pose`` (geometry_msgs/PoseStamped), ``/mocap/constraint_residuals``
(sensor_msgs/JointState, m), ``/mocap/diagnostics`` (std_msgs/String, one JSON object per frame:
confidence, iterations, residuals, constraint distances, lost flag, cameras used/missing, reasons,
timings), with ``--marker-every N`` also ``/mocap/markers``; and, latched, the model and rig YAML on
``/mocap/model`` and ``/mocap/rig``, the URDF on ``/robot_description`` and the cameras on
``/tf_static``. ``--set tf_mode=root`` writes only world -> root segment on ``/tf`` (for
robot_state_publisher), ``--set publish_tf=false`` no ``/tf``: ``--set`` takes the tracker core's
parameters and the tracker node's output parameters (:data:`OFFLINE_NODE_PARAMETERS`), with the
same meaning as ``run --set`` and the node. It runs the same :class:`~constrained_mocap_ros.region.Tracker`
the ROS tracker node runs, from the same inputs
(:func:`~constrained_mocap_ros.pipeline.resolve_tracking_inputs`).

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

__all__ = ['DEFAULT_SLOP_MS', 'OFFLINE_NODE_PARAMETERS', 'SKIPPED_IMAGE_KINDS', 'add_parser', 'run', 'track_bag',
           'track_overrides']

#: Tracker node parameters (pipeline.TrackerNodeConfig) that ``track --set`` also takes: what the
#: result bag carries (``slop`` in s replaces ``--slop``, ``marker_every`` ``--marker-every``).
OFFLINE_NODE_PARAMETERS = ('slop', 'marker_every', 'publish_tf', 'tf_mode', 'publish_description')

#: Images skipped as the tracker node skips them: a stamp not after the camera's previous one (also a
#: duplicate), an unsupported encoding, bytes that do not decode (a corrupt JPEG). Counted per kind in
#: the summary's ``skipped_images`` (per camera in ``skipped_images_by_camera``) and, per frame, in the
#: ``skipped_images`` and ``reasons`` of the next /mocap/diagnostics record (pipeline.SkippedImages).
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
    p.add_argument('--cameras', default=None, metavar='CAM,CAM,...',
                   help="track with these rig cameras only (comma-separated; default: all), e.g. to hold one "
                   "out for `eval --keypoints ... --holdout CAM`; the keypoint initialisation and rows use them too")
    p.add_argument('--initial-pose', help='initial-pose YAML file (see region/initial_pose.py)')
    p.add_argument('--init', choices=['auto'], help='auto: initialise from 2D keypoints (--keypoints; keypoints/autoinit.py)')
    p.add_argument('--keypoints', default='simulated', metavar='DIR|simulated|DETECTOR',
                   help='keypoint source of --init auto and of the keypoint rows (--set keypoint_weight=W): OpenPose JSON '
                   'folders, the simulated detector (synthetic bags) or a detector name')
    p.add_argument('--keypoint-rig', metavar='RIG',
                   help="rig YAML whose pixels the --keypoints files are in (default: the bag's), e.g. the full-size "
                   '`calib import` rig when the JSON comes from `keypoints detect --video` on the full-size videos')
    p.add_argument('--no-truth-init', action='store_true',
                   help="do not initialise from the bag's first ground-truth frame")
    p.add_argument('--save-initial-pose', help='write the pose the run starts from as an initial-pose file')
    p.add_argument('--max-frames', type=int, default=0, help='stop after this many frame sets (0: all)')
    p.add_argument('--slop', type=float, default=DEFAULT_SLOP_MS, metavar='MS',
                   help='images of different cameras less than this apart form one frame set, grouped as the '
                   f'tracker node groups them (message_filters ApproximateTime; ms, default {DEFAULT_SLOP_MS:g} '
                   'as the tracker node; 0: equal stamps only)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override one tracker parameter (YAML value; KEY:=VALUE also works), repeatable; as on '
                   f'`run --set`: the core parameters and {", ".join(OFFLINE_NODE_PARAMETERS)} '
                   '(e.g. tf_mode=root: /tf has world -> root segment only, for robot_state_publisher)')
    p.add_argument('--marker-every', type=int, default=0, metavar='N',
                   help='also write /mocap/markers every N-th frame set, as the tracker node publishes them (0: never)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def track_overrides(items: list[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``--set`` items as ``(core overrides, node overrides)``, typed and checked.

    Raises:
        PipelineError: an unknown key, or a node parameter ``track`` does not use.
        MocapError: a value the config dataclasses reject.
    """
    import dataclasses

    from constrained_mocap_ros.pipeline import PipelineError, TrackerNodeConfig
    from constrained_mocap_ros.pipeline.parameters import parameter_specs, parse_overrides, typed_overrides
    from constrained_mocap_ros.region import TrackerConfig

    core_keys = [f.name for f in dataclasses.fields(TrackerConfig)]
    over = parse_overrides(items)
    for key in over:
        if key in core_keys or key in OFFLINE_NODE_PARAMETERS:
            continue
        used = f'it takes the core parameters and {", ".join(OFFLINE_NODE_PARAMETERS)}'
        if key in {f.name for f in dataclasses.fields(TrackerNodeConfig)}:
            msg = f'--set {key}: a tracker node parameter that the offline track does not use ({used})'
        else:
            msg = f'--set {key}: unknown parameter ({used}: {", ".join(core_keys)})'
        raise PipelineError(msg)
    over = typed_overrides(over, parameter_specs(TrackerConfig) + parameter_specs(TrackerNodeConfig))
    node = {k: v for k, v in over.items() if k in OFFLINE_NODE_PARAMETERS}
    TrackerNodeConfig(**node)  # checks ranges and choices
    return {k: v for k, v in over.items() if k in core_keys}, node


def tracked_cameras(args: argparse.Namespace) -> list[str]:
    """The camera names of ``--cameras`` (empty: every rig camera).

    Raises:
        PipelineError: an empty name or a name given twice.
    """
    from constrained_mocap_ros.pipeline import PipelineError

    text = getattr(args, 'cameras', None)
    if not text:
        return []
    names = [n.strip() for n in str(text).split(',')]
    if any(not n for n in names) or len(set(names)) != len(names):
        msg = f'--cameras {text!r}: expected distinct comma-separated camera names'
        raise PipelineError(msg)
    return names


def track_bag(args: argparse.Namespace) -> dict[str, Any]:
    """Run the tracker as the command does; returns a summary dict."""
    from dataclasses import replace

    from constrained_mocap_ros.bag import BagReader, complete_bag
    from constrained_mocap_ros.pipeline import SkippedImages, description_messages, frame_messages, resolve_tracking_inputs
    from constrained_mocap_ros.pipeline.markers import marker_geometry
    from constrained_mocap_ros.region import Tracker, TrackerConfig, write_initial_pose
    from constrained_mocap_ros.region.errors import RegionError

    out = Path(args.out)
    if out.exists():
        msg = f'output {out} already exists'
        raise RegionError(msg)
    from constrained_mocap_ros.pipeline import TrackerNodeConfig

    over, node_over = track_overrides(list(getattr(args, 'set', [])))
    slop_ms = node_over['slop'] * 1e3 if 'slop' in node_over else float(getattr(args, 'slop', DEFAULT_SLOP_MS))
    if not slop_ms >= 0.0:
        msg = f'--slop must be >= 0 ms, got {slop_ms!r}'
        raise RegionError(msg)
    marker_every = int(node_over.get('marker_every', getattr(args, 'marker_every', 0)))
    if marker_every < 0:
        msg = f'--marker-every must be >= 0, got {marker_every}'
        raise RegionError(msg)
    node = TrackerNodeConfig(**{k: v for k, v in node_over.items() if k in ('publish_tf', 'tf_mode', 'publish_description')})
    inputs = resolve_tracking_inputs(model=args.model, rig=args.rig, bag=args.bag, cameras=tracked_cameras(args),
                                     initial_pose_file=args.initial_pose, truth_init=not args.no_truth_init)
    model, initial = inputs.model, inputs.initial_pose
    rig = inputs.rig.subset([c.name for c in inputs.cameras])
    with BagReader(args.bag) as bag:
        cfg = TrackerConfig.from_yaml(args.config) if args.config else TrackerConfig()
        if over:
            cfg = TrackerConfig.from_mapping({**cfg.to_dict(), **over}, source='--set')
        if args.no_constraints:
            cfg = replace(cfg, use_constraints=False)
        kp_cameras = list(inputs.cameras)
        if getattr(args, 'keypoint_rig', None):
            from constrained_mocap_ros.camera import load_rig
            from constrained_mocap_ros.keypoints.source import keypoint_cameras

            kp_cameras = keypoint_cameras(inputs.cameras, load_rig(args.keypoint_rig))
        if getattr(args, 'init', None) == 'auto' and not args.initial_pose:
            from constrained_mocap_ros.camera import Rig
            from constrained_mocap_ros.keypoints.autoinit import initial_pose_for_bag

            found = initial_pose_for_bag(args.bag, model, Rig(rig.name, tuple(kp_cameras), rig.world_frame), args.keypoints,
                                         slop_ns=round(slop_ms * 1e6))
            initial, inputs = found.pose, inputs._replace(initial_pose_source=f'keypoints {args.keypoints}: {found.describe()}')
        if args.save_initial_pose:
            write_initial_pose(args.save_initial_pose, model, initial or model.tree.zero_pose())
        tracker = Tracker(model, list(inputs.cameras), cfg, initial)
        feed = None
        if cfg.keypoint_weight > 0:  # keypoint rows in every solve (--set keypoint_weight=W)
            from constrained_mocap_ros.keypoints.feed import open_keypoint_feed

            feed = open_keypoint_feed(args.keypoints, model, kp_cameras, bag_path=args.bag)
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
        skipped = SkippedImages()
        # Renamed to --out when complete: a failed run leaves no partial bag there (bag.complete_bag).
        try:
            with complete_bag(out) as writer:
                writer.write_description(bag.start_ns, model_yaml=model.yaml_text or None, rig_yaml=rig.to_yaml())
                if node.publish_description:
                    writer.write_all(description_messages(model, rig, world_frame=world, stamp_ns=bag.start_ns)
                                     .by_topic(), bag.start_ns)
                for fs in bag.iter_frame_sets(rig.names, complete_only=False, slop_ns=round(slop_ms * 1e6),
                                              skipped=skipped.totals):
                    frame = dict(fs.messages)
                    if feed is None:
                        res = tracker.process(frame, fs.stamp_ns)
                    else:  # keypoint rows; re-initialised from the keypoints when they keep disagreeing
                        res = tracker.process(frame, fs.stamp_ns, feed.rows(n, fs.stamp_ns, frame, tracker.pose))
                        feed.after(res, tracker)
                    # The tracker node counts the set before it publishes: the 1st, (N+1)th, ... get markers.
                    due = markers if marker_every and n % marker_every == 0 else None
                    msgs = frame_messages(res, model, world_frame=world, markers=due, tf_mode=node.tf_mode,
                                          publish_tf=node.publish_tf, skipped_images=skipped.take())
                    writer.write_all(msgs.by_topic(), fs.stamp_ns)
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
        'initial_pose': inputs.initial_pose_source,
        'constraints': [c.name for c in tracker.constraint_sets],
        'counters': dict(tracker.counters),
        'skipped_images': skipped.by_kind(SKIPPED_IMAGE_KINDS),
        'skipped_images_by_camera': {cam: dict(sorted(kinds.items())) for cam, kinds in sorted(skipped.totals.items())},
        'camera_groups': groups,
        'cameras': rig.names,
        'keypoints': dict(feed.counters) if feed else None,
        'solver_backend': tracker.stepper.backend,
        'slop_ms': slop_ms,
        'tf_mode': node.tf_mode if node.publish_tf else 'off',
        'out': str(out),
    }


def run(args: argparse.Namespace) -> int:
    """Run ``track``; prints a JSON summary."""
    summary = track_bag(args)
    print(json.dumps(summary, indent=2))
    return 0
