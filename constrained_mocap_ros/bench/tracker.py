"""``constrained-mocap bench tracker``: multi-view frames per second of the region tracker.

Renders a short synthetic sequence (snowboard scene in a subset of the ``outdoor7`` rig, or the
cyclist in ``lab4`` for up to 4 cameras with ``--scene cyclist``) once, keeps the decoded frame sets
in memory, and times :meth:`Tracker.process` over them (the first frame set, which estimates the
colour densities, is excluded). Prints and optionally writes JSON with ``fps`` (frame sets per
second), latency mean / p95 (ms), the time per tracker stage, iterations per frame, the ratio to
the rig's 100 fps, and, with ``--profile``, the top functions by own time.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ['add_arguments', 'add_parser', 'bench', 'main', 'run']

#: The camera rate the benchmark compares against (frame sets per second).
CAMERA_RATE_FPS = 100.0


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split('x'))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f'resolution must be WxH, got {text!r}') from err
    return w, h


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add this benchmark's options to ``parser``."""
    parser.add_argument('--cameras', type=int, default=7, help='number of cameras (1-7, default 7)')
    parser.add_argument('--resolution', type=_resolution, default=(640, 480), metavar='WxH',
                        help='image size (default 640x480)')
    parser.add_argument('--frames', type=int, default=20, help='timed frame sets (default 20)')
    parser.add_argument('--scene', choices=('snowboard', 'cyclist'), default='snowboard')
    parser.add_argument('--no-constraints', action='store_true')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a tracker parameter (YAML value)')
    parser.add_argument('--profile', action='store_true', help='cProfile the timed loop, print the top 15')
    parser.add_argument('--json', help='write the result JSON to this file')
    return parser


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """A ``tracker`` subparser (for dispatchers that use subparsers)."""
    p = subparsers.add_parser('tracker', help='region tracker frame sets per second')
    return add_arguments(p)


def bench(args: argparse.Namespace) -> dict[str, Any]:
    """Run the benchmark; returns the result dict."""
    from dataclasses import replace

    import numpy as np

    import yaml

    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.eval.poses import read_pose_track
    from constrained_mocap_ros.model.loader import load_model_text
    from constrained_mocap_ros.region import Tracker, TrackerConfig
    from constrained_mocap_ros.synth.scene import synthesize

    rig_name = 'outdoor7' if args.scene == 'snowboard' else 'lab4'
    rig = load_rig(rig_name)
    k = int(args.cameras)
    if not 1 <= k <= len(rig):
        raise SystemExit(f'--cameras must be 1..{len(rig)} for {rig_name}, got {k}')
    rig = rig.subset(rig.names[:k])
    frames = int(args.frames) + 1
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        bag_path = Path(tmp) / 'bench_bag'
        synthesize(args.scene, rig, frames, tuple(args.resolution), bag_path, seed=1)
        with BagReader(bag_path) as bag:
            model = load_model_text(bag.description()[0], source=f'{bag_path}:/mocap/model')
            stored_rig = bag.rig()
            sets = [(fs.stamp_ns, {n: img for n, (_, img) in fs.images.items()}) for fs in bag.iter_frame_sets()]
        truth = read_pose_track(bag_path, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
    synth_s = time.perf_counter() - t0
    cfg = TrackerConfig()
    over = {}
    for item in args.set:
        key, value = item.split('=', 1)
        over[key] = yaml.safe_load(value)
    if over:
        cfg = TrackerConfig.from_mapping({**cfg.to_dict(), **over}, source='--set')
    if args.no_constraints:
        cfg = replace(cfg, use_constraints=False)
    tracker = Tracker(model, list(stored_rig), cfg, truth[min(truth)])
    tracker.process(sets[0][1], sets[0][0])
    latencies, iters = [], []
    stages: dict[str, float] = {}
    prof = None
    if args.profile:
        import cProfile

        prof = cProfile.Profile()
        prof.enable()
    t_loop = time.perf_counter()
    c_loop = time.process_time()
    errors = []
    from constrained_mocap_ros.eval.metrics import joint_centres

    for stamp, frame in sets[1:]:
        t = time.perf_counter()
        res = tracker.process(frame, stamp)
        latencies.append((time.perf_counter() - t) * 1e3)
        iters.append(res.iterations)
        for key, value in res.timings_ms.items():
            stages[key] = stages.get(key, 0.0) + value
        if stamp in truth:
            errors.append(float(np.mean(np.linalg.norm(joint_centres(model, res.pose) - joint_centres(model, truth[stamp]), axis=1))) * 1e3)
    loop_s = time.perf_counter() - t_loop
    cpu_s = time.process_time() - c_loop
    top = []
    if prof is not None:
        import io
        import pstats

        prof.disable()
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats('tottime').print_stats(15)
        top = buf.getvalue().splitlines()
    n = len(latencies)
    fps = n / loop_s if loop_s > 0 else float('nan')
    return {
        'benchmark': 'tracker',
        'scene': args.scene,
        'rig': rig_name,
        'cameras': k,
        'resolution': f'{args.resolution[0]}x{args.resolution[1]}',
        'frames': n,
        'fps': fps,
        'latency_ms_mean': float(np.mean(latencies)) if n else float('nan'),
        'latency_ms_p95': float(np.percentile(latencies, 95)) if n else float('nan'),
        'iterations_mean': float(np.mean(iters)) if n else float('nan'),
        'stage_ms_per_frame': {key: v / n for key, v in stages.items()} if n else {},
        'ratio_to_camera_rate': fps / CAMERA_RATE_FPS,
        # CPU time of this process: robust to other load on the shared machine (fps is wall time).
        'cpu_ms_per_frame': cpu_s / n * 1e3 if n else float('nan'),
        'fps_cpu': n / cpu_s if cpu_s > 0 else float('nan'),
        'mpjpe_mm': float(np.mean(errors)) if errors else float('nan'),
        'constraints': [c.name for c in tracker.constraint_sets],
        'synth_seconds': synth_s,
        'profile_top': top,
    }


def run(args: argparse.Namespace) -> int:
    """Run, print JSON (without the profile lines) and write ``--json``."""
    result = bench(args)
    for line in result['profile_top']:
        print(line)
    short = {k: v for k, v in result.items() if k != 'profile_top'}
    print(f"{'cameras':>7} {'size':>9} {'fps':>6} {'fps_cpu':>7} {'lat_ms':>7} {'p95_ms':>7} {'iters':>5} {'mpjpe':>6}")
    print(f"{result['cameras']:>7} {result['resolution']:>9} {result['fps']:6.1f} {result['fps_cpu']:7.1f} "
          f"{result['latency_ms_mean']:7.1f} {result['latency_ms_p95']:7.1f} {result['iterations_mean']:5.1f} "
          f"{result['mpjpe_mm']:6.1f}")
    print(json.dumps(short, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2), encoding='utf-8')
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point: ``python -m constrained_mocap_ros.bench.tracker``."""
    parser = add_arguments(argparse.ArgumentParser(prog='constrained-mocap bench tracker', description=__doc__))
    return run(parser.parse_args(argv))


if __name__ == '__main__':
    raise SystemExit(main())
