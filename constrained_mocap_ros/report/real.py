"""The real-footage report: what a user without ground truth looks at after tracking.

The posed model over every camera at several frames (left blue, right red:
:mod:`constrained_mocap_ros.report.preview`), the tracked segment trajectories and joint angles,
the per-frame confidence with the lost frames shaded, and one HTML page with the numbers (frames,
frames lost, confidence range, speed, settings, initialisation) and the commands that made it.
``constrained-mocap demo --real`` (:mod:`constrained_mocap_ros.tools.demo_real`) writes it.
"""
from __future__ import annotations

import html
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from constrained_mocap_ros import __version__
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.eval.plots import _plt

from .html import _CSS

__all__ = ['OVERLAY_FRAMES', 'OVERLAY_TILE_HEIGHT', 'RealReportError', 'fast_frame_overlays', 'real_figures',
           'write_real_report']

#: Overlay figures: this many frames spread over the tracked sequence.
OVERLAY_FRAMES = 5
#: Height (px) the overlay tiles are drawn at (the tracked images are smaller).
OVERLAY_TILE_HEIGHT = 480
#: Segments whose trajectories the report plots (their frame origins).
TRAJECTORY_SEGMENTS = ('head', 'hand_l', 'hand_r', 'foot_l', 'foot_r', 'pelvis')
#: Joint angles the report plots.
ANGLE_JOINTS = ('shoulder_l_flex', 'shoulder_r_flex', 'shoulder_r_abd', 'elbow_r', 'hip_l_flex', 'hip_r_flex',
                'knee_l', 'knee_r')



class RealReportError(MocapError):
    """The real-footage report cannot be drawn (the message names the bag)."""


