"""``constrained-mocap track --slop``: offline frame sets grouped as the tracker node groups them."""
from __future__ import annotations

import argparse

import pytest

from constrained_mocap_ros.pipeline import TrackerNodeConfig
from constrained_mocap_ros.region.errors import RegionError
from constrained_mocap_ros.tools import run as run_tool
from constrained_mocap_ros.tools import track


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    track.add_parser(parser.add_subparsers())
    return parser.parse_args(['track', 'BAG', '--out', 'OUT', *argv])


def test_default_slop_is_the_tracker_nodes(tmp_path):
    assert _parse().slop == track.DEFAULT_SLOP_MS == pytest.approx(TrackerNodeConfig().slop * 1e3)
    assert run_tool.DEFAULT_TRACKER_SLOP_S == TrackerNodeConfig().slop  # what run gives the player
    assert _parse('--slop', '0').slop == 0.0
    args = _parse('--slop', '-1')
    args.out = str(tmp_path / 'out')
    with pytest.raises(RegionError, match='--slop must be >= 0 ms'):
        track.track_bag(args)
