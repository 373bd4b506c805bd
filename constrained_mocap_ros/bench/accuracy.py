"""``constrained-mocap bench accuracy``: tracking accuracy over resolutions, seeds and JPEG quality.

For every case (resolution x seed) a synthetic take is rendered (``synth`` in-process, into a
temporary bag; ``--jpeg-quality Q`` writes JPEG CompressedImage at quality Q, as ``synth
--compressed`` does) and tracked frame by frame with the :class:`~constrained_mocap_ros.region.Tracker`
``track`` runs, started from the first ground-truth pose. Per case it reports:

* MPJPE (mm): mean over frames of the per-frame mean joint-centre error, and the 95th percentile
  of the per-joint errors (:func:`~constrained_mocap_ros.eval.metrics.summarize`);
* joint-angle RMSE (deg) over all frames and joints, differences wrapped to (-pi, pi] so a
  continuous joint (the crank) is compared modulo 2 pi;
* gear (constraint) distances (mm): mean over all frames, and over the lost frames only (what the
  constraints hold while the body is uncertain);
* frames lost, and where in the take (frame index ranges);
* time per frame (ms, wall time of :meth:`Tracker.process`; on a loaded machine a rough number).

``--stride K`` / ``--gaps G1,G2,...`` track only every K-th frame set, or the sets at those gaps
(cycled; :mod:`._frame_drops`), as a live tracker that falls behind does; the numbers are over the
tracked sets, and ``gaps`` is in the JSON.

Prints one row per case and, with ``--json FILE``, writes every number. Rendering is most of the
time of a long take (a 1500-frame 7 x 320x240 snowboarder: ~42 min to render, ~10 min to track on a
loaded 2-core machine):
``--keep-bags DIR`` keeps each rendered take in ``DIR`` and tracks the one already there when the
same case (scene, rig, resolution, seed, frames, JPEG quality) is asked for again, e.g. to compare
``--set`` values on the same images.
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from ._frame_drops import describe_gaps, frame_gaps, gaps_arg, tracked_indices
from .tracker import resolution_arg

__all__ = ['add_parser', 'bench', 'frame_ranges', 'kept_bag_name', 'pose_metrics', 'run', 'track_case']

#: Each scene's default rig.
SCENE_RIGS = {'cyclist': 'lab4', 'snowboard': 'outdoor7'}


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``accuracy`` subparser."""
    p = subparsers.add_parser(
        'accuracy', help='tracking accuracy (MPJPE, joint angles, gear distances, lost frames) per resolution',
        description='Render synthetic takes at each resolution and seed, track them, and report MPJPE, '
        'joint-angle RMSE, gear distances, frames lost (and where) and time per frame.')
    p.add_argument('--scene', choices=sorted(SCENE_RIGS), default='cyclist')
    p.add_argument('--rig', help="rig name or YAML (default: the scene's rig, lab4 / outdoor7)")
    p.add_argument('--resolution', nargs='+', type=resolution_arg, default=[(320, 240), (640, 480)], metavar='WxH',
                   help='image sizes (default 320x240 640x480)')
    p.add_argument('--frames', type=int, default=60, help='frame sets per take (default 60)')
    p.add_argument('--seeds', nargs='+', type=int, default=[1], help='synth seeds (default 1)')
    p.add_argument('--jpeg-quality', type=int, metavar='Q',
                   help='write the images as JPEG of this quality (1-100; default raw rgb8)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override a tracker parameter (YAML value), repeatable')
    p.add_argument('--json', help='write the result JSON to this file')
    p.add_argument('--stride', type=int, default=1, metavar='K',
                   help='track every K-th frame set only (the drops of a live tracker that falls behind; default 1)')
    p.add_argument('--gaps', type=gaps_arg, default=None, metavar='G1,G2,...',
                   help='track the frame sets at these gaps (frames, cycled) instead of --stride, e.g. 10,13,17')
    p.add_argument('--keep-bags', metavar='DIR',
                   help='keep the rendered takes in DIR and reuse a take already there for the same case')
    return p


def frame_ranges(indices: list[int]) -> list[tuple[int, int]]:
    """Consecutive runs of sorted frame indices as ``(first, last)`` pairs, e.g. [1, 2, 5] -> [(1, 2), (5, 5)]."""
    out: list[tuple[int, int]] = []
    for i in indices:
        if out and i == out[-1][1] + 1:
            out[-1] = (out[-1][0], i)
        else:
            out.append((i, i))
    return out


