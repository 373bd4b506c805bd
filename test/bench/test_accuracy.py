"""`constrained-mocap bench accuracy`: the per-case numbers a user compares resolutions by."""
from __future__ import annotations

import json
import math

import pytest

from constrained_mocap_ros.bench.accuracy import frame_ranges
from constrained_mocap_ros.cli import main


def test_lost_frames_are_reported_as_ranges():
    assert frame_ranges([]) == []
    assert frame_ranges([1, 2, 3, 7, 9, 10]) == [(1, 3), (7, 7), (9, 10)]


def test_bench_accuracy_reports_every_case(tmp_path, capsys):
    out = tmp_path / 'acc.json'
    code = main(['bench', 'accuracy', '--scene', 'cyclist', '--resolution', '160x120', '--frames', '3',
                 '--seeds', '1', '2', '--jpeg-quality', '80', '--set', 'workers=0', '--json', str(out)])
    assert code == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    assert result['rig'] == 'lab4' and result['overrides'] == {'workers': 0}
    assert [(c['resolution'], c['seed'], c['jpeg_quality']) for c in result['cases']] == [('160x120', 1, 80), ('160x120', 2, 80)]
    for case in result['cases']:
        assert case['frames'] == 3 and len(case['mpjpe_per_frame_mm']) == 3
        assert math.isfinite(case['mpjpe_mm']) and case['p95_mm'] >= 0
        assert math.isfinite(case['joint_angle_rmse_deg']) and case['time_per_frame_ms'] > 0
        # The cyclist's gear: feet on the pedals, hands on the bar; the truth holds them.
        assert set(case['gear_distance_mm']) == set(case['gear_distance_truth_mm']) == set(case['gear_distance_lost_mm'])
        assert all(v < 1.0 for v in case['gear_distance_truth_mm'].values())
        assert case['frames_lost'] == sum(b - a + 1 for a, b in case['lost_ranges'])
    assert '160x120' in capsys.readouterr().out


def test_bench_accuracy_rejects_bad_options():
    with pytest.raises(SystemExit, match='--jpeg-quality'):
        main(['bench', 'accuracy', '--frames', '3', '--jpeg-quality', '0'])
    with pytest.raises(SystemExit, match='--frames'):
        main(['bench', 'accuracy', '--frames', '1'])


def test_kept_takes_are_tracked_again_without_rendering(tmp_path, monkeypatch):
    import constrained_mocap_ros.bench.accuracy as accuracy

    keep = tmp_path / 'bags'
    args = ['bench', 'accuracy', '--scene', 'cyclist', '--resolution', '160x120', '--frames', '2', '--seeds', '3',
            '--jpeg-quality', '80', '--set', 'workers=0', '--keep-bags', str(keep)]
    assert main([*args, '--json', str(tmp_path / 'first.json')]) == 0
    first = json.loads((tmp_path / 'first.json').read_text(encoding='utf-8'))['cases'][0]
    bag = keep / 'cyclist_lab4_160x120_seed3_2f_jpeg80'
    assert first['bag'] == str(bag) and not first['bag_reused'] and (bag / 'metadata.yaml').is_file()
    assert [p.name for p in keep.iterdir()] == [bag.name]  # no partial render left beside it

    def no_render(*_args, **_kw):
        raise AssertionError('a kept take was rendered again')

    monkeypatch.setattr(accuracy, '_render', no_render)
    assert main([*args, '--json', str(tmp_path / 'again.json')]) == 0
    again = json.loads((tmp_path / 'again.json').read_text(encoding='utf-8'))['cases'][0]
    assert again['bag_reused'] and again['mpjpe_per_frame_mm'] == first['mpjpe_per_frame_mm']
    # Another case (here another JPEG quality) is its own take, rendered.
    with pytest.raises(AssertionError, match='rendered again'):
        main([*args, '--jpeg-quality', '70'])  # the last --jpeg-quality holds


def test_frame_drops_track_the_sets_at_the_given_gaps():
    import argparse

    from constrained_mocap_ros.bench._frame_drops import frame_gaps, frames_for, gaps_arg, tracked_indices

    assert tracked_indices(12, (2, 3)) == [0, 2, 5, 7, 10]
    assert tracked_indices(7, (1,)) == list(range(7))
    assert frames_for(4, (2, 3)) == 11 and tracked_indices(11, (2, 3))[1:] == [2, 5, 7, 10]
    assert gaps_arg('10,13,17') == (10, 13, 17) and frame_gaps(4, None) == (4,) and frame_gaps(4, (2, 3)) == (2, 3)
    for bad in ('10,x', '3,0', ''):
        with pytest.raises(argparse.ArgumentTypeError, match='--gaps'):
            gaps_arg(bad)
    with pytest.raises(SystemExit, match='--stride'):
        frame_gaps(0, None)


def test_bench_accuracy_tracks_only_the_sets_at_the_gaps(tmp_path, capsys):
    keep = tmp_path / 'bags'
    args = ['bench', 'accuracy', '--scene', 'cyclist', '--resolution', '160x120', '--frames', '6', '--seeds', '1',
            '--set', 'workers=0', '--keep-bags', str(keep)]
    assert main([*args, '--gaps', '2,3', '--json', str(tmp_path / 'gaps.json')]) == 0
    result = json.loads((tmp_path / 'gaps.json').read_text(encoding='utf-8'))
    case = result['cases'][0]
    assert result['gaps'] == case['gaps'] == [2, 3]
    assert case['frames'] == 3 and len(case['mpjpe_per_frame_mm']) == 3  # sets 0, 2 and 5 of 6
    assert 'gaps of [2, 3]' in capsys.readouterr().out
    assert main([*args, '--stride', '4', '--json', str(tmp_path / 'stride.json')]) == 0
    case = json.loads((tmp_path / 'stride.json').read_text(encoding='utf-8'))['cases'][0]
    assert case['gaps'] == [4] and case['frames'] == 2  # sets 0 and 4
