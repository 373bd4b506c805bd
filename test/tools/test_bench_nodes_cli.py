"""``constrained-mocap bench-nodes`` takes ``--json FILE`` like ``bench solver|tracker``."""
from __future__ import annotations

import argparse

from constrained_mocap_ros.tools import bench_nodes


def test_json_option_has_the_same_name_as_for_the_other_benchmarks():
    parser = argparse.ArgumentParser()
    bench_nodes.add_parser(parser.add_subparsers())
    assert parser.parse_args(['bench-nodes', '--json', 'a.json']).json_out == 'a.json'
    assert parser.parse_args(['bench-nodes', '--json-out', 'b.json']).json_out == 'b.json'
    assert parser.parse_args(['bench-nodes']).json_out == 'bench_nodes.json'
