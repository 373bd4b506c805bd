"""`constrained-mocap bench live`: the live schedule (which sets a busy tracker takes) and the JSON a user scripts against."""
from __future__ import annotations

import json
import math

import pytest

from constrained_mocap_ros.bench.live import replay
from constrained_mocap_ros.cli import main


class _Clock:
    """A wall clock that moves only when the tracker works or the replay sleeps."""

    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += max(0.0, seconds)


def _replay(cost_periods: float, n_sets: int, period: float = 0.1) -> tuple[list, list, _Clock]:
    clock = _Clock()
    calls = []

    def track(index: int, dropped: int, waited: float) -> None:
        calls.append((index, dropped, round(waited / period, 6)))
        clock.now += cost_periods * period

    taken = replay(track, n_sets, period, clock=clock, sleep=clock.sleep)
    return calls, taken, clock


def test_a_tracker_that_keeps_up_takes_every_set_when_it_arrives():
    calls, taken, clock = _replay(0.25, 5)
    assert calls == [(1, 0, 0.0), (2, 0, 0.0), (3, 0, 0.0), (4, 0, 0.0)]
    # It waited for each next set (0.75 of a period after each 0.25-period set), never ahead of it.
    assert [round(s / 0.1, 6) for s in clock.slept] == [0.75, 0.75, 0.75]
    assert [round(t.done - t.arrival, 6) for t in taken] == [0.025] * 4


def test_a_slow_tracker_takes_the_newest_set_and_drops_the_ones_before_it():
    # 2.5 periods a set: set 1 is done at 3.5 (sets 2 and 3 arrived: 3 is taken, 2 dropped, having
    # waited 0.5); done at 6.0, sets 4-6 arrived: 6 taken; the take ends at set 7, which arrives
    # while 6 is tracked: it is taken last (waited 1.5).
    calls, taken, _ = _replay(2.5, 8)
    assert calls == [(1, 0, 0.0), (3, 1, 0.5), (6, 2, 0.0), (7, 0, 1.5)]
    assert [t.index for t in taken] == [1, 3, 6, 7]
    assert sum(t.dropped for t in taken) + len(taken) == 7  # every set after set 0 tracked or dropped
    assert [round(t.done - t.arrival, 6) for t in taken] == [0.25, 0.3, 0.25, 0.4]


def test_replay_refuses_a_period_that_is_not_positive():
    with pytest.raises(ValueError, match='period'):
        replay(lambda *a: None, 3, 0.0)


def test_bench_live_replays_a_bag_at_its_rate_and_alternates_the_configurations(tmp_path, capsys):
    bag = tmp_path / 'take'
    assert main(['synth', '--scene', 'snowboard', '--frames', '4', '--resolution', '160x120', '--out', str(bag)]) == 0
    out = tmp_path / 'live.json'
    code = main(['bench', 'live', '--bag', str(bag), '--cameras', '1', '--fps', '10', '--set', 'workers=0',
                 '--compare', 'threads=1', '--runs', '2', '--json', str(out)])
    assert code == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    assert result['cameras'] == 1 and result['resolution'] == '160x120' and result['sets'] == 4
    assert result['fps'] == pytest.approx(10.0) and result['effort'] == 'ladder'
    assert result['compare']['overrides'] == {'threads': 1}
    for label in ('set', 'compare'):
        runs = result[label]['runs']
        assert len(runs) == 2
        for x in runs:
            # Every set after the first is tracked or dropped, and every tracked one counted at its step.
            assert x['tracked'] + x['dropped'] == 3 and sum(x['sets_at_step'].values()) == x['tracked']
            assert math.isfinite(x['mpjpe_mm']) and x['latency_ms_median'] >= x['core_ms_median'] * 0.999
        assert set(result[label]['median_over_runs']) >= {'tracked_per_s', 'mpjpe_mm', 'latency_ms_p95'}
        assert runs[0]['stage_ms_per_set']['total'] > 0 and runs[0]['iterations_mean'] > 0
    assert 'live replay of' in capsys.readouterr().out
    # A fixed step: every tracked set at it.
    code = main(['bench', 'live', '--bag', str(bag), '--cameras', '1', '--fps', '10', '--effort', 'camera_subset',
                 '--json', str(out)])
    x = json.loads(out.read_text(encoding='utf-8'))['set']['runs'][0]
    assert code == 0 and set(x['sets_at_step']) == {'camera_subset'} and not x['effort_changes']


