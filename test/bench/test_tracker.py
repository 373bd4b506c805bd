"""`constrained-mocap bench tracker`: the JSON a user scripts against (not its speed)."""
from __future__ import annotations

import json
import math

from constrained_mocap_ros.cli import main


def test_bench_tracker_writes_fps_compare_and_stride(tmp_path, capsys):
    out = tmp_path / 'bt.json'
    code = main(['bench', 'tracker', '--cameras', '2', '--resolution', '160x120', '--frames', '2', '--stride', '2',
                 '--compare', 'workers=0', '--json', str(out)])
    assert code == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    assert result['stride'] == 2 and result['gaps'] == [2] and result['frames'] == 2 and result['cameras'] == 2
    assert result['fps'] > 0 and math.isfinite(result['latency_ms_median'])
    assert result['frames_lost'] >= 0 and math.isfinite(result['mpjpe_mm'])
    assert sorted(n for g in result['camera_groups'] for n in g) == ['cam0', 'cam1']
    assert result['compare']['overrides'] == {'workers': 0}
    assert result['compare']['workers'] == 0 and result['compare']['camera_groups'] == [['cam0', 'cam1']]
    assert result['speedup'] > 0
    assert 'speedup' in capsys.readouterr().out


def test_bench_tracker_rejects_a_malformed_override(capsys):
    import pytest

    with pytest.raises(SystemExit, match='--compare'):
        main(['bench', 'tracker', '--cameras', '1', '--resolution', '160x120', '--frames', '1', '--compare', 'workers'])


def test_bench_tracker_tracks_at_irregular_gaps(tmp_path, capsys):
    out = tmp_path / 'bt.json'
    code = main(['bench', 'tracker', '--cameras', '1', '--resolution', '160x120', '--frames', '2', '--gaps', '2,3',
                 '--set', 'workers=0', '--json', str(out)])
    assert code == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    # Sets 0 (densities), 2 and 5 of a 6-set take: two timed, at gaps of 2 and 3 sets.
    assert result['gaps'] == [2, 3] and result['stride'] is None and result['frames'] == 2
    assert math.isfinite(result['mpjpe_mm'])
    assert 'gaps of [2, 3]' in capsys.readouterr().out


def test_bench_tracker_takes_its_frames_from_a_given_bag(tmp_path, capsys):
    import pytest

    bag = tmp_path / 'take'
    assert main(['synth', '--scene', 'snowboard', '--frames', '4', '--resolution', '160x120', '--out', str(bag)]) == 0
    out = tmp_path / 'bt.json'
    code = main(['bench', 'tracker', '--bag', str(bag), '--cameras', '2', '--frames', '2', '--set', 'workers=0',
                 '--json', str(out)])
    assert code == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    # The bag's rig (its first two cameras) and image size, not the rendered defaults' 640x480.
    assert result['bag'] == str(bag) and result['rig'] == str(bag) and result['scene'] is None
    assert result['cameras'] == 2 and result['resolution'] == '160x120' and result['frames'] == 2
    assert sorted(n for g in result['camera_groups'] for n in g) == ['cam0', 'cam1']
    assert math.isfinite(result['mpjpe_mm'])
    with pytest.raises(SystemExit, match='too short'):
        main(['bench', 'tracker', '--bag', str(bag), '--cameras', '1', '--frames', '9'])
    with pytest.raises(SystemExit, match='--cameras must be 1..7'):
        main(['bench', 'tracker', '--bag', str(bag), '--cameras', '8', '--frames', '2'])


def test_bench_tracker_blocks_give_each_tracker_every_set_in_turns():
    from constrained_mocap_ros.bench.tracker import _schedule

    # Sets 1..5, two trackers, blocks of 2: each tracker tracks every set once and in order, the
    # trackers' order alternates, and each block's last set is marked (where its update is waited for).
    order = list(_schedule(6, 2, 2))
    assert order == [(1, 0, False), (2, 0, True), (1, 1, False), (2, 1, True),
                     (3, 1, False), (4, 1, True), (3, 0, False), (4, 0, True),
                     (5, 0, True), (5, 1, True)]
    assert list(_schedule(3, 2, 1)) == [(1, 0, True), (1, 1, True), (2, 0, True), (2, 1, True)]


def test_bench_tracker_compares_in_blocks(tmp_path):
    import pytest

    out = tmp_path / 'bt.json'
    code = main(['bench', 'tracker', '--cameras', '2', '--resolution', '160x120', '--frames', '4', '--blocks', '2',
                 '--compare', 'background_densities=false', '--json', str(out)])
    assert code == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    assert result['blocks'] == 2 and result['frames'] == 4 and result['compare']['frames'] == 4
    # The background update changes when the work is done, not the poses.
    assert result['mpjpe_mm'] == result['compare']['mpjpe_mm']
    with pytest.raises(SystemExit, match='--blocks'):
        main(['bench', 'tracker', '--cameras', '1', '--resolution', '160x120', '--frames', '2', '--blocks', '2',
              '--keypoints', 'simulated'])
