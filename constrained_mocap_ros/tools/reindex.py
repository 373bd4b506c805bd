"""``constrained-mocap reindex BAG``: make a bag left by a killed recorder readable again.

The recorder checkpoints its bag every ``flush_period`` seconds
(:mod:`constrained_mocap_ros.bag.crash_safe`); after a SIGKILL, a power cut or the OOM killer
a sqlite3 bag opens as it is, and an MCAP bag needs its footer, which this command adds after the
last complete record. Idempotent: a complete bag is left alone.
"""
from __future__ import annotations

import argparse
import json

__all__ = ['add_parser', 'run']


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``reindex`` subcommand."""
    p = subparsers.add_parser(
        'reindex',
        help='repair a bag left by a killed recorder (adds the MCAP footer after the last complete chunk)',
        description='Make a bag whose recorder was killed readable: everything up to its last checkpoint '
        '(recorder parameter flush_period, default 1 s) is kept.',
    )
    p.add_argument('bag', help='bag directory')
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``reindex``; prints what was done and the message counts as JSON."""
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.bag.crash_safe import reindex

    result = reindex(args.bag)
    with BagReader(args.bag) as reader:
        counts = reader.message_counts()
    print(json.dumps({'storage_file': str(result.storage_file), 'repaired': result.repaired,
                      'dropped_bytes': result.dropped_bytes, 'messages': counts}, indent=2))
    return 0
