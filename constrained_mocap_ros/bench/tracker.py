"""``constrained-mocap bench tracker``: multi-view frames per second of the region tracker.

Renders a short synthetic sequence (snowboard scene in a subset of the ``outdoor7`` rig, or the
cyclist in ``lab4`` for up to 4 cameras with ``--scene cyclist``) once, keeps the decoded frame sets
in memory, and times :meth:`Tracker.process` over them (the first frame set, which estimates the
colour densities, is excluded). Prints and optionally writes JSON with ``fps`` (frame sets per
second), latency mean / p95 (ms), the time per tracker stage, iterations per frame, the ratio to
the rig's 100 fps, and, with ``--profile``, the top functions by own time.

``--keypoints simulated|blazepose`` adds 2D keypoint rows (``keypoint_weight`` 0.3 unless ``--set`` gives
one): the simulated detector (ground truth projected with noise, dropouts, outliers, swaps) or BlazePose
run on the rendered images, on every ``--keypoint-every K``-th frame set (and, with
``--keypoints-on-loss``, after every lost one). The detection is timed per image and reported apart
from the tracker's frame time (``keypoints``: ms per image, images and frame sets detected, ms per
frame set averaged over all timed sets, and its share of the frame time had it run in the tracker's
process, ``detector / (detector + tracker)``); the keypoint rows (person selection,
triangulation, point-line rows) and re-initialisations are timed too. The keypoint_detector node
runs the detector in its own process, so in the node the share is off the tracker's hot path.

``--compare KEY=VALUE`` (repeatable) also runs a second tracker whose parameters differ by those
values, frame by frame alternating with the first on the same frame sets, so both see the same load
of the shared machine; the JSON gains ``compare`` (the same numbers for it) and ``speedup`` (ratio of
the median frame latencies, first / second). ``fps_cpu`` counts this process's CPU time only, so it
is not comparable for trackers with ``workers`` > 0 (their worker processes' time is not in it).
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any, Iterator

from ._frame_drops import describe_gaps, frame_gaps, frames_for, gaps_arg, tracked_indices

__all__ = ['add_arguments', 'add_parser', 'bench', 'main', 'resolution_arg', 'run']

#: The camera rate the benchmark compares against (frame sets per second).
CAMERA_RATE_FPS = 100.0


def resolution_arg(text: str) -> tuple[int, int]:
    """``WxH`` -> ``(width, height)`` (px), the ``--resolution`` type of the benchmarks."""
    try:
        w, h = (int(v) for v in text.lower().split('x'))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f'resolution must be WxH, got {text!r}') from err
    return w, h


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add this benchmark's options to ``parser``."""
    parser.add_argument('--cameras', type=int, default=7, help='number of cameras (1-7, default 7)')
    parser.add_argument('--resolution', type=resolution_arg, default=(640, 480), metavar='WxH',
                        help='image size (default 640x480)')
    parser.add_argument('--frames', type=int, default=20, help='timed frame sets (default 20)')
    parser.add_argument('--stride', type=int, default=1, metavar='K',
                        help='track every K-th frame set of a K times longer sequence (a slower rig, or a '
                        'live tracker that keeps up with every K-th set; default 1)')
    parser.add_argument('--gaps', type=gaps_arg, default=None, metavar='G1,G2,...',
                        help='track frame sets at these gaps (frames, cycled) instead of --stride: the irregular '
                        'drops of a live tracker that falls behind, e.g. 10,13,17 at 100 Hz')
    parser.add_argument('--scene', choices=('snowboard', 'cyclist'), default='snowboard')
    parser.add_argument('--bag', help='take the frame sets, rig and model from this synthetic bag (it has the ground truth) '
                        'instead of rendering them, e.g. one `synth` or `bench-nodes --keep` wrote at another '
                        'rate; --cameras then picks the first cameras of its rig, --resolution and --scene do '
                        'not apply')
    parser.add_argument('--no-constraints', action='store_true')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a tracker parameter (YAML value)')
    parser.add_argument('--compare', action='append', default=[], metavar='KEY=VALUE',
                        help='also time a tracker with these overrides, interleaved frame by frame (YAML value)')
    parser.add_argument('--blocks', type=int, default=1, metavar='K',
                        help='with --compare: interleave blocks of K frame sets, not single sets (the order of '
                        'the trackers alternating block to block), so each tracker\'s background density '
                        'update overlaps its own next set, as live, and is waited for only at the end of its '
                        'block; default 1: each tracker\'s update is waited for after each of its sets')
    parser.add_argument('--keypoints', choices=('simulated', 'blazepose'), default=None,
                        help='add keypoint rows from this detector and time it per image (default: none)')
    parser.add_argument('--keypoint-every', type=int, default=1, metavar='K',
                        help='with --keypoints: detect on every K-th frame set (default 1)')
    parser.add_argument('--keypoints-on-loss', action='store_true',
                        help='with --keypoints: also detect on the set after a lost one')
    parser.add_argument('--profile', action='store_true', help='cProfile the timed loop, print the top 15')
    parser.add_argument('--json', help='write the result JSON to this file')
    return parser


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """A ``tracker`` subparser (for dispatchers that use subparsers)."""
    p = subparsers.add_parser('tracker', help='region tracker frame sets per second')
    return add_arguments(p)


