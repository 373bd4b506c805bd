"""The demo report: one self-contained HTML page (PNG figures beside it) plus ``report.json``.

Every number in the metrics table carries its full-precision value in a ``data-value``
attribute, and ``report.json`` holds the same metrics dictionaries, so scripts and tests can
check the report against metrics recomputed from the result bags.
"""
from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any, Sequence

from constrained_mocap_ros import __version__

__all__ = ['metric_rows', 'write_report']

_CSS = """
body { font-family: sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #bbb; padding: 4px 10px; text-align: right; }
th:first-child, td:first-child { text-align: left; }
img { max-width: 100%; border: 1px solid #ccc; margin: 4px 0; }
code, pre { background: #f4f4f4; padding: 1px 4px; }
.note { color: #555; font-size: 90%; }
"""


def metric_rows(metrics: dict, *, circle_fit: bool) -> list[tuple[str, str, Any, Any]]:
    """Rows of the metrics table: (key path, label, with constraints, without constraints).

    The key path names the entry of the ``eval`` metrics dictionary (``a.b`` for nested keys).
    """
    cmp = metrics.get('compare', {})
    rows = [
        ('mpjpe_mm', 'mean joint-position error (mm)'),
        ('p95_mm', '95th-percentile joint-position error (mm)'),
        ('joint_angle_error_deg', 'mean joint-angle error (deg)'),
    ]
    out = [(k, label, metrics.get(k), cmp.get(k)) for k, label in rows]
    for name in sorted(metrics.get('constraint_distance_mm', {})):
        out.append((f'constraint_distance_mm.{name}', f'constraint distance {name} (mm)',
                    metrics['constraint_distance_mm'][name], cmp.get('constraint_distance_mm', {}).get(name)))
    if circle_fit:
        out.append(('circle_fit_residual_mm.mean', 'foot trajectory circle-fit residual (mm)',
                    metrics.get('circle_fit_residual_mm', {}).get('mean'),
                    cmp.get('circle_fit_residual_mm', {}).get('mean')))
    out.append(('frames_lost', 'frames lost', metrics.get('frames_lost'), cmp.get('frames_lost')))
    out.append(('frames_missing', 'of these, frames with no result at all', metrics.get('frames_missing'),
                cmp.get('frames_missing')))
    out.append(('frames', 'frames evaluated', metrics.get('frames'), cmp.get('frames')))
    return out


def _cell(value: Any) -> str:
    if value is None:
        return '<td>–</td>'
    if isinstance(value, int):
        return f'<td data-value="{value}">{value}</td>'
    v = float(value)
    shown = 'nan' if math.isnan(v) else f'{v:.2f}'
    return f'<td data-value="{v!r}">{shown}</td>'


def _scene_section(result: Any, out_dir: Path) -> str:
    scene = result.scene
    rel = lambda p: html.escape(str(Path(p).resolve().relative_to(out_dir)))  # noqa: E731
    parts = [f'<h2>{html.escape(scene.title)}</h2>',
             f'<p>Input bag: <code>{html.escape(str(scene.bag))}</code> &middot; tracked in '
             f'{result.seconds:.1f} s (both runs, evaluation and figures).</p>',
             '<table><tr><th>metric</th><th>with constraints</th><th>without constraints</th></tr>']
    for key, label, with_v, without_v in metric_rows(result.metrics, circle_fit=scene.circle_fit):
        parts.append(f'<tr data-key="{html.escape(key)}"><td>{html.escape(label)}</td>'
                     f'{_cell(with_v)}{_cell(without_v)}</tr>')
    parts.append('</table>')
    folder = scene.key
    figs = result.figures
    if 'feet_trajectories.png' in figs.get('plots', []):
        parts.append('<h3>Feet trajectories (paper Fig. 10)</h3>'
                     f'<img src="{folder}/feet_trajectories.png" alt="feet trajectories">')
    if 'constraint_distance.png' in figs.get('plots', []):
        parts.append('<h3>Constraint distance over time, with and without constraints (paper Fig. 12)</h3>'
                     f'<img src="{folder}/constraint_distance.png" alt="constraint distance">')
    if figs.get('closeup'):
        parts.append('<h3>Gear close-ups: top with, bottom without constraints (paper Fig. 9)</h3>')
        parts += [f'<img src="{folder}/{html.escape(n)}" alt="close-up">' for n in figs['closeup']]
    if figs.get('overlay'):
        parts.append('<h3>Tracked model over the camera images (paper Figs. 7 and 11)</h3>')
        parts += [f'<img src="{folder}/{html.escape(n)}" alt="overlay">' for n in figs['overlay']]
    parts.append(f'<p>Result bags: <code>{rel(result.with_bag)}</code> (with constraints), '
                 f'<code>{rel(result.without_bag)}</code> (without).</p>')
    return '\n'.join(parts)


