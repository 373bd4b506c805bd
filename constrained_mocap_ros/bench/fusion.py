"""``constrained-mocap bench fusion``: silhouettes, keypoints and both, side by side, under perturbations.

For each perturbation (:mod:`constrained_mocap_ros.synth.perturb`: ``none``, ``light``, ``noise``,
``missing-camera``, ...) one synthetic take is rendered in-process (``synth --perturb NAME``) and
its simulated 2D keypoints (:class:`~constrained_mocap_ros.keypoints.SimulatedDetector`, HALPE-26
at its stated default rates: 2 px noise, 5 % dropouts, 2 % outliers, 2 % left/right swaps; a camera
without an image in a frame set has no detections) are tracked in three modes, each started from the
first ground-truth pose:

* ``silhouettes``: the region tracker alone (``keypoint_weight = 0``);
* ``keypoints``: keypoint triangulation alone: every frame set's detections triangulated
  (:func:`~constrained_mocap_ros.keypoints.autoinit.triangulate_person`) and the model fitted to
  them (point-point rows, robust, the gear constraints as equalities: the explicit solver, as the
  initialisation's last fit) from the previous frame's fit, labels as triangulated or mirrored,
  whichever is nearer that fit; frame 0 is the automatic initialisation
  (:func:`~constrained_mocap_ros.keypoints.initial_pose_from_keypoints`); a frame set with fewer
  than 3 triangulated keypoints keeps the previous fit (counted as ``frames_without_fit``);
* ``fused``: silhouettes + keypoint rows + constraints in one solve (``keypoint_weight``, default
  :data:`FUSED_KEYPOINT_WEIGHT`) with re-initialisation from the keypoints and the tracker's
  keypoint start after a gap or a lost frame, as ``track --set keypoint_weight=W --keypoints simulated``.

The frame sets are grouped as the tracker node groups them (:meth:`BagReader.iter_frame_sets`,
``complete_only=False``, its default queue and partial timeout): while ``missing-camera``'s camera
is dead every set is tracked with the other cameras (an overflowing queue seeds a partial set, and
the dead camera is not waited for again until it sends).

Per mode: MPJPE (mm, mean of the per-frame mean joint-centre error) and its 95th percentile, the
joint-angle RMSE (deg, wrapped), frames lost, time per frame. With ``--wrong-start`` (default:
the fused mode), on the takes of ``--wrong-start-perturb`` (default: the unperturbed one), the
mode is run again from the first ground-truth pose moved ``--wrong-offset-m`` (0.3 m) along world x
and turned ``--wrong-turn-deg`` (90 deg) about the vertical through the body's joint centroid; it *recovers* at the first frame from which ``--hold`` (10) frames in a row are
within ``--recovery-factor`` (2) times that mode's MPJPE from the true start (same perturbation).

Prints one row per perturbation with the modes side by side, and, with ``--json FILE``, writes
every number (per-frame errors included).
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from .tracker import resolution_arg

__all__ = ['FUSED_KEYPOINT_WEIGHT', 'MODES', 'add_parser', 'bench', 'fusion_case', 'recovery', 'run', 'wrong_start_pose']

#: The compared modes.
MODES = ('silhouettes', 'keypoints', 'fused')
#: Each scene's default rig.
SCENE_RIGS = {'cyclist': 'lab4', 'snowboard': 'outdoor7'}
#: Default ``keypoint_weight`` of the fused mode. The simulated detector's 2 px noise is 15-19 mm
#: after triangulation at 320x240, three times the silhouettes' error, and the keypoint rows'
#: robust scale (0.3 m) keeps it all; at 0.3 the keypoints outweighed the silhouettes (seed 1,
#: none: cyclist 7.2 vs 6.6 mm, snowboarder 6.8 vs 4.1 mm); at 0.1 fused is 5.1 / 4.3 mm and
#: better under noise (cyclist 5.6 vs 8.5, snowboarder 4.8 vs 5.0), and the wrong start still
#: recovers (re-initialisation, frame 2-3). At 0.05 the unperturbed snowboarder is 3.9 mm, but
#: the cyclist's missing camera has a worse joint-angle RMSE than silhouettes (3.37 vs 2.98 deg;
#: 0.1: 2.32). The tracker (0), ``run --keypoints`` and ``demo --real`` (0.3) keep theirs.
FUSED_KEYPOINT_WEIGHT = 0.1
#: Default perturbations.
DEFAULT_PERTURBATIONS = ('none', 'light', 'noise', 'missing-camera')


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``fusion`` subparser."""
    p = subparsers.add_parser(
        'fusion', help='silhouettes vs keypoints vs fused: MPJPE and joint-angle RMSE under perturbations, '
        'wrong-start recovery',
        description='Render a synthetic take per perturbation, track it with silhouettes only, keypoint '
        'triangulation only and silhouettes + keypoints + constraints (simulated detector), print MPJPE and '
        'joint-angle RMSE side by side and the frames a wrong start needs to recover.')
    p.add_argument('--scene', choices=sorted(SCENE_RIGS), default='cyclist')
    p.add_argument('--rig', help="rig name or YAML (default: the scene's rig, lab4 / outdoor7)")
    p.add_argument('--resolution', type=resolution_arg, default=(320, 240), metavar='WxH', help='image size (default 320x240)')
    p.add_argument('--frames', type=int, default=100, help='frame sets per take (default 100)')
    p.add_argument('--seed', type=int, default=1, help='synth seed; also seeds the simulated detector (default 1)')
    p.add_argument('--perturb', nargs='+', default=list(DEFAULT_PERTURBATIONS), metavar='NAME[+NAME]',
                   help='perturbations, one take each (synth/perturb.py): none; light = a step in every camera\'s '
                   'exposure (gain 0.35-0.65) and colour cast at a frame in the 2nd quarter; noise = sensor noise '
                   '12 DN instead of 3; missing-camera = one camera without images over the middle half '
                   '(missing-camera-all: the whole take); combine with + (default: none light noise missing-camera)')
    p.add_argument('--perturb-seed', type=int, default=None, metavar='S',
                   help='seed of the perturbation details (which camera, frame, gains; default --seed)')
    p.add_argument('--modes', nargs='+', choices=MODES, default=list(MODES), help='modes (default all three)')
    p.add_argument('--keypoint-weight', type=float, default=FUSED_KEYPOINT_WEIGHT, metavar='W',
                   help=f'keypoint_weight of the fused mode (default {FUSED_KEYPOINT_WEIGHT})')
    p.add_argument('--wrong-start', nargs='*', choices=MODES[::2], default=['fused'], metavar='MODE',
                   help='modes also run from a wrong start (silhouettes, fused; default fused; none: no mode)')
    p.add_argument('--wrong-start-perturb', nargs='*', default=['none'], metavar='NAME',
                   help='perturbations whose take also gets the wrong-start runs (default: none, the unperturbed take)')
    p.add_argument('--wrong-offset-m', type=float, default=0.3, help='wrong start: shift along world x (m, default 0.3)')
    p.add_argument('--wrong-turn-deg', type=float, default=90.0, help='wrong start: turn about the vertical (deg, default 90)')
    p.add_argument('--recovery-factor', type=float, default=2.0,
                   help='recovered = within this times the true-start MPJPE of the mode (default 2)')
    p.add_argument('--hold', type=int, default=10, help='... for this many frames in a row (default 10)')
    p.add_argument('--jpeg-quality', type=int, metavar='Q', help='write the images as JPEG of this quality (default raw rgb8)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override a tracker parameter of every mode (YAML value), repeatable')
    p.add_argument('--json', help='write the result JSON to this file')
    return p


