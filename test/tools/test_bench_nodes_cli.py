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


def test_param_items_go_to_the_named_node_and_bad_ones_are_refused():
    import pytest

    got = bench_nodes.node_params(['tracker:executor:=events', 'recorder:flush_period:=0.5', 'tracker:iterations:=2'])
    assert got == {'camera_ingest': [], 'tracker': ['executor:=events', 'iterations:=2'],
                   'recorder': ['flush_period:=0.5']}
    for bad in ('tracker:executor=events', 'player:rate:=2', 'executor:=events'):
        with pytest.raises(SystemExit, match='--param'):
            bench_nodes.node_params([bad])


def test_a_live_pose_is_matched_to_its_frame_by_stamp_not_by_count():
    from constrained_mocap_ros.video import video_time_ns

    base = 1_766_000_000_123_456_789
    # 30 Hz: frame k is stamped base + round(k / 30 s); the recorder may have missed any CameraInfo.
    for k in (0, 1, 2, 29, 30, 391):
        assert bench_nodes.frame_index(base + video_time_ns(k, 30.0), base, 30.0) == k
    assert bench_nodes.frame_index(base + video_time_ns(7, 30.0) + 400_000, base, 30.0) == 7
    # Between two frames' stamps, or before the first frame: no frame.
    assert bench_nodes.frame_index(base + video_time_ns(7, 30.0) + 16_000_000, base, 30.0) is None
    assert bench_nodes.frame_index(base - video_time_ns(1, 30.0), base, 30.0) is None