def write_report(out_dir: Path, results: Sequence[Any], *, wall_s: float) -> Path:
    """Write ``out_dir/report.html`` and ``out_dir/report.json``; return the HTML path.

    Args:
        out_dir: the demo folder; figures are referenced relative to it.
        results: :class:`constrained_mocap_ros.report.demo.SceneResult` per scene.
        wall_s: wall time of the whole demo (s).
    """
    out_dir = Path(out_dir).resolve()
    body = [
        '<!doctype html><html><head><meta charset="utf-8">',
        f'<title>constrained_mocap_ros tracking report</title><style>{_CSS}</style></head><body>',
        '<h1>Markerless motion capture with sports gear: tracking report</h1>',
        '<p>Each scene is a synthetic multi-camera rosbag with exact ground truth. It was replayed by '
        '<code>bag_player</code>, tracked by the <code>tracker</code> node (region-based correspondences '
        'from CIELab colour densities, point-to-Plücker-line pose estimation over all cameras at once, '
        'the gear held by soft point-point constraints) and recorded by <code>recorder</code>, each a '
        'separate ROS 2 process talking over DDS on loopback. Every scene ran twice: with the model\'s '
        'constraints and with them switched off (<code>use_constraints:=false</code>). The tracker starts '
        'from the first ground-truth pose, as the paper starts from a manual initialisation.</p>',
        f'<p class="note">constrained_mocap_ros {html.escape(__version__)}; whole demo {wall_s:.1f} s wall time.</p>',
    ]
    body += [_scene_section(r, out_dir) for r in results]
    body.append(
        '<h2>Viewing the result bags</h2>'
        '<p>Each result bag is a rosbag2 (mcap) with <code>/joint_states</code>, <code>/tf</code> '
        '(tf2_msgs/TFMessage, world to every segment: the tracker\'s default <code>tf_mode: segments</code>), '
        '<code>/mocap/root_pose</code>, <code>/mocap/constraint_residuals</code>, <code>/mocap/diagnostics</code> '
        '(one JSON per frame: confidence, lost, reasons), <code>/diagnostics</code>, and latched the URDF on '
        '<code>/robot_description</code> and the cameras on <code>/tf_static</code>; bag times are the header '
        'stamps. Foxglove opens the .mcap file directly (3D panel); RViz shows <code>/tf</code> with a TF '
        'display. Do not run robot_state_publisher on these bags: it would give every segment a second parent. '
        'For the body drawn from the URDF in RViz, track with <code>--set tf_mode=root</code> (<code>/tf</code> '
        'then holds world to pelvis only) and let robot_state_publisher add the other links:</p>'
        '<pre>constrained-mocap track BAG --out RESULT --set tf_mode=root\n'
        'constrained-mocap export-urdf cyclist --no-meshes -o cyclist.urdf\n'
        'ros2 run robot_state_publisher robot_state_publisher --ros-args -p robot_description:="$(cat cyclist.urdf)"\n'
        'ros2 bag play -i RESULT -i BAG</pre>')
    body.append('</body></html>')
    path = out_dir / 'report.html'
    path.write_text('\n'.join(body), encoding='utf-8')
    data = {
        'version': __version__,
        'wall_s': wall_s,
        'scenes': {r.scene.key: {'bag': str(r.scene.bag), 'with_constraints': str(r.with_bag),
                                 'without_constraints': str(r.without_bag), 'metrics': r.metrics,
                                 'figures': r.figures} for r in results},
    }
    (out_dir / 'report.json').write_text(json.dumps(data, indent=2, default=str), encoding='utf-8')
    return path
