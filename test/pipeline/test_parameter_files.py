"""The shipped tracker parameter files are the dataclass defaults (one source of truth)."""

from __future__ import annotations

from pathlib import Path

from constrained_mocap_ros.pipeline import PipelineError, TrackerNodeConfig, default_parameter_files
from constrained_mocap_ros.region import TrackerConfig


def test_config_files_hold_only_dataclass_fields(repo_root: Path):
    """No key the dataclass does not know (the offline track would reject it, the node ignore it).

    A field missing from a file is harmless (node and offline run use its default); regenerate
    the files with `constrained-mocap run --write-params config` to list new fields.
    """
    import dataclasses

    import yaml

    expected = {
        'tracker.yaml': {f.name for f in dataclasses.fields(TrackerConfig)},
        'tracker_node.yaml': {f.name for f in dataclasses.fields(TrackerNodeConfig)},
    }
    assert set(default_parameter_files()) == set(expected)
    for name, fields in expected.items():
        data = yaml.safe_load((repo_root / 'config' / name).read_text(encoding='utf-8'))
        keys = set(data['tracker']['ros__parameters'])
        assert keys <= fields, f'config/{name}: unknown keys {sorted(keys - fields)}'
        assert keys, f'config/{name} is empty'


def test_core_file_is_a_valid_offline_track_config(repo_root: Path):
    config = TrackerConfig.from_yaml(str(repo_root / 'config' / 'tracker.yaml'))
    assert isinstance(config, TrackerConfig)


def test_node_config_rejects_out_of_range_values():
    import pytest

    with pytest.raises(PipelineError, match='slop'):
        TrackerNodeConfig(slop=-1.0)
    with pytest.raises(PipelineError, match='mode'):
        TrackerNodeConfig(mode='fast')
    with pytest.raises(PipelineError, match='source_scale'):
        TrackerNodeConfig(sources=('clip.mp4',), source_scale=0.0)


def test_source_scale_is_refused_where_it_cannot_apply():
    """Only the in-process source's frames are resized: images from topics come at their own size,
    and keypoint messages are pixels of the detector's images, so a scale there would be silently wrong."""
    import pytest

    assert TrackerNodeConfig(sources=('a.mp4',), source_scale=0.125).source_scale == 0.125
    with pytest.raises(PipelineError, match=r'source_scale 0.5 needs the in-process source \(parameter sources'):
        TrackerNodeConfig(source_scale=0.5)
    with pytest.raises(PipelineError, match=r"source_scale 0.5 with keypoint_set 'body25'"):
        TrackerNodeConfig(sources=('a.mp4',), source_scale=0.5, keypoint_set='body25')


def test_shipped_files_are_the_generated_defaults(repo_root: Path):
    """`constrained-mocap run` loads config/tracker*.yaml: a stale value there would make the ROS
    pipeline track with other parameters than the offline `track` (it once ran limb_search_deltas
    [0.3, 0.6] against the default [0.4]). Regenerate with `constrained-mocap run --write-params config`."""
    for name, text in default_parameter_files().items():
        shipped = (repo_root / 'config' / name).read_text(encoding='utf-8')
        assert shipped == text, f'config/{name} differs from the dataclass defaults; regenerate it'
