"""``constrained-mocap bench live``: a recorded take replayed live in one process, at its rate in wall time.

Will this machine keep this rig live? ``bench tracker`` times every set (or a fixed pattern of
gaps, ``--gaps``) back to back; live, the gaps come from the tracker's own time. Here the frame sets
of a synthetic bag arrive at the take's rate (its stamps, or ``--fps``) in wall time, and whenever
the tracker is free it takes the newest set that has arrived; the sets that arrived before it and
were not taken are dropped. That is what the tracker node does with an in-process source
(``mode: live``, the newest set, the effort ladder of :mod:`constrained_mocap_ros.pipeline.live`
stepping down when behind and back up when in time), without DDS, decoding or the node's threads:
the core's own part of the live result.

A set's *latency* here is its arrival to its result (the wait for the core, then its tracking), its
*core time* the tracking alone. MPJPE is over the tracked sets against the bag's ground truth; a
recording without one (``ingest``) is replayed the same way (``--model``, ``--initial-pose``,
``--config`` as for ``track``), with its confidence and lost sets; ``--reference RESULT_BAG`` (a
``track`` result of the same bag) adds the live poses' MPJPE against it: live against offline;
``--record RESULT_BAG`` writes the first run's live poses as ``track`` writes its result (for
``eval``: overlays, keypoint agreement).
The first set (it estimates the colour densities) is tracked before the take's clock starts.

Live, the outcome is decided early and is not the same from run to run on a shared machine (a set
after a long gap costs more, which makes the next gap longer: the live notes of issue 15), so
``--runs N`` replays the take N times per configuration, the configurations (``--compare``)
alternating run by run, and the summary gives each configuration's median over its runs.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

__all__ = ['Taken', 'add_arguments', 'bench', 'main', 'replay', 'run']


@dataclass(frozen=True)
class Taken:
    """One tracked set of a live replay (times in s since set 0's arrival).

    Attributes:
        index: the set's index in the take.
        dropped: sets dropped since the previous tracked one (arrived, never taken).
        arrival: when the set arrived (``index`` frame periods after set 0).
        start: when the tracker took it.
        done: when its result was there.
    """

    index: int
    dropped: int
    arrival: float
    start: float
    done: float


def replay(track: Callable[[int, int, float], None], n_sets: int, period_s: float, *,
           clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep) -> list[Taken]:
    """Track sets ``1 .. n_sets - 1`` as they arrive every ``period_s``, always the newest arrived.

    Set ``k`` arrives ``k * period_s`` after set 0; set 1 arrives at the call (set 0 is the
    caller's, tracked before). When the tracker is free and no untaken set has arrived, it waits for
    the next one; otherwise it takes the newest (after the take's end, its last set), and the ones
    before it are dropped.

    Args:
        track: ``track(index, dropped, waited_s)`` tracks set ``index``; ``dropped`` sets were dropped
            since the previous one, and the set waited ``waited_s`` since its arrival.
        n_sets: sets in the take.
        period_s: the take's frame period (s, > 0).
        clock: the wall clock (s).
        sleep: waits that long (s).
    """
    if not period_s > 0:
        msg = f'the frame period must be > 0 s, got {period_s}'
        raise ValueError(msg)
    base = clock() - period_s  # set 0's arrival
    taken: list[Taken] = []
    nxt = 1
    while nxt < n_sets:
        now = clock() - base
        newest = int(math.floor(now / period_s + 1e-9))
        if newest < nxt:
            sleep(nxt * period_s - now)
            newest = nxt
        index = min(newest, n_sets - 1)
        start = max(clock() - base, index * period_s)
        track(index, index - nxt, start - index * period_s)
        taken.append(Taken(index, index - nxt, index * period_s, start, clock() - base))
        nxt = index + 1
    return taken


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add this benchmark's options to ``parser``."""
    from constrained_mocap_ros.pipeline.live import EFFORT_STEPS

    parser.add_argument('--bag', required=True,
                        help='bag to replay: a synthetic one (its ground truth gives the start and the MPJPE), e.g. one '
                        '`synth` or `bench-nodes --keep` wrote at the rig\'s rate, or a recording (`ingest`)')
    parser.add_argument('--model', help='model name or YAML file (default: the bag\'s), as for `track`')
    parser.add_argument('--initial-pose', help='initial-pose YAML file (default: the first ground-truth frame, else '
                        'the model\'s initial pose), as for `track`')
    parser.add_argument('--reference', metavar='RESULT_BAG',
                        help='also give the MPJPE of the live poses against this `track` result of the same bag '
                        '(matched by stamp): live against offline, for a recording without ground truth too')
    parser.add_argument('--record', metavar='RESULT_BAG',
                        help='write the first run\'s live poses as a result bag, as `track` writes its (for `eval`, '
                        '`export`; written after the run, not timed)')
    parser.add_argument('--keypoints', metavar='DIR|simulated|DETECTOR',
                        help='keypoint rows in every solve, as `track --set keypoint_weight=W --keypoints` (weight 0.3 '
                        'unless --set gives one): detected beforehand (OpenPose JSON per camera, `simulated`), as a '
                        'keypoint_detector node in its own process delivers them; the rows and re-initialisations '
                        'are timed with the set')
    parser.add_argument('--keypoint-rig', metavar='RIG',
                        help='rig YAML whose pixels the --keypoints files are in (default: the bag\'s), as for `track`')
    parser.add_argument('--config', help='tracker parameter file (config/tracker.yaml form; default: the defaults)')
    parser.add_argument('--cameras', type=int, default=0, help='track with the first K cameras of its rig (default all)')
    parser.add_argument('--sets', type=int, default=0, help='replay the first N frame sets (default all)')
    parser.add_argument('--fps', type=float, default=0.0,
                        help='arrival rate (Hz; default the take\'s own, from its stamps)')
    parser.add_argument('--effort', choices=('ladder', *EFFORT_STEPS), default='ladder',
                        help='the live effort ladder as the tracker node runs it (default), or one fixed step')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a tracker parameter (YAML value)')
    parser.add_argument('--compare', action='append', default=[], metavar='KEY=VALUE',
                        help='also replay with these overrides, the configurations alternating run by run')
    parser.add_argument('--runs', type=int, default=1, help='replays per configuration (default 1)')
    parser.add_argument('--json', help='write the result JSON to this file')
    return parser


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """A ``live`` subparser."""
    return add_arguments(subparsers.add_parser('live', help='a recorded take replayed live in one process: will it keep up?'))


def _take_period_s(stamps: list[int]) -> float:
    """The median time between consecutive stamps (s); 0 when it cannot be told."""
    import numpy as np

    steps = np.diff(np.asarray(stamps, dtype=np.int64))
    steps = steps[steps > 0]
    return float(np.median(steps)) / 1e9 if steps.size else 0.0


def _replay_once(model: Any, cameras: list[Any], cfg: Any, effort: str, sets: list[tuple[int, dict]],
                 references: dict[str, dict], period_s: float, initial: Any,
                 results: list[Any] | None = None, make_feed: Callable[[], Any] | None = None) -> dict[str, Any]:
    """One live replay of ``sets`` with a fresh tracker; the run's numbers.

    ``references``: result key (``mpjpe_mm``, ``mpjpe_to_reference_mm``) -> poses by stamp the
    tracked sets' poses are compared with (mean joint-centre distance, over the sets that have one).
    ``results``: a list that gets every tracked set's FrameResult (None: not kept).
    ``make_feed``: makes the run's keypoint feed (:class:`~constrained_mocap_ros.keypoints.feed.KeypointFeed`), or None.
    """
    from collections import Counter

    import numpy as np

    from constrained_mocap_ros.eval.metrics import joint_centres
    from constrained_mocap_ros.pipeline.live import EFFORT_STEPS, EffortLadder, KeepUp, apply_effort
    from constrained_mocap_ros.region import Tracker

    counters: Counter = Counter()
    keep_up = KeepUp(EffortLadder(), known_period_s=period_s)
    errors: dict[str, list[float]] = {key: [] for key in references}
    core_ms: list[float] = []
    iterations: list[int] = []
    stages: dict[str, float] = {}
    lost = 0
    changes: list[str] = []
    confidence: list[float] = []
    tracked_poses: list[tuple[int, Any]] = []
    feed = make_feed() if make_feed is not None else None

    def tracked(tracker: Any, index: int) -> Any:
        stamp, images = sets[index]
        if feed is None:
            return tracker.process(images, stamp)
        res = tracker.process(images, stamp, feed.rows(index, stamp, images, tracker.pose))
        feed.after(res, tracker)
        return res

    with Tracker(model, cameras, cfg, initial) as tracker:
        if effort == 'ladder':
            keep_up.apply(tracker, cfg, len(cameras))
        else:
            apply_effort(tracker, cfg, effort)
        tracked(tracker, 0)

        def track(index: int, dropped: int, waited_s: float) -> None:
            nonlocal lost
            stamp = sets[index][0]
            counters['sets_dropped'] += dropped
            t = time.perf_counter()
            res = tracked(tracker, index)
            done = time.perf_counter()
            core_ms.append((done - t) * 1e3)
            if results is not None:
                results.append(res)
            lost += int(res.lost)
            iterations.append(res.iterations)
            confidence.append(res.confidence)
            for key, value in res.timings_ms.items():
                stages[key] = stages.get(key, 0.0) + value
            tracked_poses.append((stamp, res.pose))  # (compared after the replay, not in its time)
            if effort == 'ladder':
                change = keep_up.tracked(stamp, waited_s + done - t, counters)
                if change is not None:
                    keep_up.apply(tracker, cfg, len(cameras))
                    changes.append(change.message())
            else:
                counters[f'sets_at_{effort}'] += 1

        taken = replay(track, len(sets), period_s)
    for stamp, pose in tracked_poses:
        for key, poses in references.items():
            if stamp in poses:
                errors[key].append(float(np.mean(np.linalg.norm(
                    joint_centres(model, pose) - joint_centres(model, poses[stamp]), axis=1))) * 1e3)
    n = len(taken)
    wall = len(sets) * period_s
    latency = [(t.done - t.arrival) * 1e3 for t in taken]
    return {
        'sets': len(sets) - 1,
        'tracked': n,
        'dropped': sum(t.dropped for t in taken),
        'dropped_share': 1.0 - n / max(1, len(sets) - 1),
        'tracked_per_s': n / wall if wall > 0 else float('nan'),
        'gap_median': float(np.median([t.dropped + 1 for t in taken])) if n else float('nan'),
        'core_ms_median': float(np.median(core_ms)) if n else float('nan'),
        'core_ms_p95': float(np.percentile(core_ms, 95)) if n else float('nan'),
        'latency_ms_median': float(np.median(latency)) if n else float('nan'),
        'latency_ms_p95': float(np.percentile(latency, 95)) if n else float('nan'),
        **{key: float(np.mean(errors[key])) if errors[key] else float('nan') for key in references},
        'frames_lost': lost,
        'confidence_median': float(np.median(confidence)) if n else float('nan'),
        'iterations_mean': float(np.mean(iterations)) if n else float('nan'),
        # Where the core's time went: ms per tracked set and stage (Tracker timings_ms).
        'stage_ms_per_set': {key: v / n for key, v in stages.items()} if n else {},
        'sets_at_step': {s: int(counters[f'sets_at_{s}']) for s in EFFORT_STEPS if counters[f'sets_at_{s}']},
        'effort_changes': changes,
        'keypoints': dict(feed.counters) if feed is not None else None,
    }


def _write_results(path: Path, model: Any, rig: Any, results: list[Any], start_ns: int) -> None:
    """The live results as a result bag: what ``track`` writes per frame set (pipeline.frame_messages)
    and the model and rig; the bag appears at ``path`` when complete (bag.complete_bag)."""
    from constrained_mocap_ros.bag import complete_bag
    from constrained_mocap_ros.pipeline import frame_messages

    with complete_bag(path) as writer:
        writer.write_description(start_ns, model_yaml=model.yaml_text or None, rig_yaml=rig.to_yaml())
        for res in results:
            writer.write_all(frame_messages(res, model, world_frame=rig.world_frame).by_topic(), res.stamp_ns)


def bench(args: argparse.Namespace) -> dict[str, Any]:
    """Run the benchmark; returns the result dict."""
    import numpy as np

    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.bag.topics import JOINT_STATES_TOPIC, TF_TOPIC
    from constrained_mocap_ros.pipeline import resolve_tracking_inputs
    from constrained_mocap_ros.region import TrackerConfig

    from .tracker import BENCH_KEYPOINT_WEIGHT, _overrides

    bag_path = Path(args.bag)
    runs = int(args.runs)
    if runs < 1:
        raise SystemExit(f'bench live: --runs must be >= 1, got {runs}')
    # Model, rig and start as `track` takes them (the bag's, --model, --initial-pose, the first
    # ground-truth frame).
    inputs = resolve_tracking_inputs(model=args.model, bag=bag_path, initial_pose_file=args.initial_pose)
    model, rig = inputs.model, inputs.rig
    k = int(args.cameras) or len(rig)
    if not 1 <= k <= len(rig):
        raise SystemExit(f'bench live: --cameras must be 1..{len(rig)} for {bag_path}, got {k}')
    rig = rig.subset(rig.names[:k])
    sets = []
    with BagReader(bag_path) as bag:
        for fs in bag.iter_frame_sets(list(rig.names)):
            if args.sets and len(sets) >= args.sets:
                break
            sets.append((fs.stamp_ns, dict(fs.messages)))
        has_truth = GROUND_TRUTH_JOINT_STATES_TOPIC in bag.topics
    truth = (read_pose_track(bag_path, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
             if has_truth else {})
    if len(sets) < 2:
        raise SystemExit(f'bench live --bag {bag_path}: {len(sets)} frame set(s); a replay needs at least 2')
    references = {'mpjpe_mm': truth}
    if args.reference:
        references['mpjpe_to_reference_mm'] = read_pose_track(args.reference, model, joint_topic=JOINT_STATES_TOPIC,
                                                               tf_topic=TF_TOPIC)
        if not set(references['mpjpe_to_reference_mm']) & {stamp for stamp, _ in sets}:
            raise SystemExit(f'bench live --reference {args.reference}: none of its poses has the stamp of a frame set '
                             f'of {bag_path}; give a `track` result of that bag')
    period_s = 1.0 / args.fps if args.fps > 0 else _take_period_s([s for s, _ in sets])
    if not period_s > 0:
        raise SystemExit(f'bench live --bag {bag_path}: its stamps do not increase; give the rate with --fps')
    base = TrackerConfig.from_yaml(args.config) if args.config else TrackerConfig()
    overrides = _overrides(args.set, '--set')
    if args.keypoints and 'keypoint_weight' not in overrides:
        overrides['keypoint_weight'] = BENCH_KEYPOINT_WEIGHT
    base = TrackerConfig.from_mapping({**base.to_dict(), **overrides}, source='--set')
    make_feed: Callable[[], Any] | None = None
    if args.keypoints:
        from constrained_mocap_ros.keypoints.feed import open_keypoint_feed

        kp_cameras = list(rig)
        if args.keypoint_rig:
            from constrained_mocap_ros.camera import load_rig
            from constrained_mocap_ros.keypoints.source import keypoint_cameras

            kp_cameras = keypoint_cameras(list(rig), load_rig(args.keypoint_rig))

        def open_feed() -> Any:
            return open_keypoint_feed(args.keypoints, model, kp_cameras, bag_path=str(bag_path))

        make_feed = open_feed
    initial = inputs.initial_pose or model.tree.zero_pose()
    configs = [('set', {}, base)]
    compare = _overrides(args.compare, '--compare')
    if compare:
        configs.append(('compare', compare, TrackerConfig.from_mapping({**base.to_dict(), **compare}, source='--compare')))
    if args.record and Path(args.record).exists():
        raise SystemExit(f'bench live --record {args.record}: already exists')
    results: dict[str, list[dict[str, Any]]] = {label: [] for label, _, _ in configs}
    recorded: list[Any] = []
    for r in range(runs):
        for label, _, cfg in configs if r % 2 == 0 else configs[::-1]:
            keep = recorded if args.record and label == 'set' and r == 0 else None
            results[label].append(_replay_once(model, list(rig), cfg, args.effort, sets, references, period_s, initial,
                                               keep, make_feed))
    if args.record:
        _write_results(Path(args.record), model, rig, recorded, sets[0][0])
    summary_keys = ('tracked_per_s', 'dropped_share', 'core_ms_median', 'latency_ms_median', 'latency_ms_p95', *references)
    out: dict[str, Any] = {
        'benchmark': 'live', 'bag': str(bag_path), 'cameras': k,
        'resolution': f'{rig.cameras[0].width}x{rig.cameras[0].height}', 'fps': 1.0 / period_s, 'sets': len(sets),
        'effort': args.effort, 'runs_per_configuration': runs, 'truth': bool(truth),
        'initial_pose': inputs.initial_pose_source, 'record': args.record, 'keypoints': args.keypoints,
    }
    for label, overrides, _ in configs:
        out[label] = {
            'overrides': overrides,
            'median_over_runs': {key: float(np.median([x[key] for x in results[label]])) for key in summary_keys},
            'runs': results[label],
        }
    return out


def run(args: argparse.Namespace) -> int:
    """Run, print a table and the JSON, write ``--json``."""
    result = bench(args)
    print(f"live replay of {result['bag']}: {result['cameras']} cameras {result['resolution']}, "
          f"{result['sets']} sets at {result['fps']:.1f} Hz, effort {result['effort']}")
    print(f"{'run':>8} {'#':>2} {'sets/s':>6} {'dropped':>7} {'gap':>4} {'core_ms':>7} {'p95':>6} {'lat_ms':>7} "
          f"{'p95':>6} {'mpjpe':>7} {'lost':>5}  sets at steps")
    for label in ('set', 'compare'):
        for i, x in enumerate(result.get(label, {}).get('runs', [])):
            steps = ', '.join(f'{s} {c}' for s, c in x['sets_at_step'].items())
            print(f"{label:>8} {i + 1:>2} {x['tracked_per_s']:6.1f} {100 * x['dropped_share']:6.1f}% {x['gap_median']:4.0f} "
                  f"{x['core_ms_median']:7.1f} {x['core_ms_p95']:6.1f} {x['latency_ms_median']:7.1f} "
                  f"{x['latency_ms_p95']:6.1f} {x['mpjpe_mm']:7.1f} {x['frames_lost']:5d}  {steps}"
                  + (f"; {x['mpjpe_to_reference_mm']:.1f} mm from the reference" if 'mpjpe_to_reference_mm' in x else ''))
    print(json.dumps(result, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2), encoding='utf-8')
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point: ``python -m constrained_mocap_ros.bench.live``."""
    return run(add_arguments(argparse.ArgumentParser(prog='constrained-mocap bench live', description=__doc__)).parse_args(argv))


if __name__ == '__main__':
    raise SystemExit(main())
