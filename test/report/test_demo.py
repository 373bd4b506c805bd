"""The demo pipeline on a tiny bag: the report and the result bags exist and agree."""
from __future__ import annotations

import argparse
import html.parser
import json
from pathlib import Path

import pytest

from constrained_mocap_ros.report.demo import DemoScene, run_demo
from constrained_mocap_ros.synth.scene import synthesize
from constrained_mocap_ros.tools.eval import evaluate


class _Cells(html.parser.HTMLParser):
    """Collects ``data-key`` rows of the metrics tables with their cells' ``data-value``s."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[tuple[str, list[str | None]]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == 'tr' and 'data-key' in a:
            self.rows.append((a['data-key'], []))
        elif tag == 'td' and self.rows and self.rows[-1][0]:
            self.rows[-1][1].append(a.get('data-value'))


def _lookup(metrics: dict, key: str):
    value = metrics
    for part in key.split('.'):
        value = value[part]
    return value


@pytest.fixture(scope='module')
def tiny_demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp('demo')
    bag = root / 'cyclist_tiny'
    synthesize(scene='cyclist', rig='lab4', frames=4, resolution=(160, 120), out=bag, seed=3, compressed=True)
    scene = DemoScene('cyclist', 'tiny cyclist', bag, ('cam0',), closeups=True, circle_fit=True)
    report = run_demo(root / 'out', (scene,), progress=lambda _line: None)
    return report, bag


def test_report_and_result_bags_exist(tiny_demo: tuple[Path, Path]) -> None:
    report, _ = tiny_demo
    out = report.parent
    assert report.name == 'report.html'
    for tag in ('with_constraints', 'without_constraints'):
        bag = out / 'cyclist' / tag
        assert (bag / 'metadata.yaml').exists()
    for name in ('feet_trajectories.png', 'constraint_distance.png', 'overlay_cam0.png', 'closeup_gear.png'):
        assert (out / 'cyclist' / name).stat().st_size > 1000, name
        assert f'cyclist/{name}' in report.read_text(encoding='utf-8')


def test_report_metrics_equal_metrics_recomputed_from_the_result_bags(tiny_demo: tuple[Path, Path]) -> None:
    report, truth = tiny_demo
    out = report.parent
    recomputed = evaluate(argparse.Namespace(
        result=str(out / 'cyclist' / 'with_constraints'), truth=str(truth), out=None,
        compare=str(out / 'cyclist' / 'without_constraints'), model=None))
    parser = _Cells()
    parser.feed(report.read_text(encoding='utf-8'))
    keys = [k for k, _ in parser.rows]
    assert 'mpjpe_mm' in keys and 'frames_lost' in keys
    assert any(k.startswith('constraint_distance_mm.') for k in keys)
    for key, cells in parser.rows:
        label, with_value, without_value = cells
        assert label is None
        assert float(with_value) == pytest.approx(float(_lookup(recomputed, key)), rel=1e-12, abs=1e-12), key
        assert float(without_value) == pytest.approx(float(_lookup(recomputed['compare'], key)), rel=1e-12,
                                                     abs=1e-12), key
    stored = json.loads((out / 'report.json').read_text(encoding='utf-8'))['scenes']['cyclist']['metrics']
    assert stored['mpjpe_mm'] == pytest.approx(recomputed['mpjpe_mm'], rel=1e-12)
    # Every frame of the bag was tracked and recorded in both runs (replay loses no frame set).
    assert recomputed['frames'] == 4 and recomputed['compare']['frames'] == 4
