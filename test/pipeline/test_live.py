"""The live effort ladder: named steps down when behind, back up when in time (pipeline/live.py)."""
from __future__ import annotations

import pytest

from constrained_mocap_ros.pipeline.live import EFFORT_STEPS, LIVE_CAMERAS, EffortLadder, apply_effort, effort_overrides
from constrained_mocap_ros.region import TrackerConfig


def test_steps_down_when_behind_and_recovers_when_in_time():
    ladder = EffortLadder(behind_after=2, recover_after=5)
    period = 0.010
    assert ladder.update(0.005, None, 0) is None  # period unknown: no decision
    assert ladder.update(0.012, period, 0) is None  # one late set is not yet "behind"
    assert ladder.update(0.012, period, 0) == 'render_once'
    assert ladder.update(0.009, period, 3) == 'camera_subset'  # dropped sets: at once
    assert ladder.update(0.009, period, 1) == 'fewer_iterations'
    assert ladder.update(0.009, period, 1) == 'no_limb_search'
    assert ladder.update(0.009, period, 1) == 'fewest_iterations'
    assert ladder.update(0.030, period, 5) is None  # the last step holds
    # A set inside the period but above the headroom neither degrades nor counts toward recovery.
    for _ in range(10):
        assert ladder.update(0.0095, period, 0) is None
    changes = [ladder.update(0.004, period, 0) for _ in range(30)]
    assert [c for c in changes if c] == ['no_limb_search', 'fewer_iterations', 'camera_subset', 'render_once', 'full']
    assert changes.index('no_limb_search') == 4 and ladder.name == 'full'


def test_each_step_cuts_per_frame_work_and_keeps_the_rest():
    cfg = TrackerConfig(iterations=6, min_iterations=2, silhouette_every=3)
    assert effort_overrides(cfg, 'full') == {}
    assert effort_overrides(cfg, 'render_once') == {'silhouette_every': 6}
    assert effort_overrides(cfg, 'camera_subset') == {'silhouette_every': 6, 'camera_subset': LIVE_CAMERAS}
    # Iterations cut in two steps: two thirds (rounded up), then half; rendered once at each.
    fewer = effort_overrides(cfg, 'fewer_iterations')
    assert fewer == {'iterations': 4, 'min_iterations': 2, 'silhouette_every': 4, 'camera_subset': LIVE_CAMERAS}
    no_limb = effort_overrides(cfg, 'no_limb_search')
    assert no_limb == {**fewer, 'limb_search': False}
    assert effort_overrides(cfg, 'fewest_iterations') == {**no_limb, 'iterations': 3, 'silhouette_every': 3}
    assert EFFORT_STEPS[-1] == 'fewest_iterations'
    assert effort_overrides(TrackerConfig(iterations=9), 'fewer_iterations')['iterations'] == 6
    assert effort_overrides(TrackerConfig(iterations=9), 'fewest_iterations')['iterations'] == 4
    # A configured subset smaller than the step's is kept.
    assert effort_overrides(TrackerConfig(camera_subset=2), 'camera_subset')['camera_subset'] == 2
    # Never more iterations than configured, and a valid TrackerConfig at every step.
    tiny = TrackerConfig(iterations=1, min_iterations=1)
    for step in EFFORT_STEPS:
        out = effort_overrides(tiny, step)
        assert out.get('iterations', 1) == 1
        TrackerConfig(**{**tiny.to_dict(), **out})

    class Core:
        config = cfg

    core = Core()
    apply_effort(core, cfg, 'fewest_iterations')
    assert core.config.iterations == 3 and not core.config.limb_search and core.config.camera_subset == LIVE_CAMERAS
    assert core.config.band_px == cfg.band_px
    apply_effort(core, cfg, 'full')
    assert core.config == cfg
    with pytest.raises(ValueError, match='effort step'):
        effort_overrides(cfg, 'turbo')


def test_the_ladder_goes_no_lower_than_its_floor():
    ladder = EffortLadder(behind_after=1, recover_after=2, floor=EFFORT_STEPS.index('camera_subset'))
    for _ in range(10):  # behind all the time, sets dropped every time
        ladder.update(0.05, 0.010, 2)
    assert ladder.name == 'camera_subset'
    assert [ladder.update(0.004, 0.010, 0) for _ in range(4)] == [None, 'render_once', None, 'full']


def test_steps_that_change_nothing_for_the_rig_are_gone_past():
    """A 4-camera rig: ``camera_subset`` (at most 4 cameras) tracks as ``render_once`` does, so
    the ladder goes from ``render_once`` to ``fewer_iterations`` and back without stopping there."""
    from constrained_mocap_ros.pipeline.live import idle_steps

    cfg = TrackerConfig()
    assert idle_steps(cfg, LIVE_CAMERAS) == {'camera_subset'}
    assert idle_steps(cfg, 7) == frozenset()
    assert idle_steps(TrackerConfig(silhouette_every=cfg.iterations), 7) == {'render_once'}  # renders once already
    assert idle_steps(TrackerConfig(limb_search=False), 7) == {'no_limb_search'}
    assert idle_steps(TrackerConfig(iterations=3), 7) == {'render_once', 'fewest_iterations'}  # 2 of 3 either way
    ladder = EffortLadder(behind_after=1, recover_after=2, idle=idle_steps(cfg, LIVE_CAMERAS))
    assert [ladder.update(0.05, 0.010, 1) for _ in range(5)] == ['render_once', 'fewer_iterations', 'no_limb_search',
                                                                 'fewest_iterations', None]
    assert [ladder.update(0.004, 0.010, 0) for _ in range(8)] == [None, 'no_limb_search', None, 'fewer_iterations',
                                                                  None, 'render_once', None, 'full']
    # An idle floor: the ladder stops at the step above it.
    ladder = EffortLadder(behind_after=1, floor=EFFORT_STEPS.index('camera_subset'), idle=frozenset({'camera_subset'}))
    assert [ladder.update(0.05, 0.010, 1) for _ in range(3)] == ['render_once', None, None]


def test_an_occasional_slow_set_does_not_keep_the_ladder_down():
    """Up after ``recover_after`` sets without drops of which ``recover_share`` were in time: one
    slow set in ten goes up, two do not; a dropped set starts the count again."""
    period = 0.010
    for slow, up in ((1, True), (2, False)):
        ladder = EffortLadder(behind_after=1, recover_after=10, recover_share=0.9, step=3)
        times = [0.009 if i < slow else 0.004 for i in range(10)]  # 0.009 s: in the period, above the headroom
        changes = [ladder.update(t, period, 0) for t in times]
        assert (changes[-1] == 'camera_subset') is up and changes[:-1] == [None] * 9
    ladder = EffortLadder(behind_after=1, recover_after=10, step=3, floor=3)
    assert [ladder.update(0.004, period, 0) for _ in range(9)] == [None] * 9
    assert ladder.update(0.004, period, 1) is None  # dropped: down (at the floor, so no change), count restarts
    assert [ladder.update(0.004, period, 0) for _ in range(10)][-1] == 'camera_subset'
    assert [ladder.update(0.004, period, 0) for _ in range(9)] == [None] * 9  # the count restarts at a change
