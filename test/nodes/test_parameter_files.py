"""The shipped tracker parameter files are the dataclass defaults (one source of truth)."""

from __future__ import annotations

from pathlib import Path

from constrained_mocap_ros.nodes.tracker import TrackerNodeConfig, default_parameter_files
from constrained_mocap_ros.region import TrackerConfig


def test_config_files_equal_the_dataclass_defaults(repo_root: Path):
    for name, text in default_parameter_files().items():
        shipped = (repo_root / 'config' / name).read_text(encoding='utf-8')
        assert shipped == text, f'config/{name} is stale: run `constrained-mocap run --write-params config`'


def test_core_file_loads_as_the_offline_track_config(repo_root: Path):
    assert TrackerConfig.from_yaml(str(repo_root / 'config' / 'tracker.yaml')) == TrackerConfig()


def test_node_config_rejects_out_of_range_values():
    import pytest

    from constrained_mocap_ros.nodes.common import NodeError

    with pytest.raises(NodeError, match='slop'):
        TrackerNodeConfig(slop=-1.0)
    with pytest.raises(NodeError, match='mode'):
        TrackerNodeConfig(mode='fast')
