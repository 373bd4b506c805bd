"""``constrained-mocap eval``: accuracy of a tracking result bag against a ground-truth bag.

Prints and writes ``DIR/metrics.json`` and the plots of paper Figs. 10 and 12; what is computed,
how result and truth frames are matched and what counts as lost or missing is described in
:mod:`constrained_mocap_ros.eval.evaluation` (:func:`~constrained_mocap_ros.eval.evaluation.evaluate`).
This module is the command.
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
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``eval``; prints the metrics JSON (progress on stderr unless ``--no-progress``)."""
    args.progress = not getattr(args, 'no_progress', True)  # a Namespace built by hand: quiet
    print(json.dumps(evaluate(args), indent=2))
    return 0
