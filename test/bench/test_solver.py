"""``constrained-mocap bench solver`` runs end to end and writes the JSON keys scripts read (no timing)."""
from __future__ import annotations

import json

from constrained_mocap_ros.cli import main


def test_bench_solver_writes_json(tmp_path, capsys) -> None:
    out = tmp_path / 'bench.json'
    status = main(['bench', 'solver', '--sizes', '300', '--models', 'snowboarder', '--dof-joints', '4',
                   '--dof-size', '300', '--poses', '1', '--repeat', '1', '--json', str(out)])
    assert status == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    assert result['speedup_vs_scipy'] > 0
    assert 0 <= result['soft_vs_explicit_mm'] < 5.0
    assert {r['model'] for r in result['speed']} == {'snowboarder'}
    # scipy and we minimise the same cost and find the same minimum.
    for row in result['speed'] + result['dof_sweep']:
        assert row['cost_relative_difference'] < 1e-4
    assert result['planar']['max_theta2_error_rad'] < 1e-6
    printed = capsys.readouterr().out
    assert 'speedup_vs_scipy' in printed and 'soft vs explicit' in printed


def test_bench_lists_benchmarks(capsys) -> None:
    assert main(['bench']) == 2
    printed = capsys.readouterr().out
    assert 'solver' in printed