def kept_bag_name(scene: str, rig_name: str, resolution: tuple[int, int], frames: int, seed: int,
                  jpeg_quality: int | None) -> str:
    """The directory name of a kept take (``--keep-bags``): every synth setting of the case."""
    images = f'jpeg{jpeg_quality}' if jpeg_quality is not None else 'raw'
    return f'{scene}_{Path(rig_name).stem}_{resolution[0]}x{resolution[1]}_seed{seed}_{frames}f_{images}'


def _render(scene: str, rig: Any, resolution: tuple[int, int], frames: int, seed: int, jpeg_quality: int | None,
            bag_path: Path) -> None:
    from constrained_mocap_ros.synth.scene import synthesize

    synthesize(scene, rig, frames, tuple(resolution), bag_path, seed=seed,
               compressed=jpeg_quality is not None, jpeg_quality=jpeg_quality or 90)


def track_case(
    scene: str, rig: Any, resolution: tuple[int, int], frames: int, seed: int, config: Any,
    jpeg_quality: int | None = None, keep: Path | None = None, gaps: tuple[int, ...] = (1,),
) -> dict[str, Any]:
    """Render one take, track it and measure it.

    Args:
        scene: 'cyclist' or 'snowboard'.
        rig: the rig (a :class:`~constrained_mocap_ros.camera.Rig`) or its name.
        resolution: ``(width, height)`` (px).
        frames: frame sets.
        seed: synth seed.
        config: the :class:`~constrained_mocap_ros.region.TrackerConfig`.
        jpeg_quality: JPEG quality of the images (None: raw).
        keep: the take's bag directory to keep (rendered there unless it exists; then tracked as
            it is). None: rendered into a temporary directory.
        gaps: track the frame sets at these gaps (cycled; :func:`._frame_drops.tracked_indices`),
            the others are skipped as a live tracker drops them. ``(1,)``: every set.

    Returns:
        The case's numbers (see the module docstring).
    """
    import numpy as np

    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.model.loader import load_model_text
    from constrained_mocap_ros.region import Tracker

    t0 = time.perf_counter()
    reused = keep is not None and keep.exists()
    with tempfile.TemporaryDirectory() as tmp:
        bag_path = keep if keep is not None else Path(tmp) / 'accuracy_bag'
        if keep is None:
            _render(scene, rig, resolution, frames, seed, jpeg_quality, bag_path)
        elif not reused:
            # Rendered beside it and renamed when complete: an interrupted render is never reused.
            partial = keep.with_name(keep.name + '.partial')
            shutil.rmtree(partial, ignore_errors=True)
            keep.parent.mkdir(parents=True, exist_ok=True)
            _render(scene, rig, resolution, frames, seed, jpeg_quality, partial)
            partial.rename(keep)
        with BagReader(bag_path) as bag:
            model = load_model_text(bag.description()[0], source=f'{bag_path}:/mocap/model')
            cameras = list(bag.rig())
        truth = read_pose_track(bag_path, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
        synth_s = time.perf_counter() - t0
        estimates, truths, lost, latency = [], [], [], []
        tracked = set(tracked_indices(frames, gaps))
        # The frame sets are decoded as they are tracked: a 1500-frame 7 x VGA take decoded at
        # once would hold ~10 GB of images.
        with Tracker(model, cameras, config, truth[min(truth)]) as tracker, BagReader(bag_path) as bag:
            for index, fs in enumerate(bag.iter_frame_sets(complete_only=False)):
                if index not in tracked:
                    continue
                t = time.perf_counter()
                res = tracker.process(dict(fs.messages), fs.stamp_ns)
                latency.append((time.perf_counter() - t) * 1e3)
                if fs.stamp_ns in truth:
                    estimates.append(res.pose)
                    truths.append(truth[fs.stamp_ns])
                    lost.append(bool(res.lost))
    lost_idx = [i for i, flag in enumerate(lost) if flag]
    lost_gear: dict[str, float] = {}
    for cset in model.constraints:
        d = [float(np.mean(model.constraint_distances(estimates[i])[cset.name])) * 1e3 for i in lost_idx]
        lost_gear[cset.name] = float(np.mean(d)) if d else float('nan')
    numbers = pose_metrics(model, estimates, truths, lost)
    return {
        'scene': scene,
        'resolution': f'{resolution[0]}x{resolution[1]}',
        'seed': seed,
        'jpeg_quality': jpeg_quality,
        'gaps': list(gaps),
        **{k: v for k, v in numbers.items() if k != 'mpjpe_per_frame_mm'},
        'gear_distance_lost_mm': lost_gear,
        'lost_ranges': frame_ranges(lost_idx),
        'mpjpe_per_frame_mm': numbers['mpjpe_per_frame_mm'],
        'time_per_frame_ms': float(np.mean(latency)) if latency else float('nan'),
        'synth_seconds': synth_s,
        'bag': str(keep) if keep is not None else None,
        'bag_reused': reused,
    }


def pose_metrics(model: Any, estimates: list, truths: list, lost: list[bool]) -> dict[str, Any]:
    """The accuracy numbers of a tracked take against its truth (``bench accuracy``, ``bench fusion``):
    frames, MPJPE mean / p95 / worst frame, joint-angle RMSE (wrapped), gear distances of the estimate
    and of the truth, frames lost and the per-frame MPJPE."""
    from constrained_mocap_ros.eval.metrics import joint_angle_rmse_deg, joint_position_errors_mm, summarize

    metrics = summarize(model, estimates, truths, lost=lost)
    errs = joint_position_errors_mm(model, estimates, truths)
    return {
        'frames': len(estimates),
        'mpjpe_mm': metrics['mpjpe_mm'],
        'p95_mm': metrics['p95_mm'],
        'max_frame_mpjpe_mm': metrics['max_frame_mpjpe_mm'],
        'joint_angle_rmse_deg': joint_angle_rmse_deg(estimates, truths),
        'gear_distance_mm': metrics['constraint_distance_mm'],
        'gear_distance_truth_mm': metrics['constraint_distance_truth_mm'],
        'frames_lost': int(sum(lost)),
        'mpjpe_per_frame_mm': [round(float(e), 2) for e in errs],
    }


def bench(args: argparse.Namespace) -> dict[str, Any]:
    """Run every case; returns the result dict (``cases``: one entry per resolution and seed)."""
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.pipeline.errors import PipelineError
    from constrained_mocap_ros.pipeline.parameters import parse_overrides
    from constrained_mocap_ros.region import TrackerConfig

    if args.frames < 2:
        raise SystemExit(f'--frames must be >= 2, got {args.frames}')
    if args.jpeg_quality is not None and not 1 <= args.jpeg_quality <= 100:
        raise SystemExit(f'--jpeg-quality must be 1-100, got {args.jpeg_quality}')
    try:
        overrides = parse_overrides(args.set, '--set')
    except PipelineError as err:
        raise SystemExit(str(err)) from err
    config = TrackerConfig.from_mapping({**TrackerConfig().to_dict(), **overrides}, source='--set')
    rig_name = args.rig or SCENE_RIGS[args.scene]
    rig = load_rig(rig_name)
    keep_dir = Path(args.keep_bags) if args.keep_bags else None

    def kept(res: tuple[int, int], seed: int) -> Path | None:
        if keep_dir is None:
            return None
        return keep_dir / kept_bag_name(args.scene, rig_name, res, args.frames, seed, args.jpeg_quality)

    gaps = frame_gaps(args.stride, args.gaps)
    cases = [track_case(args.scene, rig, tuple(res), args.frames, seed, config, args.jpeg_quality, kept(tuple(res), seed),
                        gaps)
             for res in args.resolution for seed in args.seeds]
    return {'benchmark': 'accuracy', 'scene': args.scene, 'rig': rig_name, 'overrides': overrides, 'gaps': list(gaps),
            'cases': cases}


def run(args: argparse.Namespace) -> int:
    """Run, print one row per case and write ``--json``."""
    result = bench(args)
    gaps = result['gaps']
    if gaps != [1]:
        print(describe_gaps(gaps))
    print(f"{'scene':>9} {'size':>9} {'seed':>4} {'jpeg':>4} {'frames':>6} {'mpjpe':>6} {'p95':>6} {'ang_rmse':>8} "
          f"{'gear_mm':>7} {'gear_lost':>9} {'lost':>4} {'ms/frame':>8}  lost frames")
    for c in result['cases']:
        gear = max(c['gear_distance_mm'].values(), default=float('nan'))
        gear_lost = max(c['gear_distance_lost_mm'].values(), default=float('nan'))
        where = ' '.join(f'{a}' if a == b else f'{a}-{b}' for a, b in c['lost_ranges'])
        print(f"{c['scene']:>9} {c['resolution']:>9} {c['seed']:>4} {c['jpeg_quality'] or '-':>4} {c['frames']:>6} "
              f"{c['mpjpe_mm']:6.1f} {c['p95_mm']:6.1f} {c['joint_angle_rmse_deg']:8.2f} {gear:7.2f} {gear_lost:9.2f} "
              f"{c['frames_lost']:>4} {c['time_per_frame_ms']:8.0f}  {where}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2), encoding='utf-8')
    return 0