def _plot_confidence(path: Path, times: np.ndarray, conf: np.ndarray, lost: np.ndarray, threshold: float) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3))
    ax.plot(times, conf, 'k.-', lw=1, label='confidence')
    ax.axhline(threshold, color='r', ls='--', lw=1, label=f'confidence_threshold {threshold:g}')
    for t in times[lost]:
        ax.axvspan(t - 0.5 / 60, t + 0.5 / 60, color='r', alpha=0.15, lw=0)
    ax.set_xlabel('video time (s)')
    ax.set_ylabel('confidence')
    ax.set_ylim(0, 1)
    ax.set_title(f'Per-frame confidence ({int(lost.sum())} of {len(conf)} frames lost, shaded)')
    ax.legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_trajectories(path: Path, times: np.ndarray, positions: Mapping[str, np.ndarray]) -> None:
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for axis, ax in enumerate(axes):
        for name, xyz in positions.items():
            ax.plot(times, xyz[:, axis], lw=1.2, label=name)
        ax.set_ylabel(f'{"xyz"[axis]} (m)')
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=len(positions), fontsize=8, loc='upper center', bbox_to_anchor=(0.5, 1.35))
    axes[-1].set_xlabel('video time (s)')
    fig.suptitle('Tracked segment positions (world frame of the calibration)', y=0.99)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_angles(path: Path, times: np.ndarray, angles: Mapping[str, np.ndarray]) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for name, values in angles.items():
        ax.plot(times, np.degrees(values), lw=1.2, label=name)
    ax.set_xlabel('video time (s)')
    ax.set_ylabel('joint angle (deg)')
    ax.grid(alpha=0.3)
    ax.legend(ncol=4, fontsize=7)
    ax.set_title('Tracked joint angles')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def real_figures(bag: Path, result: Path, model: Any, rig: Any, threshold: float, out: Path, *,
                 slop_ns: int) -> dict[str, Any]:
    """Overlays, trajectories, joint angles and confidence of a result bag, as PNGs in ``out``.

    Args:
        bag: the tracked input bag (its images are drawn on).
        result: the result bag of ``track``.
        model: the tracked model.
        rig: the bag's rig.
        threshold: the run's ``confidence_threshold`` (drawn on the confidence plot).
        out: folder of the PNGs.
        slop_ns: frame-set grouping of the run (ns).

    Returns:
        ``{'figures': file names by kind, 'numbers': frames, frames lost, confidence range}``.

    Raises:
        RealReportError: the result bag holds no pose.
    """
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.eval.poses import read_diagnostics
    from constrained_mocap_ros.bag.topics import DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, TF_TOPIC

    from .preview import pose_preview, write_png

    poses = read_pose_track(result, model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
    diags = read_diagnostics(result, DIAGNOSTICS_TOPIC)
    stamps = sorted(poses)
    if not stamps:
        msg = f'report: {result} holds no tracked pose'
        raise RealReportError(msg)
    t0 = stamps[0]
    times = np.array([(s - t0) * 1e-9 for s in stamps])
    conf = np.array([float(diags.get(s, {}).get('confidence', np.nan)) for s in stamps])
    lost = np.array([bool(diags.get(s, {}).get('lost', False)) for s in stamps])
    figures: dict[str, Any] = {'overlays': []}
    _plot_confidence(out / 'confidence.png', times, conf, lost, threshold)
    figures['confidence'] = 'confidence.png'
    names = list(model.tree.segment_names)
    frames = {s: model.tree.segment_frames(poses[s]) for s in stamps}
    positions = {n: np.array([frames[s][names.index(n)][:3, 3] for s in stamps])
                 for n in TRAJECTORY_SEGMENTS if n in names}
    _plot_trajectories(out / 'trajectories.png', times, positions)
    figures['trajectories'] = 'trajectories.png'
    joints = list(model.joint_names)
    angles = {j: np.array([poses[s].theta[joints.index(j)] for s in stamps]) for j in ANGLE_JOINTS if j in joints}
    if angles:
        _plot_angles(out / 'joint_angles.png', times, angles)
        figures['angles'] = 'joint_angles.png'
    picks = sorted({stamps[round(k * (len(stamps) - 1) / max(OVERLAY_FRAMES - 1, 1))] for k in range(OVERLAY_FRAMES)})
    wanted = set(picks)
    with BagReader(bag) as reader:
        for index, fs in enumerate(reader.iter_frame_sets(rig.names, complete_only=False, slop_ns=slop_ns)):
            if fs.stamp_ns not in wanted:
                continue
            images = dict(fs.messages)
            d = diags.get(fs.stamp_ns, {})
            title = (f'frame {index}  t={(fs.stamp_ns - t0) * 1e-9:.2f} s  confidence {d.get("confidence", float("nan")):.2f}'
                     f'{"  LOST" if d.get("lost") else ""}')
            name = f'overlay_{index:04d}.png'
            write_png(out / name, pose_preview(images, rig, model, poses[fs.stamp_ns], title=title, grid_px=None,
                                               tile_height=OVERLAY_TILE_HEIGHT))
            figures['overlays'].append(name)
    numbers = {
        'frames': len(stamps),
        'frames_lost': int(lost.sum()),
        'lost_frames': [int(i) for i in np.flatnonzero(lost)],
        'confidence_min': float(np.nanmin(conf)),
        'confidence_mean': float(np.nanmean(conf)),
        'confidence_max': float(np.nanmax(conf)),
        'confidence': [round(float(c), 4) for c in conf],
    }
    return {'figures': figures, 'numbers': numbers}


def fast_frame_overlays(bag: Path, result: Path, track: Any, model: Any, rig: Any, out: Path, *, count: int = 3,
                        slop_ns: int = 0) -> list[dict[str, Any]]:
    """Overlays of the ``count`` frames where a tracked joint centre moves fastest.

    Frames are picked by the largest joint speed of the result's joint centres
    (:func:`~constrained_mocap_ros.eval.keypoint_agreement.fast_frames`, at least 5 frames apart); each
    PNG shows the posed model over every camera of ``rig`` (left blue, right red) with the
    keypoint triangulation projected as green crosses.

    Args:
        bag: the tracked input bag (images).
        result: the result bag (poses).
        track: the :class:`~constrained_mocap_ros.eval.keypoint_agreement.KeypointTrack` of the result.
        model: the model.
        rig: the bag's rig.
        out: folder of the PNGs (``fast_<frame>.png``).
        count: frames drawn.
        slop_ns: frame-set grouping of the run (ns).

    Returns:
        Per frame: ``{'frame', 'speed_m_s', 'joint', 'file'}``.
    """
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.bag.topics import JOINT_STATES_TOPIC, TF_TOPIC
    from constrained_mocap_ros.eval.keypoint_agreement import fast_frames

    from .preview import Mark, pose_preview, write_png

    times = (track.stamps - track.stamps[0]) * 1e-9
    picks = fast_frames(track.model_points, times, count)
    if not picks:
        return []
    poses = read_pose_track(result, model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
    drawn = []
    wanted = {int(track.stamps[i]): i for i in picks}
    with BagReader(bag) as reader:
        for index, fs in enumerate(reader.iter_frame_sets(rig.names, complete_only=False, slop_ns=slop_ns)):
            i = wanted.get(fs.stamp_ns)
            if i is None or fs.stamp_ns not in poses:
                continue
            lo, hi = max(i - 1, 0), min(i + 1, len(times) - 1)
            speed = np.linalg.norm(track.model_points[hi] - track.model_points[lo], axis=1) / max(times[hi] - times[lo], 1e-9)
            j = int(np.nanargmax(speed))
            marks = {}
            ref = track.reference[i]
            ok = np.isfinite(ref).all(axis=1)
            for cam in rig:
                px = cam.project(ref[ok]) if ok.any() else np.zeros((0, 2))
                marks[cam.name] = [Mark((float(u), float(v)), '', 'projection') for u, v in px if np.isfinite([u, v]).all()]
            title = (f'frame {index}  t={times[i]:.2f} s  fastest: {track.names[j]} {speed[j]:.2f} m/s  '
                     '(green: keypoint triangulation)')
            name = f'fast_{index:04d}.png'
            write_png(Path(out) / name, pose_preview(dict(fs.messages), rig, model, poses[fs.stamp_ns], title=title,
                                                     marks=marks, grid_px=None, tile_height=OVERLAY_TILE_HEIGHT))
            drawn.append({'frame': index, 'speed_m_s': round(float(speed[j]), 3), 'joint': track.names[j], 'file': name})
    return sorted(drawn, key=lambda d: -d['speed_m_s'])


def _agreement_section(numbers: Mapping[str, Any] | None) -> list[str]:
    """HTML of the keypoint agreement (``eval --keypoints``): per-joint table, held-out cameras, fast frames."""
    if not numbers:
        return []
    if 'error' in numbers:
        return ['<h2>Agreement with the keypoints (no ground truth)</h2>',
                f'<p>Not computed: {html.escape(str(numbers["error"]))}</p>']
    a = numbers['agreement']
    within_mm = a['within_m'] * 1e3
    out = [
        '<h2>Agreement with the keypoints (no ground truth)</h2>',
        f'<p>BlazePose-33 on the full-size videos (<code>{html.escape(str(numbers["keypoints"]))}</code>), '
        f'triangulated over cameras {html.escape(", ".join(numbers["cameras"]))} with outlier views rejected; '
        f'the model\'s joint centres at the tracked pose against those points. Tracked with '
        f'{html.escape(", ".join(numbers.get("tracked_cameras", numbers["cameras"])))}. Overall mean '
        f'<b>{a["mean_mm"]:.1f} mm</b> (target 40 mm), worst joint within {within_mm:g} mm in '
        f'<b>{100 * a["worst_within"]:.1f} %</b> of frames (target 95 %); {numbers["mirrored_frames"]} frames whose '
        'triangulated labels fit the model better left/right mirrored.</p>',
        '<table><tr><th>joint</th><th>frames</th><th>mean (mm)</th><th>median</th><th>p95</th><th>max</th>'
        f'<th>within {within_mm:g} mm</th></tr>',
        *[f'<tr><td>{html.escape(n)}</td><td>{j["frames"]}</td><td>{j["mean_mm"]:.1f}</td><td>{j["median_mm"]:.1f}</td>'
          f'<td>{j["p95_mm"]:.1f}</td><td>{j["max_mm"]:.1f}</td><td>{100 * j["within"]:.1f} %</td></tr>'
          for n, j in a['joints'].items()],
        '</table>',
    ]
    for cam, h in numbers.get('holdout', {}).items():
        size = numbers.get('image_sizes', {}).get(cam, ['?', '?'])
        out += [f'<h3>Held-out camera {html.escape(cam)} ({size[0]}x{size[1]} px)</h3>',
                f'<p>Model tracked without it, projected into it, against its detections: median '
                f'<b>{h["median_px"]:.1f} px</b>, p95 {h["p95_px"]:.1f} px; {h["mirrored_frames"]} frames fit better mirrored.</p>',
                '<table><tr><th>joint</th><th>frames</th><th>median (px)</th><th>p95 (px)</th></tr>',
                *[f'<tr><td>{html.escape(n)}</td><td>{j["frames"]}</td><td>{j["median_px"]:.1f}</td><td>{j["p95_px"]:.1f}</td></tr>'
                  for n, j in h['joints'].items()],
                '</table>']
    fast = numbers.get('fast_frames') or []
    if fast:
        out.append('<h3>Frames where a limb moves fastest (green crosses: keypoint triangulation)</h3>')
        out += [f'<p>frame {d["frame"]}: {html.escape(d["joint"])} {d["speed_m_s"]:.2f} m/s</p>'
                f'<img src="{html.escape(d["file"])}" alt="fast frame">' for d in fast]
    return out


def write_real_report(out: Path, summary: dict[str, Any]) -> Path:
    """Write ``out/report.html`` from the demo's summary (numbers, figures, commands); its path."""
    n = summary['numbers']
    rows = [
        ('frames tracked', n['frames']),
        ('frames lost', n['frames_lost']),
        ('confidence min / mean / max', f'{n["confidence_min"]:.3f} / {n["confidence_mean"]:.3f} / {n["confidence_max"]:.3f}'),
        ('tracking speed (frames/s)', f'{summary["track_fps"]:.2f}'),
        ('ingest speed (frame sets/s)', f'{summary["ingest_fps"]:.2f}'),
        ('tracker settings', ', '.join(f'{k}={v}' for k, v in summary['settings'].items()) or 'defaults'),
        ('initialisation', summary['init_text']),
        ('whole demo wall time (s)', f'{summary["wall_s"]:.1f}'),
    ]
    figs = summary['figures']
    body = [
        '<!doctype html><html><head><meta charset="utf-8">',
        f'<title>constrained_mocap_ros: real footage</title><style>{_CSS}</style></head><body>',
        '<h1>Real footage: Pose2Sim single-person demo recording</h1>',
        '<p>Four synchronised 60 fps phone videos (1088x1920 / 1080x1920 portrait) of one person walking, '
        'with a Qualisys calibration, from the BSD-3-Clause PyPI wheel <code>pose2sim==0.10.49</code>. '
        'Calibration imported (<code>calib import --format qca</code>, the 1080 px wide videos taken as '
        'cropped from the calibrated 1088), videos ingested by video time (<code>ingest</code>), the '
        'model initialised by hand (<code>pose init</code>) and tracked offline (<code>track</code>). There '
        'is no ground truth: judge the overlays.</p>',
        f'<p class="note">constrained_mocap_ros {html.escape(__version__)}; input bag '
        f'<code>{html.escape(str(summary["bag"]))}</code>; result bag <code>{html.escape(str(summary["result"]))}</code>.</p>',
        '<table>' + ''.join(f'<tr><td>{html.escape(k)}</td><td>{html.escape(str(v))}</td></tr>' for k, v in rows)
        + '</table>',
        '<h2>Initial pose over every camera (left limbs blue, right red)</h2>',
        f'<img src="{figs["initial"]}" alt="initial pose">',
        '<h2>Per-frame confidence</h2>', f'<img src="{figs["confidence"]}" alt="confidence">',
        '<h2>Tracked model over every camera</h2>',
        *[f'<img src="{html.escape(name)}" alt="overlay">' for name in figs['overlays']],
        '<h2>Tracked joint trajectories</h2>', f'<img src="{figs["trajectories"]}" alt="trajectories">',
    ]
    if 'angles' in figs:
        body.append(f'<img src="{figs["angles"]}" alt="joint angles">')
    body += _agreement_section(summary.get('agreement'))
    body.append('<h2>Reproduce</h2><pre>' + html.escape('\n'.join(summary['commands'])) + '</pre>')
    body.append('</body></html>')
    path = out / 'report.html'
    path.write_text('\n'.join(body), encoding='utf-8')
    return path
