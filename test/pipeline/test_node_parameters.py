"""Config dataclasses as ROS parameters: descriptions, kinds, ranges and validation for all four nodes."""

from __future__ import annotations

import dataclasses

import pytest

from constrained_mocap_ros.pipeline import (
    BagPlayerConfig,
    CameraIngestConfig,
    PipelineError,
    RecorderConfig,
    TrackerNodeConfig,
)
from constrained_mocap_ros.pipeline.parameters import parameter_specs, parse_overrides
from constrained_mocap_ros.region import TrackerConfig

CONFIGS = (TrackerNodeConfig, BagPlayerConfig, RecorderConfig, CameraIngestConfig, TrackerConfig)


@pytest.mark.parametrize('config_type', CONFIGS, ids=lambda c: c.__name__)
def test_every_field_is_a_described_parameter_whose_default_is_valid(config_type) -> None:
    specs = parameter_specs(config_type)
    assert [s.name for s in specs] == [f.name for f in dataclasses.fields(config_type)]
    undocumented = [s.name for s in specs if not s.description]
    assert undocumented == [], f'{config_type.__name__}: no Attributes: entry for {undocumented}'
    for spec in specs:
        if spec.range is not None:
            lo, hi = spec.range
            values = spec.default if isinstance(spec.default, tuple) else (spec.default,)
            assert all(lo <= v <= hi for v in values), spec
        if spec.choices is not None:
            assert spec.default in spec.choices, spec
    config_type()  # the defaults pass the dataclass's own validation


def test_kinds_ranges_and_choices_reach_the_specs() -> None:
    specs = {s.name: s for s in parameter_specs(TrackerNodeConfig)}
    assert (specs['slop'].kind, specs['slop'].range) == ('double', (0.0, 10.0))
    assert (specs['queue_size'].kind, specs['queue_size'].range) == ('integer', (1, 1000))
    assert specs['cameras'].kind == 'string_array' and specs['cameras'].default == ()
    assert specs['mode'].choices == ('replay', 'live') and specs['dry_run'].kind == 'bool'
    ingest = {s.name: s for s in parameter_specs(CameraIngestConfig)}
    assert ingest['roi'].kind == 'integer_array' and ingest['encoding'].choices == ('rgb8', 'bgr8', 'mono8')
    core = {s.name: s for s in parameter_specs(TrackerConfig)}
    assert core['limb_search_deltas'].kind == 'double_array' and core['disabled_constraints'].kind == 'string_array'


def test_bad_values_name_the_node_and_the_parameter() -> None:
    with pytest.raises(PipelineError, match=r'bag_player parameter rate = 0.0 is outside'):
        BagPlayerConfig(rate=0.0)
    with pytest.raises(PipelineError, match=r"recorder parameter storage = 'zip': expected one of"):
        RecorderConfig(storage='zip')
    with pytest.raises(PipelineError, match='2 cameras .* but 1 sources'):
        CameraIngestConfig(cameras=('a', 'b'), sources=('0',))
    with pytest.raises(PipelineError, match='parameter frame_ids has 1 entries for 2 cameras'):
        CameraIngestConfig(cameras=('a', 'b'), sources=('0', '1'), frame_ids=('x',))
    with pytest.raises(PipelineError, match='roi'):
        CameraIngestConfig(roi=(0, 0, -1, 10))


def test_overrides_are_yaml_values() -> None:
    assert parse_overrides(['iterations=4', 'limb_search_deltas=[0.3, 0.6]', 'use_constraints=false']) == {
        'iterations': 4, 'limb_search_deltas': [0.3, 0.6], 'use_constraints': False}
    with pytest.raises(PipelineError, match="--compare 'iterations': expected KEY=VALUE"):
        parse_overrides(['iterations'], '--compare')
