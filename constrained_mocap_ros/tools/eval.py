"""``constrained-mocap eval``: accuracy of a tracking result bag against a ground-truth bag.

The computation is :func:`constrained_mocap_ros.eval.evaluation.evaluate`; this module is the command.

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

from constrained_mocap_ros.eval.evaluation import evaluate, expected_stamps, match_stamps, pedal_circles, stamp_tolerance_ns

__all__ = ['add_parser', 'evaluate', 'expected_stamps', 'match_stamps', 'pedal_circles', 'run', 'stamp_tolerance_ns']


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``eval`` subcommand."""
    p = subparsers.add_parser(
        'eval',
        help='evaluate a tracking result bag against ground truth (metrics.json + plots)',
        description='Compare /joint_states and /tf of RESULT_BAG with /ground_truth/* of the truth bag.',
    )
    p.add_argument('result', help='result bag written by `constrained-mocap track`')
    p.add_argument('--truth', required=True, help='bag with /ground_truth/joint_states and /ground_truth/tf')
    p.add_argument('--out', help='directory for metrics.json and the PNG plots (default: print only)')
    p.add_argument('--compare', help='second result bag (e.g. tracked with --no-constraints) for side-by-side numbers and Fig. 12')
    p.add_argument('--model', help='model name or YAML (default: from the result or truth bag)')
    p.add_argument('--stamp-tolerance', type=float, default=None, metavar='MS',
                   help='a result frame matches the nearest ground-truth stamp less than this away (ms; default '
                   'half the ground-truth frame period; 0: equal stamps only). A software-synchronised bag '
                   '(synth --jitter-ms) has image stamps off the ground-truth ones')
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``eval``; prints the metrics JSON."""
    print(json.dumps(evaluate(args), indent=2))
    return 0