def _overrides(items: list[str], flag: str) -> dict[str, Any]:
    """``track``'s ``--set`` parsing; a malformed item exits naming ``flag``, as the other checks here."""
    from constrained_mocap_ros.pipeline.errors import PipelineError
    from constrained_mocap_ros.pipeline.parameters import parse_overrides

    try:
        return parse_overrides(items, flag)
    except PipelineError as err:
        raise SystemExit(str(err)) from err


def bench(args: argparse.Namespace) -> dict[str, Any]:
    """Run the benchmark; returns the result dict."""
    from dataclasses import replace

    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.model.loader import load_model_text
    from constrained_mocap_ros.region import Tracker, TrackerConfig
    from constrained_mocap_ros.synth.scene import synthesize

    given = getattr(args, 'bag', None)
    blocks = max(1, int(getattr(args, 'blocks', 1)))
    if blocks > 1 and getattr(args, 'keypoints', None):
        raise SystemExit('bench tracker: --blocks applies without --keypoints only (each set\'s keypoints are '
                         'detected once, before the trackers track it)')
    rig_name = 'outdoor7' if args.scene == 'snowboard' else 'lab4'
    rig = load_rig(rig_name)
    k = int(args.cameras)
    gaps = frame_gaps(args.stride, getattr(args, 'gaps', None))
    frames = frames_for(int(args.frames), gaps)
    keep = set(tracked_indices(frames, gaps))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        if given:
            bag_path = Path(given)
        else:
            if not 1 <= k <= len(rig):
                raise SystemExit(f'--cameras must be 1..{len(rig)} for {rig_name}, got {k}')
            bag_path = Path(tmp) / 'bench_bag'
            synthesize(args.scene, rig.subset(rig.names[:k]), frames, tuple(args.resolution), bag_path, seed=1)
        with BagReader(bag_path) as bag:
            model = load_model_text(bag.description()[0], source=f'{bag_path}:/mocap/model')
            stored_rig = bag.rig()
            if given:
                if not 1 <= k <= len(stored_rig):
                    raise SystemExit(f'--cameras must be 1..{len(stored_rig)} for {bag_path}, got {k}')
                stored_rig = stored_rig.subset(stored_rig.names[:k])
            names = set(stored_rig.names)
            sets, n_sets = [], 0
            for i, fs in enumerate(bag.iter_frame_sets()):
                n_sets = i + 1
                if i in keep:
                    sets.append((fs.stamp_ns, {n: m for n, m in fs.messages.items() if n in names}))
        truth = read_pose_track(bag_path, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
    if not truth:
        raise SystemExit(f'bench tracker --bag {bag_path}: no ground truth ({GROUND_TRUTH_JOINT_STATES_TOPIC}); '
                         'give a synthetic bag')
    if len(sets) < len(keep):
        raise SystemExit(f'bench tracker --bag {bag_path}: the bag is too short: --frames {args.frames} at these gaps '
                         f'needs {frames} frame sets, it has {n_sets}')
    if given:
        rig_name = str(bag_path)
        args.resolution = (stored_rig.cameras[0].width, stored_rig.cameras[0].height)
    synth_s = time.perf_counter() - t0
    overrides = _overrides(args.set, '--set')
    if getattr(args, 'keypoints', None) and 'keypoint_weight' not in overrides:
        overrides['keypoint_weight'] = BENCH_KEYPOINT_WEIGHT
    cfg = TrackerConfig.from_mapping({**TrackerConfig().to_dict(), **overrides}, source='--set')
    if args.no_constraints:
        cfg = replace(cfg, use_constraints=False)
    configs = [cfg]
    compare = _overrides(args.compare, '--compare')
    if compare:
        configs.append(TrackerConfig.from_mapping({**cfg.to_dict(), **compare}, source='--compare'))
    trackers = [Tracker(model, list(stored_rig), c, truth[min(truth)]) for c in configs]
    keypoints = (_KeypointRun(args, model, list(stored_rig), truth, len(trackers))
                 if getattr(args, 'keypoints', None) else None)
    try:
        runs = _time_trackers(trackers, sets, truth, model, args.profile, keypoints, blocks)
    finally:
        for t in trackers:
            t.close()
    result = {
        'benchmark': 'tracker',
        'scene': None if given else args.scene,
        'bag': str(given) if given else None,
        'rig': rig_name,
        'cameras': k,
        'resolution': f'{args.resolution[0]}x{args.resolution[1]}',
        'stride': gaps[0] if len(gaps) == 1 else None,
        'gaps': list(gaps),
        'blocks': blocks,
        **runs[0],
        'constraints': [c.name for c in trackers[0].constraint_sets],
        'synth_seconds': synth_s,
    }
    if keypoints is not None:
        result['keypoints'] = keypoints.summary(runs[0])
    if len(runs) > 1:
        result['compare'] = {'overrides': compare, **runs[1]}
        result['compare'].pop('profile_top', None)
        result['speedup'] = runs[0]['latency_ms_median'] / runs[1]['latency_ms_median']
    return result


#: ``keypoint_weight`` of ``--keypoints`` unless ``--set`` gives one (README, Keypoints).
BENCH_KEYPOINT_WEIGHT = 0.3


class _KeypointRun:
    """The keypoint detection of a benchmark run: once per due frame set, shared by the trackers.

    Each tracker has its own :class:`~constrained_mocap_ros.keypoints.feed.KeypointFeed` (its
    rows follow its pose); the detections are the same for all.
    """

    def __init__(self, args: argparse.Namespace, model: Any, cameras: list[Any], truth: dict, n: int) -> None:
        from constrained_mocap_ros.keypoints import SimulatedDetector, load_keypoint_map, make_detector
        from constrained_mocap_ros.keypoints.feed import KeypointFeed
        from constrained_mocap_ros.keypoints.source import DetectorSource
        from constrained_mocap_ros.pipeline.keypoint_input import FrameSetKeypoints

        every = int(args.keypoint_every)
        if every < 1:
            raise SystemExit(f'--keypoint-every must be >= 1, got {every}')
        self.spec, self.every, self.on_loss = args.keypoints, every, bool(args.keypoints_on_loss)
        if self.spec == 'simulated':
            kmap = load_keypoint_map(model, 'halpe26')
            self.source = SimulatedDetector(model, cameras, truth, kmap)
        else:
            self.source = DetectorSource(lambda: make_detector(self.spec))
            kmap = load_keypoint_map(model, self.source.keypoint_set.name)
        self.kset = kmap.keypoint_set
        self.cameras = cameras
        self.inputs = [FrameSetKeypoints(self.kset) for _ in range(n)]
        self.feeds = [KeypointFeed(src, kmap, model, cameras) for src in self.inputs]
        self.image_ms: list[float] = []
        self.image_cpu_ms: list[float] = []
        self.frame_ms: list[float] = []  # detection per timed frame set (0 when not due)
        self.frame_cpu_ms: list[float] = []
        self.rows_ms: list[list[float]] = [[] for _ in range(n)]
        self.rows_cpu_ms: list[list[float]] = [[] for _ in range(n)]
        self.after_ms: list[list[float]] = [[] for _ in range(n)]
        self.found = 0
        self.sets_detected = 0
        self._people: dict[str, Any] = {}

    def detect(self, index: int, stamp: int, frame: dict, lost: bool, *, timed: bool) -> None:
        """Detect on frame set ``index`` if due (every k-th, or after a loss with --keypoints-on-loss)."""
        import numpy as np

        due = index % self.every == 0 or (self.on_loss and lost)
        self._people = {}
        spent = spent_cpu = 0.0
        if due:
            for cam in self.cameras:
                c = time.process_time()
                t = time.perf_counter()
                people = self.source.people(cam.name, index, stamp, frame.get(cam.name))
                ms = (time.perf_counter() - t) * 1e3
                cpu = (time.process_time() - c) * 1e3
                spent += ms
                spent_cpu += cpu
                if timed:
                    self.image_ms.append(ms)
                    self.image_cpu_ms.append(cpu)
                    self.found += int(np.asarray(people).shape[0] > 0)
                if np.asarray(people).shape[0]:
                    self._people[cam.name] = np.asarray(people, dtype=np.float64)
            self.sets_detected += int(timed)
        if timed:
            self.frame_ms.append(spent)
            self.frame_cpu_ms.append(spent_cpu)

    def rows(self, i: int, index: int, stamp: int, pose: Any, *, timed: bool) -> Any:
        """Tracker ``i``'s keypoint rows of the detected frame set (None when not due or nobody found)."""
        if not self._people:
            return None
        self.inputs[i].current = self._people
        c = time.process_time()
        t = time.perf_counter()
        rows = self.feeds[i].rows(index, stamp, None, pose)
        if timed:
            self.rows_ms[i].append((time.perf_counter() - t) * 1e3)
            self.rows_cpu_ms[i].append((time.process_time() - c) * 1e3)
        return rows

    def after(self, i: int, result: Any, tracker: Any, *, timed: bool) -> None:
        if not self._people:
            return
        t = time.perf_counter()
        self.feeds[i].after(result, tracker)
        if timed:
            self.after_ms[i].append((time.perf_counter() - t) * 1e3)

    def summary(self, run: dict[str, Any]) -> dict[str, Any]:
        """The ``keypoints`` entry of the result (for the first tracker's frame time)."""
        import numpy as np

        img = np.asarray(self.image_ms)
        n = max(1, len(self.frame_ms))
        per_set = float(np.sum(self.frame_ms)) / n
        rows = float(np.sum(self.rows_ms[0])) / n
        after = float(np.sum(self.after_ms[0])) / n
        track = float(run['latency_ms_mean'])
        cpu_img = np.asarray(self.image_cpu_ms)
        per_set_cpu = float(np.sum(self.frame_cpu_ms)) / n
        rows_cpu = float(np.sum(self.rows_cpu_ms[0])) / n
        track_cpu = float(run['cpu_ms_per_frame'])
        return {
            'source': self.spec,
            'keypoint_set': self.kset.name,
            'every_k': self.every,
            'on_loss': self.on_loss,
            'sets_timed': len(self.frame_ms),
            'sets_detected': self.sets_detected,
            'images_detected': int(img.size),
            'images_with_person': self.found,
            'detector_ms_per_image_median': float(np.median(img)) if img.size else float('nan'),
            'detector_ms_per_image_p95': float(np.percentile(img, 95)) if img.size else float('nan'),
            'detector_ms_per_set': per_set,
            'rows_ms_per_set': rows,
            'reinit_ms_per_set': after,
            'reinitialisations': int(self.feeds[0].counters['reinitialisations']),
            'tracker_ms_per_set': track,
            # Share of detection in a frame set's time had it run in the tracker's process (the
            # tracker's Tracker.process time + the detection); the rows' own share likewise.
            'detector_share_of_frame': per_set / (per_set + track) if per_set + track > 0 else float('nan'),
            'rows_share_of_frame': rows / (rows + track) if rows + track > 0 else float('nan'),
            # CPU time of this process (robust to other load on the machine; see cpu_ms_per_frame).
            'detector_cpu_ms_per_image_median': float(np.median(cpu_img)) if cpu_img.size else float('nan'),
            'detector_cpu_ms_per_set': per_set_cpu,
            'rows_cpu_ms_per_set': rows_cpu,
            'tracker_cpu_ms_per_set': track_cpu,
            'detector_cpu_share_of_frame': (per_set_cpu / (per_set_cpu + track_cpu)
                                            if per_set_cpu + track_cpu > 0 else float('nan')),
            'rows_cpu_share_of_frame': rows_cpu / (rows_cpu + track_cpu) if rows_cpu + track_cpu > 0 else float('nan'),
        }


def _schedule(n_sets: int, n_trackers: int, block: int) -> Iterator[tuple[int, int, bool]]:
    """``(set index, tracker index, last of the tracker's block)`` over sets ``1 .. n_sets - 1`` in
    the order they are tracked: set by set, every tracker in turn (``block`` 1), or in blocks of
    ``block`` sets, each tracker one block, the trackers' order reversed every other block."""
    if block <= 1:
        for index in range(1, n_sets):
            for i in range(n_trackers):
                yield index, i, True
        return
    for k, start in enumerate(range(1, n_sets, block)):
        stop = min(start + block, n_sets)
        for i in (range(n_trackers) if k % 2 == 0 else reversed(range(n_trackers))):
            for index in range(start, stop):
                yield index, i, index == stop - 1


def _time_trackers(trackers: list[Any], sets: list[tuple[int, dict]], truth: dict, model: Any,
                   profile: bool, keypoints: _KeypointRun | None = None, block: int = 1) -> list[dict[str, Any]]:
    """Time each tracker over ``sets[1:]`` (after a density-estimating first set), interleaved.

    With ``keypoints`` the frame sets get keypoint rows; detection, rows and re-initialisation are
    timed apart from :meth:`Tracker.process` (the frame time).

    With more than one tracker, each one's background density update (``background_densities``)
    is waited for right after its frame and timed as part of it, so it never runs during another
    tracker's frame (which would slow that one and hide its own cost); a lone tracker overlaps it
    with its next frame's preparation, as live. With ``block`` > 1 the trackers take turns in
    blocks of that many sets and the wait is at the end of each block (:func:`_schedule`).
    """
    interleaved = len(trackers) > 1
    import numpy as np

    from constrained_mocap_ros.eval.metrics import joint_centres

    if keypoints is not None:
        keypoints.detect(0, sets[0][0], sets[0][1], False, timed=False)
    first_ms = []
    for i, tracker in enumerate(trackers):
        rows = keypoints.rows(i, 0, sets[0][0], tracker.pose, timed=False) if keypoints is not None else None
        t = time.perf_counter()
        res = tracker.process(sets[0][1], sets[0][0], rows)
        tracker.wait_background()
        first_ms.append((time.perf_counter() - t) * 1e3)
        if keypoints is not None:
            keypoints.after(i, res, tracker, timed=False)
    was_lost = False
    lat: list[list[float]] = [[] for _ in trackers]
    iters: list[list[int]] = [[] for _ in trackers]
    lost = [0 for _ in trackers]
    errors: list[list[float]] = [[] for _ in trackers]
    stages: list[dict[str, float]] = [{} for _ in trackers]
    prof = None
    if profile:
        import cProfile

        prof = cProfile.Profile()
    cpu = [0.0 for _ in trackers]
    for index, i, last in _schedule(len(sets), len(trackers), block):
        stamp, frame = sets[index]
        tracker = trackers[i]
        if keypoints is not None and i == 0:  # (block 1 with keypoints: every set's detection first)
            keypoints.detect(index, stamp, frame, was_lost, timed=True)
        rows = keypoints.rows(i, index, stamp, tracker.pose, timed=True) if keypoints is not None else None
        if prof is not None and i == 0:
            prof.enable()
        c = time.process_time()
        t = time.perf_counter()
        res = tracker.process(frame, stamp, rows)
        if interleaved and last:
            tracker.wait_background()
        lat[i].append((time.perf_counter() - t) * 1e3)
        cpu[i] += time.process_time() - c
        if prof is not None and i == 0:
            prof.disable()
        if keypoints is not None:
            keypoints.after(i, res, tracker, timed=True)
        if i == 0:
            was_lost = bool(res.lost)
        iters[i].append(res.iterations)
        lost[i] += int(res.lost)
        for key, value in res.timings_ms.items():
            stages[i][key] = stages[i].get(key, 0.0) + value
        if stamp in truth:
            errors[i].append(float(np.mean(np.linalg.norm(
                joint_centres(model, res.pose) - joint_centres(model, truth[stamp]), axis=1))) * 1e3)
    top = []
    if prof is not None:
        import io
        import pstats

        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats('tottime').print_stats(15)
        top = buf.getvalue().splitlines()
    out = []
    for i, tracker in enumerate(trackers):
        n = len(lat[i])
        loop_s = sum(lat[i]) / 1e3
        fps = n / loop_s if loop_s > 0 else float('nan')
        out.append({
            'frames': n,
            'fps': fps,
            # The untimed first set (it estimates the densities); the first tracker's also
            # carries what the process does once, the second's does not.
            'first_set_ms': first_ms[i],
            'latency_ms_mean': float(np.mean(lat[i])) if n else float('nan'),
            'latency_ms_median': float(np.median(lat[i])) if n else float('nan'),
            'latency_ms_p95': float(np.percentile(lat[i], 95)) if n else float('nan'),
            'iterations_mean': float(np.mean(iters[i])) if n else float('nan'),
            'frames_lost': lost[i],
            'stage_ms_per_frame': {key: v / n for key, v in stages[i].items()} if n else {},
            'ratio_to_camera_rate': fps / CAMERA_RATE_FPS,
            # CPU time of this process: robust to other load on the shared machine (fps is wall
            # time), but blind to worker processes (workers > 0).
            'cpu_ms_per_frame': cpu[i] / n * 1e3 if n else float('nan'),
            'fps_cpu': n / cpu[i] if cpu[i] > 0 else float('nan'),
            'mpjpe_mm': float(np.mean(errors[i])) if errors[i] else float('nan'),
            'workers': tracker.config.workers,
            'camera_groups': tracker.group_cameras,
            'profile_top': top if i == 0 else [],
        })
    return out


def run(args: argparse.Namespace) -> int:
    """Run, print JSON (without the profile lines) and write ``--json``."""
    result = bench(args)
    for line in result['profile_top']:
        print(line)
    short = {k: v for k, v in result.items() if k != 'profile_top'}
    gaps = result['gaps']
    print(describe_gaps(gaps))
    print(f"{'run':>8} {'cameras':>7} {'size':>9} {'fps':>6} {'fps_cpu':>7} {'lat_ms':>7} {'med_ms':>7} "
          f"{'p95_ms':>7} {'iters':>5} {'mpjpe':>6} {'lost':>5}")
    rows = [('set', result)] + ([('compare', result['compare'])] if 'compare' in result else [])
    for label, r in rows:
        print(f"{label:>8} {result['cameras']:>7} {result['resolution']:>9} {r['fps']:6.1f} {r['fps_cpu']:7.1f} "
              f"{r['latency_ms_mean']:7.1f} {r['latency_ms_median']:7.1f} {r['latency_ms_p95']:7.1f} "
              f"{r['iterations_mean']:5.1f} {r['mpjpe_mm']:6.1f} {r['frames_lost']:5d}")
    if 'keypoints' in result:
        kp = result['keypoints']
        print(f"keypoints {kp['source']} ({kp['keypoint_set']}) every {kp['every_k']}{' + on loss' if kp['on_loss'] else ''}: "
              f"{kp['images_detected']} images in {kp['sets_detected']} of {kp['sets_timed']} sets, "
              f"{kp['detector_ms_per_image_median']:.1f} ms per image (p95 {kp['detector_ms_per_image_p95']:.1f}), "
              f"{kp['detector_ms_per_set']:.1f} ms per set = {100 * kp['detector_share_of_frame']:.0f} % of the frame "
              f"time in-process; rows {kp['rows_ms_per_set']:.1f} ms, re-init {kp['reinit_ms_per_set']:.1f} ms per set "
              f"({kp['reinitialisations']}x)")
        print(f"keypoints, CPU time: {kp['detector_cpu_ms_per_image_median']:.1f} ms per image, "
              f"{kp['detector_cpu_ms_per_set']:.1f} ms per set = {100 * kp['detector_cpu_share_of_frame']:.0f} % of "
              f"the frame's CPU time in-process; rows {kp['rows_cpu_ms_per_set']:.1f} ms, tracker "
              f"{kp['tracker_cpu_ms_per_set']:.1f} ms per set")
    if 'speedup' in result:
        print(f"speedup = median latency set / compare = {result['speedup']:.2f} "
              f"(> 1: the --compare configuration is faster)")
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
