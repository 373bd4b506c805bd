"""The main job: replay bags through the live ROS 2 pipeline with and without constraints, report.

For every scene, :func:`run_demo`

1. replays the scene's bag through ``bag_player -> tracker -> recorder`` as separate ROS 2
   processes (``constrained-mocap run``), once with the model's soft constraints and once without;
2. evaluates both result bags against the bag's ground truth (``constrained-mocap eval``: metrics
   and the paper's Figs. 10 and 12);
3. draws the tracked model over camera images (Figs. 7 and 11) and, where the model has gear,
   close-ups of the gear with and without constraints (Fig. 9);

and then writes one HTML report (:mod:`constrained_mocap_ros.report.html`).

This module starts the nodes as subprocesses and never imports rclpy itself.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.paths import share_dir

__all__ = [
    'DemoError',
    'DemoScene',
    'SceneResult',
    'full_scenes',
    'run_demo',
    'run_pipeline',
    'sample_scenes',
]

#: Time limit of one pipeline run (s); a sample bag takes well under a minute.
PIPELINE_TIMEOUT_S = 1800.0
#: Frames drawn per overlay figure: first, middle and last tracked frame.
OVERLAY_FRAMES = 3
#: Frames of the generated sequences of ``--full`` (3 s at the rigs' 100 fps).
FULL_FRAMES = 300

Progress = Callable[[str], None]


class DemoError(MocapError):
    """The demo could not run a step (the message names the step and its log)."""


@dataclass(frozen=True)
class DemoScene:
    """One scene of the demo.

    Attributes:
        key: short name, used for folder names ('snowboard', 'cyclist').
        title: heading in the report.
        bag: the input bag (synthetic, with ground truth).
        overlay_cameras: cameras whose images get the posed-model overlays.
        closeups: draw gear close-ups with and without constraints (paper Fig. 9).
        circle_fit: the model's feet move on a circle (pedals): report the circle-fit residual.
    """

    key: str
    title: str
    bag: Path
    overlay_cameras: tuple[str, ...] = ('cam0',)
    closeups: bool = False
    circle_fit: bool = False


@dataclass
class SceneResult:
    """What the demo produced for one scene (paths relative to the report folder where noted)."""

    scene: DemoScene
    with_bag: Path
    without_bag: Path
    metrics: dict
    figures: dict[str, list[str]] = field(default_factory=dict)
    seconds: float = 0.0


def sample_scenes() -> tuple[DemoScene, ...]:
    """The committed 30-frame sample bags: seven-camera snowboarder first, then the cyclist."""
    bags = share_dir() / 'bags'
    return (
        DemoScene('snowboard', 'Snowboarder, seven outdoor cameras (outdoor7)',
                  bags / 'snowboard_outdoor7_sample', ('cam0', 'cam3')),
        DemoScene('cyclist', 'Cyclist on a fitness bike, four lab cameras (lab4)',
                  bags / 'cyclist_lab4_sample', ('cam0', 'cam1'), closeups=True, circle_fit=True),
    )


def full_scenes(out_dir: Path, *, frames: int = FULL_FRAMES, resolution: tuple[int, int] = (640, 480),
                progress: Progress = print) -> tuple[DemoScene, ...]:
    """Generate the longer VGA sequences (``--full``) into ``out_dir/bags`` and describe them."""
    from constrained_mocap_ros.synth.scene import synthesize

    bags = out_dir / 'bags'
    bags.mkdir(parents=True, exist_ok=True)
    samples = {s.key: s for s in sample_scenes()}
    out = []
    for key, scene, rig in (('snowboard', 'snowboard', 'outdoor7'), ('cyclist', 'cyclist', 'lab4')):
        path = bags / f'{scene}_{rig}_{frames}'
        if not path.exists():
            progress(f'[demo] generating {path} ({frames} frames, {resolution[0]}x{resolution[1]})')
            synthesize(scene=scene, rig=rig, frames=frames, resolution=resolution, out=path, seed=0,
                       compressed=True)
        s = samples[key]
        out.append(DemoScene(key, s.title, path, s.overlay_cameras, s.closeups, s.circle_fit))
    return tuple(out)


def run_pipeline(bag: Path, record: Path, *, constraints: bool, log_dir: Path,
                 env: dict[str, str] | None = None, timeout: float = PIPELINE_TIMEOUT_S) -> None:
    """Replay ``bag`` through player -> tracker -> recorder (separate processes) into ``record``.

    Raises:
        DemoError: the launcher failed; the message names the node logs to read.
    """
    bag = Path(bag).resolve()
    cmd = [sys.executable, '-m', 'constrained_mocap_ros', 'run', '--bag', str(bag), '--record', str(record),
           '--log-dir', str(log_dir), '--set', f'use_constraints:={"true" if constraints else "false"}',
           '--timeout', str(timeout)]
    log_dir.mkdir(parents=True, exist_ok=True)
    with open(log_dir / 'run.log', 'w', encoding='utf-8') as log:
        done = subprocess.run(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, check=False,
                              timeout=timeout + 60.0)
    if done.returncode != 0 or not Path(record).exists():
        msg = (f'pipeline on {bag} ({"with" if constraints else "without"} constraints) exited '
               f'{done.returncode}; see {log_dir}/run.log and the node logs beside it')
        raise DemoError(msg)


def evaluate_runs(with_bag: Path, without_bag: Path, truth: Path, out: Path) -> dict:
    """``constrained-mocap eval WITH --truth TRUTH --compare WITHOUT --out OUT``; the metrics dict."""
    from constrained_mocap_ros.eval.evaluation import evaluate

    return evaluate(argparse.Namespace(result=str(with_bag), truth=str(truth), out=str(out),
                                       compare=str(without_bag), model=None))


def _frames_for(truth: Path, stamps: list[int], cameras: tuple[str, ...]) -> dict[int, dict]:
    """Images of ``cameras`` at ``stamps`` from the input bag: stamp -> camera -> RGB."""
    from constrained_mocap_ros.bag import iter_frame_sets

    wanted = set(stamps)
    out: dict[int, dict] = {}
    for fs in iter_frame_sets(truth, list(cameras), complete_only=False):
        if fs.stamp_ns in wanted:
            out[fs.stamp_ns] = dict(fs.messages)
            if len(out) == len(wanted):
                break
    return out


def _label(image: np.ndarray, text: str) -> np.ndarray:
    """The image under a white caption strip (text on the picture is unreadable at QVGA)."""
    strip = np.full((16, image.shape[1], 3), 255, np.uint8)
    cv2.putText(strip, text, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([strip, image], axis=0)


def _save(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        msg = f'could not write {path}'
        raise DemoError(msg)


def scene_figures(scene: DemoScene, with_bag: Path, without_bag: Path, out: Path) -> dict[str, list[str]]:
    """Overlays (Figs. 7/11) and gear close-ups (Fig. 9) as PNGs in ``out``; names by figure kind."""
    from constrained_mocap_ros.bag import read_bag_description, read_bag_rig
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.model.loader import load_model_text
    from constrained_mocap_ros.report.overlay import gear_bbox, overlay_model, part_table
    from constrained_mocap_ros.bag.topics import JOINT_STATES_TOPIC, TF_TOPIC

    model_yaml, _ = read_bag_description(scene.bag)
    if not model_yaml:
        msg = f'{scene.bag}: no model on /mocap/model'
        raise DemoError(msg)
    model = load_model_text(model_yaml, source=f'{scene.bag}:/mocap/model')
    rig = read_bag_rig(scene.bag)
    if rig is None:
        msg = f'{scene.bag}: no rig on /mocap/rig'
        raise DemoError(msg)
    with_poses = read_pose_track(with_bag, model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
    without_poses = read_pose_track(without_bag, model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
    stamps = sorted(set(with_poses) & set(without_poses))
    if not stamps:
        msg = f'{with_bag} and {without_bag} share no tracked frame'
        raise DemoError(msg)
    picks = sorted({stamps[round(k * (len(stamps) - 1) / max(OVERLAY_FRAMES - 1, 1))] for k in range(OVERLAY_FRAMES)})
    images = _frames_for(scene.bag, picks, scene.overlay_cameras)
    table = part_table(model)
    t0 = stamps[0]
    figures: dict[str, list[str]] = {'overlay': [], 'closeup': []}
    for cam_name in scene.overlay_cameras:
        camera = rig.camera(cam_name)
        tiles = []
        for stamp in picks:
            img = images.get(stamp, {}).get(cam_name)
            if img is None:
                continue
            t = (stamp - t0) * 1e-9
            tiles.append(_label(overlay_model(img, camera, model, with_poses[stamp], table=table),
                                f'{cam_name} t={t:.2f}s with constraints'))
        if tiles:
            name = f'overlay_{cam_name}.png'
            _save(out / name, np.concatenate(tiles, axis=1))
            figures['overlay'].append(name)
    if scene.closeups:
        cam_name = scene.overlay_cameras[0]
        camera = rig.camera(cam_name)
        rows = []
        for label, poses in (('with constraints', with_poses), ('without constraints', without_poses)):
            tiles = []
            for stamp in picks:
                img = images.get(stamp, {}).get(cam_name)
                box = gear_bbox(camera, model, with_poses[stamp], margin_px=24)
                if img is None or box is None:
                    continue
                x0, y0, w, h = box
                crop = overlay_model(img, camera, model, poses[stamp], table=table)[y0:y0 + h, x0:x0 + w]
                crop = cv2.resize(crop, (240, max(1, round(240 * h / w))), interpolation=cv2.INTER_NEAREST)
                tiles.append(_label(crop, label))
            if tiles:
                height = min(t.shape[0] for t in tiles)
                rows.append(np.concatenate([t[:height] for t in tiles], axis=1))
        if rows:
            width = min(r.shape[1] for r in rows)
            _save(out / 'closeup_gear.png', np.concatenate([r[:, :width] for r in rows], axis=0))
            figures['closeup'].append('closeup_gear.png')
    for name in ('feet_trajectories.png', 'constraint_distance.png'):
        if (out / name).exists():
            figures.setdefault('plots', []).append(name)
    return figures


def run_demo(out_dir: Path, scenes: tuple[DemoScene, ...], *, progress: Progress = print,
             env: dict[str, str] | None = None) -> Path:
    """Run every scene through the pipeline with and without constraints and write the report.

    Args:
        out_dir: folder for result bags, logs, figures and ``report.html``.
        scenes: the scenes, in report order.
        progress: called with one line per step.
        env: environment of the node processes (default: this process's, with the DDS isolation
            settings added when missing).

    Returns:
        Path of ``report.html``.
    """
    from constrained_mocap_ros.report.html import write_report

    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ if env is None else env)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))
    start = time.monotonic()
    results = []
    for scene in scenes:
        t_scene = time.monotonic()
        folder = out_dir / scene.key
        bags = {}
        for constraints in (True, False):
            tag = 'with_constraints' if constraints else 'without_constraints'
            record = folder / tag
            if record.exists():
                shutil.rmtree(record)
            progress(f'[demo] {scene.key}: bag_player -> tracker ({tag.replace("_", " ")}) -> recorder')
            t = time.monotonic()
            run_pipeline(scene.bag, record, constraints=constraints, log_dir=folder / 'logs' / tag, env=env)
            progress(f'[demo] {scene.key}: recorded {record} in {time.monotonic() - t:.1f} s')
            bags[constraints] = record
        progress(f'[demo] {scene.key}: evaluating against the ground truth')
        metrics = evaluate_runs(bags[True], bags[False], scene.bag, folder)
        progress(f'[demo] {scene.key}: drawing overlays')
        figures = scene_figures(scene, bags[True], bags[False], folder)
        results.append(SceneResult(scene, bags[True], bags[False], metrics, figures, time.monotonic() - t_scene))
    wall = time.monotonic() - start
    return write_report(out_dir, results, wall_s=wall)
