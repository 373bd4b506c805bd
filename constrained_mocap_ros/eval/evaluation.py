"""Accuracy of a tracking result bag against a ground-truth bag: what ``constrained-mocap eval`` computes.

Prints and writes ``DIR/metrics.json`` (keys ``mpjpe_mm``, ``p95_mm``, ``joint_angle_error_deg``,
``constraint_distance_mm`` by set name, ``circle_fit_residual_mm``, ``frames_lost``,
``frames_missing``, and with ``--compare`` the same under ``compare``) and the plots ``DIR/feet_trajectories.png`` (paper
Fig. 10) and ``DIR/constraint_distance.png`` (paper Fig. 12, with and without constraints).

Result and truth are matched by stamp: each ground-truth stamp with the nearest result stamp
less than ``--stamp-tolerance`` (default half the ground-truth frame period) away, so frame sets
of a software-synchronised bag (``synth --jitter-ms``; a set is stamped with its newest image)
find their ground truth. A frame set the tracker was given (a ground-truth stamp with an image
of at least one camera near it in the truth bag) but that has no pose in the result bag is
*missing*: ``frames_missing`` counts those, and ``frames_lost`` is the frames the tracker reported
lost plus the missing ones. The accuracy numbers cover the matched frames (``frames``).

The frames the tracker reported lost come from the per-frame JSON on ``/mocap/diagnostics``
(``lost``, by ``stamp_ns``), which the offline ``track`` writes and the tracker node publishes
(``constrained-mocap run`` records it): both kinds of result bag are read the same way. Matched
frames without such a record count as not lost, and stderr says how many there are.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ['check_inputs', 'evaluate', 'expected_stamps', 'match_stamps', 'pedal_circles', 'stamp_tolerance_ns']

#: A foot path is drawn with its fitted circle when the fit's RMS is below this fraction of the radius.
CIRCLE_PLOT_MAX_RMS_FRACTION = 0.25
#: ... and when the ground truth of that point moves on a circle: its fit's RMS is below this
#: fraction of the radius (a foot on a pedal: ~1e-7; any short path of a hopping snowboard boot
#: fits some arc to a few percent, which is no pedal circle).
TRUTH_CIRCLE_MAX_RMS_FRACTION = 0.01


def stamp_tolerance_ns(truth_stamps: Any) -> int:
    """Half the median ground-truth frame period (ns); 0 for fewer than two stamps."""
    import numpy as np

    ordered = np.unique(np.asarray(sorted(truth_stamps), dtype=np.int64))
    return int(np.median(np.diff(ordered)) // 2) if len(ordered) > 1 else 0


def _nearest(sorted_stamps: list[int], stamp: int) -> list[int]:
    import bisect

    i = bisect.bisect_left(sorted_stamps, stamp)
    return sorted_stamps[max(0, i - 1):i + 1]


def match_stamps(stamps: Any, truth_stamps: Any, tolerance_ns: int) -> dict[int, int]:
    """Pair ground-truth stamps with result stamps: ``{truth stamp: result stamp}``, one-to-one.

    Each pair is nearest-first and less than ``tolerance_ns`` apart (equal stamps always match;
    ``tolerance_ns`` 0 matches equal stamps only).
    """
    truth_sorted = sorted(set(truth_stamps))
    pairs = sorted((abs(s - t), t, s) for s in set(stamps) for t in _nearest(truth_sorted, s)
                   if s == t or abs(s - t) < tolerance_ns)
    out: dict[int, int] = {}
    used: set[int] = set()
    for _, t, s in pairs:
        if t not in out and s not in used:
            out[t] = s
            used.add(s)
    return out


def _model(args: argparse.Namespace) -> Any:
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.eval.errors import EvalError
    from constrained_mocap_ros.model.loader import load_model, load_model_text

    if args.model:
        return load_model(args.model)
    for path in (args.result, args.truth):
        with BagReader(path) as bag:
            text, _ = bag.description()
        if text:
            return load_model_text(text, source=f'{path}:/mocap/model')
    msg = f'no model stored in {args.result} or {args.truth}; pass --model'
    raise EvalError(msg)


def expected_stamps(truth_bag: str, truth: dict, tolerance_ns: int = 0) -> set[int]:
    """Stamps the tracker was given: ground-truth stamps with an image of at least one camera
    (at that stamp, or less than ``tolerance_ns`` from it).

    A truth bag without image topics (poses only) expects every ground-truth stamp.
    """
    from constrained_mocap_ros.eval.poses import read_frame_stamps

    images = read_frame_stamps(truth_bag)
    if not images:
        return set(truth)
    ordered = sorted(images)
    return {t for t in truth if any(s == t or abs(s - t) < tolerance_ns for s in _nearest(ordered, t))}


def pedal_circles(names: list[str], estimate: Any, truth: Any) -> list[tuple[str, Any]]:
    """The circles of Fig. 10: ``(name, eval.metrics.Circle)`` fitted to each estimated point path.

    A point gets one when its ground-truth path is a circle (:data:`TRUTH_CIRCLE_MAX_RMS_FRACTION`,
    a foot on a pedal crank) and the estimated path is close to one
    (:data:`CIRCLE_PLOT_MAX_RMS_FRACTION`).

    Args:
        names: K point names.
        estimate: shape (F, K, 3), tracked point paths (m).
        truth: shape (F, K, 3), the same points in the ground truth (m).
    """
    import numpy as np

    from constrained_mocap_ros.eval.metrics import fit_circle

    out = []
    for k, name in enumerate(names):
        real = fit_circle(truth[:, k])
        if not (np.isfinite(real.rms_m) and real.rms_m < TRUTH_CIRCLE_MAX_RMS_FRACTION * real.radius_m):
            continue
        c = fit_circle(estimate[:, k])
        if np.isfinite(c.rms_m) and c.rms_m < CIRCLE_PLOT_MAX_RMS_FRACTION * c.radius_m:
            out.append((name, c))
    return out


def _load_run(path: str, model: Any, truth: dict, expected: set[int], tolerance_ns: int = 0) -> dict[str, Any]:
    from constrained_mocap_ros.eval.errors import EvalError
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.eval.poses import read_diagnostics
    from constrained_mocap_ros.bag.topics import DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, TF_TOPIC

    est = read_pose_track(path, model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
    match = match_stamps(est, truth, tolerance_ns)  # truth stamp -> result stamp
    stamps = sorted(match)
    if not stamps:
        near = f'within {tolerance_ns * 1e-6:g} ms of' if tolerance_ns else 'equal to'
        msg = (f'{path}: no frame stamp {near} a ground-truth stamp ({len(est)} result frames, '
               f'{len(truth)} ground-truth frames); see --stamp-tolerance')
        raise EvalError(msg)
    diag = read_diagnostics(path, DIAGNOSTICS_TOPIC)
    lost = [bool(diag.get(match[s], {}).get('lost', False)) for s in stamps]
    missing = sorted(expected - set(match))
    return {'stamps': stamps, 'est': [est[match[s]] for s in stamps], 'truth': [truth[s] for s in stamps],
            'lost': lost, 'missing': missing, 'expected': len(expected),
            'no_diagnostics': sum(match[s] not in diag for s in stamps), 'unmatched': len(est) - len(match),
            'tolerance_ns': tolerance_ns}


def _report_missing(path: str, run: dict[str, Any]) -> None:
    if run['unmatched']:
        print(f'eval: {path}: {run["unmatched"]} result frames have no ground-truth stamp within '
              f'{run["tolerance_ns"] * 1e-6:g} ms (or one nearer to another result frame); not evaluated',
              file=sys.stderr)
    if run['no_diagnostics']:
        from constrained_mocap_ros.bag.topics import DIAGNOSTICS_TOPIC

        print(f'eval: {path}: {run["no_diagnostics"]} of {len(run["stamps"])} result frames have no per-frame '
              f'diagnostics on {DIAGNOSTICS_TOPIC}; whether the tracker lost them is unknown (counted as not lost)',
              file=sys.stderr)
    if run['missing']:
        shown = ', '.join(str(s) for s in run['missing'][:5]) + (', ...' if len(run['missing']) > 5 else '')
        print(f'eval: {path}: {len(run["missing"])} of {run["expected"]} frame sets of the truth bag have no '
              f'result (counted as lost): stamps {shown}', file=sys.stderr)


def check_inputs(args: argparse.Namespace) -> None:
    """Fail before any work when a bag lacks what ``eval`` compares.

    The truth bag needs ``/ground_truth/joint_states`` and ``/ground_truth/tf``; each result bag
    ``/joint_states`` and ``/tf``.

    Raises:
        EvalError: naming the bag and the missing topics.
        BagError: a bag cannot be read.
    """
    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
    from constrained_mocap_ros.bag.topics import JOINT_STATES_TOPIC, TF_TOPIC
    from constrained_mocap_ros.eval.errors import EvalError

    wanted = [(args.truth, (GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC), 'ground truth', '--truth')]
    for path, flag in ((args.result, 'result bag'), (getattr(args, 'compare', None), '--compare')):
        if path:
            wanted.append((path, (JOINT_STATES_TOPIC, TF_TOPIC), 'tracking results', flag))
    for path, topics, what, flag in wanted:
        with BagReader(path) as bag:
            present = set(bag.topics)
        missing = [t for t in topics if t not in present]
        if missing:
            hint = (' (a bag from `constrained-mocap synth` has it; a recorded or real-footage bag has none)'
                    if what == 'ground truth' else '')
            msg = (f'{flag} {path} has no {what}: topics {", ".join(missing)} missing{hint}; '
                   f'it has {", ".join(sorted(present)) or "no topics"}')
            raise EvalError(msg)


class _Steps:
    """Progress of ``eval`` on stderr: one tqdm step per stage (off unless ``args.progress``)."""

    def __init__(self, args: argparse.Namespace, stages: list[str]) -> None:
        self._bar = None
        if getattr(args, 'progress', False):
            from tqdm import tqdm

            self._bar = tqdm(total=len(stages), desc='eval', unit='step', file=sys.stderr)

    def __call__(self, stage: str) -> None:
        if self._bar is not None:
            self._bar.set_postfix_str(stage)
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def evaluate(args: argparse.Namespace) -> dict[str, Any]:
    """Compute metrics (and plots with ``--out``); returns the metrics dict.

    ``args.progress`` (optional, default False) shows the stages on stderr.
    """
    check_inputs(args)
    stages = ['model', 'ground truth', 'result'] + (['compare'] if args.compare else []) + (
        ['plots'] if args.out else [])
    steps = _Steps(args, stages)
    try:
        return _evaluate(args, steps)
    finally:
        steps.close()


def _evaluate(args: argparse.Namespace, step: _Steps) -> dict[str, Any]:
    import numpy as np

    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC
    from constrained_mocap_ros.eval.metrics import (
        constraint_distance_series,
        foot_points,
        foot_segment_points,
        summarize,
        trajectories,
    )
    from constrained_mocap_ros.eval.errors import EvalError
    from constrained_mocap_ros.eval.plots import plot_constraint_distances, plot_feet_trajectories
    from constrained_mocap_ros.bag.poses import read_pose_track

    model = _model(args)
    step('model')
    truth = read_pose_track(args.truth, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
    step('ground truth')
    tolerance_ms = getattr(args, 'stamp_tolerance', None)
    if tolerance_ms is not None and not tolerance_ms >= 0.0:
        msg = f'--stamp-tolerance must be >= 0 ms, got {tolerance_ms!r}'
        raise EvalError(msg)
    tolerance = stamp_tolerance_ns(truth) if tolerance_ms is None else round(tolerance_ms * 1e6)
    expected = expected_stamps(args.truth, truth, tolerance)
    main = _load_run(args.result, model, truth, expected, tolerance)
    step('result')
    _report_missing(args.result, main)
    metrics = summarize(model, main['est'], main['truth'], lost=main['lost'], missing=len(main['missing']))
    metrics['result'] = str(args.result)
    cmp = None
    if args.compare:
        cmp = _load_run(args.compare, model, truth, expected, tolerance)
        step('compare')
        _report_missing(args.compare, cmp)
        metrics['compare'] = summarize(model, cmp['est'], cmp['truth'], lost=cmp['lost'], missing=len(cmp['missing']))
        metrics['compare']['result'] = str(args.compare)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        # Fig. 10: the constrained foot points plus both ankles.
        feet = foot_points(model)
        n_constrained = len(feet)  # the points the constraints hold on the gear
        names = {f.name for f in feet}
        feet += [f for f in foot_segment_points(model) if f.name not in names]
        t0 = main['stamps'][0]
        if feet:
            est_feet = trajectories(model, main['est'], feet)
            truth_feet = trajectories(model, main['truth'], feet)
            # The pedal circle of Fig. 10, for the constrained foot points that move on one.
            circles = pedal_circles([f.name for f in feet[:n_constrained]], est_feet[:, :n_constrained],
                                    truth_feet[:, :n_constrained])
            labels = [f.name for f in feet[:n_constrained]] + [f'{f.name} ankle' for f in feet[n_constrained:]]
            plot_feet_trajectories(
                out / 'feet_trajectories.png', labels,
                est_feet, truth_feet,
                trajectories(model, cmp['est'], feet) if cmp else None,
                title=f'{model.name}: feet trajectories (Fig. 10)', circles=circles)
        if model.constraints:
            times = (np.array(main['stamps']) - t0) * 1e-9
            plot_constraint_distances(
                out / 'constraint_distance.png', times, constraint_distance_series(model, main['est']),
                constraint_distance_series(model, cmp['est']) if cmp else None,
                (np.array(cmp['stamps']) - t0) * 1e-9 if cmp else None,
                title=f'{model.name}: constraint distance (Fig. 12)')
        (out / 'metrics.json').write_text(json.dumps(metrics, indent=2), encoding='utf-8')
        step('plots')
    return metrics
