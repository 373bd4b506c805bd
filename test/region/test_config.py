"""TrackerConfig: flat user-facing keys; the parts' settings are filled from them by name."""
from __future__ import annotations

from dataclasses import fields

import pytest

from constrained_mocap_ros.region import DensityConfig, ForceConfig, RegionError, TrackerConfig
from constrained_mocap_ros.region.camera_group import GroupSettings
from constrained_mocap_ros.region.config import settings_from
from constrained_mocap_ros.region.limb_search import LimbSearchConfig
from constrained_mocap_ros.solver import SolverConfig

CHANGED = TrackerConfig(
    density_bins=12, l_bins=4, forgetting=0.5, band_px=14, density_level=1, contour_spacing_px=3.0,
    roi_margin_px=20, threads=2, search_samples=7, sample_step_px=0.5, damping=0.01, damping_mode='fixed',
    robust_scale=0.05, constraint_weight_scale=2.0, max_step_m=0.03, limb_agreement=0.3, limb_min_samples=9,
    limb_search_deltas=(0.2, 0.5), limb_energy_gain=2.0, limb_search_max_segments=2, limb_chain_depth=3,
    limb_retry_interval=5, limb_retry_max_interval=20, limb_hidden_interval=7,
)


@pytest.mark.parametrize('part', ['density_config', 'group_settings', 'force_config', 'limb_search_config'])
def test_every_shared_field_name_takes_the_tracker_value(part):
    settings = getattr(CHANGED, part)()
    shared = {f.name for f in fields(settings)} & {f.name for f in fields(TrackerConfig)}
    assert shared, part
    for name in shared:
        assert getattr(settings, name) == getattr(CHANGED, name), (part, name)


def test_the_parts_get_the_tracker_settings():
    assert CHANGED.group_settings().density == CHANGED.density_config() == DensityConfig(
        density_bins=12, l_bins=4, forgetting=0.5, band_px=14)
    assert CHANGED.force_config() == ForceConfig(search_samples=7, sample_step_px=0.5, kernels='auto')
    # The kernel choice reaches every part that has compiled kernels.
    numpy_only = TrackerConfig(kernels='numpy')
    assert numpy_only.force_config().kernels == numpy_only.group_settings().kernels == 'numpy'
    assert numpy_only.solver_config([]).kernels == 'numpy'
    assert CHANGED.force_config(2.0).search_samples == 14
    assert TrackerConfig(search_samples=1).force_config(0.2).search_samples == 1
    assert CHANGED.limb_search_config().limb_search_deltas == (0.2, 0.5)
    solver = CHANGED.solver_config(['a', 'b'])
    assert (solver.damping, solver.damping_mode, solver.robust_scale, solver.constraint_weight_scale) == (
        0.01, 'fixed', 0.05, 2.0)
    assert solver.max_step == pytest.approx(0.12) and solver.enabled_constraints == ('a', 'b') and solver.use_constraints
    assert solver.data_normalization == 'mean' and solver.joint_limits == 'clamp'
    none = CHANGED.solver_config([])
    assert not none.use_constraints and none.enabled_constraints is None


def test_every_tracker_field_is_a_flat_scalar_or_list_key():
    # The YAML keys, ROS parameter names and --set keys are these flat field names.
    for f in fields(TrackerConfig):
        value = getattr(TrackerConfig(), f.name)
        assert isinstance(value, (bool, int, float, str, tuple)), f.name
    assert set(TrackerConfig().to_dict()) == {f.name for f in fields(TrackerConfig)}


def test_settings_from_uses_overrides_for_shared_names():
    assert settings_from(ForceConfig, TrackerConfig(search_samples=3), search_samples=9).search_samples == 9
    assert isinstance(settings_from(SolverConfig, TrackerConfig()), SolverConfig)
    assert isinstance(TrackerConfig().group_settings(), GroupSettings)
    assert isinstance(TrackerConfig().limb_search_config(), LimbSearchConfig)


def test_unknown_and_out_of_range_parameters_name_the_source():
    with pytest.raises(RegionError, match=r'cfg\.yaml: unknown tracker parameter .solver_backend.'):
        TrackerConfig.from_mapping({'solver_backend': 'local'}, source='cfg.yaml')
    with pytest.raises(RegionError, match='iterations = 0 is out of range'):
        TrackerConfig(iterations=0)