def wrong_start_pose(model: Any, pose: Any, offset_m: float, turn_deg: float) -> Any:
    """``pose`` turned ``turn_deg`` about the vertical through its joint centroid, then moved ``offset_m`` along x."""
    import numpy as np

    from constrained_mocap_ros.eval.metrics import joint_centres
    from constrained_mocap_ros.kinematics import Pose

    pivot = joint_centres(model, pose).mean(axis=0)
    a = np.deg2rad(turn_deg)
    rot = np.eye(4)
    rot[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    move = np.eye(4)
    move[:3, 3] = pivot - rot[:3, :3] @ pivot + np.array([offset_m, 0.0, 0.0])
    move[:3, :3] = rot[:3, :3]
    return Pose(move @ pose.model2world, pose.theta.copy())


def recovery(errors_mm: list[float], threshold_mm: float, hold: int) -> dict[str, Any]:
    """Where a run's per-frame errors come within ``threshold_mm``.

    Returns:
        ``first_below`` (first frame within), ``recovered_at`` (first frame from which ``hold``
        frames in a row, or all remaining ones, are within; None: never) and ``stays_below_from``
        (first frame from which every later frame is within; None: the last frame is not).
    """
    below = [e <= threshold_mm for e in errors_mm]
    first = next((i for i, b in enumerate(below) if b), None)
    recovered = next((i for i in range(len(below)) if all(below[i:i + hold])), None)
    stays = None
    for i in range(len(below) - 1, -1, -1):
        if not below[i]:
            break
        stays = i
    return {'threshold_mm': threshold_mm, 'first_below': first, 'recovered_at': recovered, 'stays_below_from': stays}


def _render(scene: str, rig: Any, resolution: tuple[int, int], frames: int, seed: int, perturb: str,
            perturb_seed: int | None, jpeg_quality: int | None) -> dict[str, Any]:
    """Render a take into a temporary bag and read it back: model, cameras, frame sets, truth."""
    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.model.loader import load_model_text
    from constrained_mocap_ros.synth.scene import synthesize

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        bag_path = Path(tmp) / 'fusion_bag'
        made = synthesize(scene, rig, frames, tuple(resolution), bag_path, seed=seed, perturb=perturb,
                          perturb_seed=perturb_seed, compressed=jpeg_quality is not None,
                          jpeg_quality=jpeg_quality or 90)
        with BagReader(bag_path) as bag:
            model = load_model_text(bag.description()[0], source=f'{bag_path}:/mocap/model')
            cameras = list(bag.rig())
            sets = [(fs.stamp_ns, dict(fs.messages)) for fs in bag.iter_frame_sets(complete_only=False)]
        truth = read_pose_track(bag_path, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
    return {'model': model, 'cameras': cameras, 'sets': sets, 'truth': truth, 'perturbation': made.perturbation,
            'images': made.images, 'synth_seconds': time.perf_counter() - t0}


def _keypoint_source(take: dict[str, Any], seed: int) -> tuple[Any, Any]:
    from constrained_mocap_ros.keypoints import ImageGatedSource, SimulatedConfig, SimulatedDetector, load_keypoint_map

    kmap = load_keypoint_map(take['model'], 'halpe26')
    detector = SimulatedDetector(take['model'], take['cameras'], take['truth'], kmap, SimulatedConfig(seed=seed))
    return ImageGatedSource(detector), kmap


def _measure(model: Any, estimates: list, truths: list, lost: list[bool]) -> dict[str, Any]:
    from .accuracy import pose_metrics

    numbers = pose_metrics(model, estimates, truths, lost)
    numbers.pop('gear_distance_truth_mm')
    return numbers


def _track(take: dict[str, Any], config: Any, start: Any, source: Any = None, kmap: Any = None) -> dict[str, Any]:
    """Track the take with the region tracker (keypoint rows and re-initialisation when ``source``)."""
    import numpy as np

    from constrained_mocap_ros.keypoints import KeypointFeed
    from constrained_mocap_ros.region import Tracker

    model, truth = take['model'], take['truth']
    feed = KeypointFeed(source, kmap, model, take['cameras']) if source is not None else None
    estimates, truths, lost, latency = [], [], [], []
    with Tracker(model, take['cameras'], config, start) as tracker:
        for n, (stamp, images) in enumerate(take['sets']):
            t = time.perf_counter()
            if feed is None:
                res = tracker.process(images, stamp)
            else:
                res = tracker.process(images, stamp, feed.rows(n, stamp, images, tracker.pose))
                feed.after(res, tracker)
            latency.append((time.perf_counter() - t) * 1e3)
            if stamp in truth:
                estimates.append(res.pose)
                truths.append(truth[stamp])
                lost.append(bool(res.lost))
        counters = dict(tracker.counters)
    out = _measure(model, estimates, truths, lost)
    out['time_per_frame_ms'] = float(np.mean(latency)) if latency else float('nan')
    out['tracker_counters'] = {k: v for k, v in counters.items() if v}
    if feed is not None:
        out['keypoint_counters'] = dict(feed.counters)
    return out


def _keypoints_only(take: dict[str, Any], source: Any, kmap: Any) -> dict[str, Any]:
    """The model fitted to every frame set's triangulated keypoints (see the module docstring)."""
    import numpy as np

    from constrained_mocap_ros.keypoints.autoinit import (
        FIT_ITERATIONS,
        FIT_MAX_STEP,
        InitConfig,
        initial_pose_from_keypoints,
        triangulate_person,
    )
    from constrained_mocap_ros.keypoints.errors import KeypointError
    from constrained_mocap_ros.solver import PointTargets, PoseSolver, SolverConfig, solve_explicit

    model, truth, cameras = take['model'], take['truth'], take['cameras']
    perm = kmap.keypoint_set.swap_permutation()
    config = InitConfig()
    solver = SolverConfig(robust_scale=config.robust_scale, max_iterations=FIT_ITERATIONS, max_step=FIT_MAX_STEP)
    pose = None
    held = 0
    estimates, truths, latency = [], [], []
    for n, (stamp, images) in enumerate(take['sets']):
        t = time.perf_counter()
        people = {c.name: source.people(c.name, n, stamp, images.get(c.name)) for c in cameras}
        try:
            if pose is None:
                pose = initial_pose_from_keypoints(model, cameras, people, kmap, config, frame=n, stamp_ns=stamp).pose
            else:
                _, tri, _ = triangulate_person(cameras, people, perm, config)
                model_pts = kmap.world_points(model, pose)
                fits = []
                for points in (tri.points[kmap.indices], tri.points[perm][kmap.indices]):
                    ok = np.isfinite(points).all(axis=1)
                    gap = float(np.median(np.linalg.norm(points[ok] - model_pts[ok], axis=1))) if ok.any() else np.inf
                    fits.append((gap, ok, points))
                gap, ok, points = min(fits, key=lambda f: f[0])  # labels as triangulated or mirrored
                if np.count_nonzero(ok) < 3:
                    raise KeypointError('fewer than 3 triangulated keypoints')
                targets = PointTargets(kmap.segments[ok], kmap.points[ok], points[ok])
                if model.constraints:
                    pose = solve_explicit(model, pose, targets=targets, config=solver).pose
                else:
                    pose = PoseSolver(model, config=solver).solve(pose, targets=targets).pose
        except KeypointError:
            held += 1  # the previous fit stands (frame 0: the first ground-truth pose, counted)
            if pose is None:
                pose = truth[min(truth)]
        latency.append((time.perf_counter() - t) * 1e3)
        if stamp in truth:
            estimates.append(pose)
            truths.append(truth[stamp])
    out = _measure(model, estimates, truths, [False] * len(estimates))
    out['frames_without_fit'] = held
    out['time_per_frame_ms'] = float(np.mean(latency)) if latency else float('nan')
    return out


def fusion_case(scene: str, rig: Any, resolution: tuple[int, int], frames: int, seed: int, perturb: str,
                config: Any, *, modes: Any = MODES, keypoint_weight: float = FUSED_KEYPOINT_WEIGHT,
                wrong_start: Any = ('fused',),
                wrong_offset_m: float = 0.3, wrong_turn_deg: float = 90.0, recovery_factor: float = 2.0,
                hold: int = 10, perturb_seed: int | None = None, jpeg_quality: int | None = None) -> dict[str, Any]:
    """Render one perturbed take and run every mode on it (see the module docstring).

    Returns:
        ``perturbation`` (what was done), ``modes`` (mode -> numbers), ``wrong_start`` (mode ->
        numbers and ``recovery``), ``synth_seconds``.
    """
    from dataclasses import replace

    take = _render(scene, rig, resolution, frames, seed, perturb, perturb_seed, jpeg_quality)
    truth = take['truth']
    true_start = truth[min(truth)]
    source, kmap = _keypoint_source(take, seed)
    silhouettes = replace(config, keypoint_weight=0.0)
    fused = replace(config, keypoint_weight=keypoint_weight)
    out: dict[str, Any] = {'perturb': perturb, 'perturbation': take['perturbation'], 'images': take['images'],
                           'synth_seconds': take['synth_seconds'], 'modes': {}, 'wrong_start': {}}
    for mode in modes:
        if mode == 'silhouettes':
            out['modes'][mode] = _track(take, silhouettes, true_start)
        elif mode == 'fused':
            out['modes'][mode] = _track(take, fused, true_start, source, kmap)
        else:
            out['modes'][mode] = _keypoints_only(take, source, kmap)
    wrong = wrong_start_pose(take['model'], true_start, wrong_offset_m, wrong_turn_deg)
    for mode in wrong_start or ():
        if mode == 'silhouettes':
            res = _track(take, silhouettes, wrong)
        else:
            res = _track(take, fused, wrong, source, kmap)
        steady = out['modes'].get(mode, {}).get('mpjpe_mm')
        if steady is not None:
            res['recovery'] = recovery(res['mpjpe_per_frame_mm'], recovery_factor * steady, hold)
        res['start'] = {'offset_m': wrong_offset_m, 'turn_deg': wrong_turn_deg}
        out['wrong_start'][mode] = res
    return out


def bench(args: argparse.Namespace) -> dict[str, Any]:
    """Run every perturbation; returns the result dict (``cases``: one per perturbation)."""
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.pipeline.errors import PipelineError
    from constrained_mocap_ros.pipeline.parameters import parse_overrides
    from constrained_mocap_ros.region import TrackerConfig
    from constrained_mocap_ros.synth.errors import SynthError
    from constrained_mocap_ros.synth.perturb import parse_perturbation

    if args.frames < 2:
        raise SystemExit(f'--frames must be >= 2, got {args.frames}')
    if args.jpeg_quality is not None and not 1 <= args.jpeg_quality <= 100:
        raise SystemExit(f'--jpeg-quality must be 1-100, got {args.jpeg_quality}')
    if not args.keypoint_weight > 0:
        raise SystemExit(f'--keypoint-weight must be > 0 (0 is the silhouettes mode), got {args.keypoint_weight}')
    if args.hold < 1 or not args.recovery_factor > 0:
        raise SystemExit(f'--hold must be >= 1 and --recovery-factor > 0, got {args.hold} and {args.recovery_factor}')
    try:
        for name in args.perturb:
            parse_perturbation(name)
        overrides = parse_overrides(args.set, '--set')
    except (PipelineError, SynthError) as err:
        raise SystemExit(f'--perturb / --set: {err}') from err
    if 'keypoint_weight' in overrides:
        raise SystemExit('--set keypoint_weight: use --keypoint-weight (the silhouettes mode has 0)')
    config = TrackerConfig.from_mapping({**TrackerConfig().to_dict(), **overrides}, source='--set')
    rig_name = args.rig or SCENE_RIGS[args.scene]
    rig = load_rig(rig_name)
    cases = [fusion_case(args.scene, rig, tuple(args.resolution), args.frames, args.seed, name, config,
                         modes=args.modes, keypoint_weight=args.keypoint_weight,
                         wrong_start=args.wrong_start if name in args.wrong_start_perturb else (),
                         wrong_offset_m=args.wrong_offset_m, wrong_turn_deg=args.wrong_turn_deg,
                         recovery_factor=args.recovery_factor, hold=args.hold, perturb_seed=args.perturb_seed,
                         jpeg_quality=args.jpeg_quality)
             for name in args.perturb]
    return {'benchmark': 'fusion', 'scene': args.scene, 'rig': rig_name,
            'resolution': f'{args.resolution[0]}x{args.resolution[1]}', 'frames': args.frames, 'seed': args.seed,
            'keypoint_weight': args.keypoint_weight, 'detector': 'simulated halpe26, default rates',
            'overrides': overrides, 'modes': list(args.modes), 'cases': cases}


def _cell(case: dict[str, Any], mode: str, key: str, fmt: str) -> str:
    value = case['modes'].get(mode, {}).get(key)
    return format(value, fmt) if value is not None else '-'


def run(args: argparse.Namespace) -> int:
    """Run, print one row per perturbation (modes side by side) and write ``--json``."""
    result = bench(args)
    modes = result['modes']
    short = {'silhouettes': 'sil', 'keypoints': 'kp', 'fused': 'fused'}
    head = ' '.join(f'{short[m]:>6}' for m in modes)
    print(f"{result['scene']} {result['rig']} {result['resolution']}, {result['frames']} frames, seed {result['seed']}, "
          f"fused keypoint_weight {result['keypoint_weight']}")
    print(f"{'perturb':>18} | MPJPE mm {head} | p95 mm {head} | angle RMSE deg {head} | lost {head} | wrong start")
    for c in result['cases']:
        mp = ' '.join(f"{_cell(c, m, 'mpjpe_mm', '6.1f'):>6}" for m in modes)
        p95 = ' '.join(f"{_cell(c, m, 'p95_mm', '6.1f'):>6}" for m in modes)
        ang = ' '.join(f"{_cell(c, m, 'joint_angle_rmse_deg', '6.2f'):>6}" for m in modes)
        lost = ' '.join(f"{_cell(c, m, 'frames_lost', 'd'):>6}" for m in modes)
        wrong = []
        for mode, w in c['wrong_start'].items():
            rec = w.get('recovery') or {}
            wrong.append(f"{mode} {w['mpjpe_mm']:.1f} mm, recovered at frame {rec.get('recovered_at')} "
                         f"(< {rec.get('threshold_mm', float('nan')):.1f} mm for {args.hold})")
        print(f"{c['perturb']:>18} | MPJPE mm {mp} | p95 mm {p95} | angle RMSE deg {ang} | lost {lost} | {'; '.join(wrong)}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2), encoding='utf-8')
    return 0