def test_bench_live_adds_keypoint_rows_to_every_tracked_set(tmp_path):
    take = tmp_path / 'take'
    assert main(['synth', '--scene', 'snowboard', '--frames', '4', '--resolution', '160x120', '--out', str(take)]) == 0
    out = tmp_path / 'live.json'
    assert main(['bench', 'live', '--bag', str(take), '--cameras', '2', '--fps', '10', '--keypoints', 'simulated',
                 '--json', str(out)]) == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    x = result['set']['runs'][0]
    assert result['keypoints'] == 'simulated'
    # The rows of set 0 and of every tracked set; none without --keypoints.
    assert x['keypoints']['frames'] == x['tracked'] + 1
    assert main(['bench', 'live', '--bag', str(take), '--cameras', '2', '--fps', '10', '--json', str(out)]) == 0
    assert json.loads(out.read_text(encoding='utf-8'))['set']['runs'][0]['keypoints'] is None


def _recording(take, path, shift_ns: int = 0):
    """The take's images and descriptions only (stamps moved by ``shift_ns``), as `ingest` writes a recording."""
    from constrained_mocap_ros.bag import BagReader, BagWriter

    with BagReader(take) as src, BagWriter(path) as dst:
        model_yaml, rig_yaml = src.description()
        rig = src.rig()
        dst.write_description(0, model_yaml=model_yaml, rig_yaml=rig_yaml)
        for fs in src.iter_frame_sets():
            for cam in rig:
                dst.write_camera_frame(cam, fs.messages[cam.name], fs.stamp_ns + shift_ns)
    return path


def test_bench_live_replays_a_recording_without_ground_truth_against_an_offline_result(tmp_path, capsys):
    take = tmp_path / 'take'
    assert main(['synth', '--scene', 'snowboard', '--frames', '4', '--resolution', '160x120', '--out', str(take)]) == 0
    recording = _recording(take, tmp_path / 'recording')
    out = tmp_path / 'live.json'
    assert main(['bench', 'live', '--bag', str(recording), '--cameras', '1', '--fps', '10', '--json', str(out)]) == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    x = result['set']['runs'][0]
    assert result['truth'] is False and result['initial_pose'] == 'model initial_pose'
    assert x['tracked'] + x['dropped'] == 3 and math.isnan(x['mpjpe_mm']) and 0.0 <= x['confidence_median'] <= 1.0
    assert 'mpjpe_to_reference_mm' not in x
    # Against an offline result of the same recording: its poses, matched by stamp.
    offline = tmp_path / 'offline'
    assert main(['track', str(recording), '--cameras', 'cam0', '--out', str(offline)]) == 0
    live = tmp_path / 'live'
    assert main(['bench', 'live', '--bag', str(recording), '--cameras', '1', '--fps', '10', '--reference', str(offline),
                 '--record', str(live), '--json', str(out)]) == 0
    x = json.loads(out.read_text(encoding='utf-8'))['set']['runs'][0]
    assert math.isfinite(x['mpjpe_to_reference_mm']) and x['mpjpe_to_reference_mm'] >= 0.0
    # The live poses, written as `track` writes its result: one pose per tracked set, at its stamp.
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.model.loader import load_model_text
    from constrained_mocap_ros.bag import BagReader

    with BagReader(recording) as bag:
        model = load_model_text(bag.description()[0])
    poses = read_pose_track(live, model, joint_topic='/joint_states', tf_topic='/tf')
    assert len(poses) == x['tracked'] and set(poses) <= set(read_pose_track(offline, model, joint_topic='/joint_states',
                                                                             tf_topic='/tf'))
    with pytest.raises(SystemExit, match='already exists'):
        main(['bench', 'live', '--bag', str(recording), '--cameras', '1', '--record', str(live)])
    later = _recording(take, tmp_path / 'later', shift_ns=10**9)
    with pytest.raises(SystemExit, match='none of its poses has the stamp'):
        main(['bench', 'live', '--bag', str(later), '--cameras', '1', '--reference', str(offline)])
    capsys.readouterr()
    assert main(['bench', 'live', '--bag', str(recording), '--cameras', '1', '--reference', str(take)]) == 1
    assert 'no topic /joint_states' in capsys.readouterr().err


def test_bench_live_names_the_option_it_cannot_use(tmp_path):
    bag = tmp_path / 'take'
    assert main(['synth', '--scene', 'snowboard', '--frames', '2', '--resolution', '160x120', '--out', str(bag)]) == 0
    with pytest.raises(SystemExit, match='--cameras must be 1..7'):
        main(['bench', 'live', '--bag', str(bag), '--cameras', '8'])
    with pytest.raises(SystemExit, match='--runs must be >= 1'):
        main(['bench', 'live', '--bag', str(bag), '--runs', '0'])
    with pytest.raises(SystemExit, match='a replay needs at least 2'):
        main(['bench', 'live', '--bag', str(bag), '--sets', '1'])
    with pytest.raises(SystemExit, match='--compare'):
        main(['bench', 'live', '--bag', str(bag), '--compare', 'threads'])
