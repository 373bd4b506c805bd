"""The real-footage demo (``constrained-mocap demo --real``, ``make demo-real``).

Pose2Sim's public single-person recording (BSD-3-Clause, in the PyPI wheel ``pose2sim==0.10.49``:
four synchronised 60 fps phone videos, a Qualisys calibration) through the user's path:

1. fetch: ``python -m pip download --no-deps pose2sim==0.10.49`` into the cache folder and unzip
   ``Pose2Sim/Demo_SinglePerson/`` (skipped with ``data_dir``, or when the cache has it);
2. import the calibration (:func:`constrained_mocap_ros.camera.formats.import_calibration`), fitted
   to the video sizes (two of the videos are 1080 px wide against the calibrated 1088: cropped);
3. ingest the videos (:func:`constrained_mocap_ros.video.ingest_videos`, JPEG, scaled);
4. initialise (:data:`INITIALISERS`; ``manual``: the pelvis clicked once per camera at frame 0 and
   the heading "facing cam01", :mod:`constrained_mocap_ros.pose_init`; ``auto``: BlazePose keypoints
   triangulated and fitted, whose rows then also enter every solve);
5. track offline (``constrained-mocap track``);
6. check against keypoints (no ground truth): BlazePose on the full-size videos
   (``keypoints detect --video``), the model's joint centres against the 4-view triangulation, and
   for each camera left out of the tracking (``cameras``) the model projected into it against its
   detections (``eval --keypoints``, :mod:`constrained_mocap_ros.eval.keypoint_agreement`), with
   overlays of the frames where a limb moves fastest;
7. write ``report.html`` (+ ``report.json``, :mod:`constrained_mocap_ros.report.real`): the posed
   model over every camera at several frames, the tracked joint trajectories and angles, the
   per-frame confidence, frames lost and speed, the keypoint agreement.

Nothing here has ground truth; what the report shows is what a user would look at.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from constrained_mocap_ros import __version__
from constrained_mocap_ros.errors import MocapError

__all__ = [
    'DEMO_REQUIREMENT',
    'INITIALISERS',
    'REAL_FOOTAGE_SETTINGS',
    'RealDemoError',
    'RealScene',
    'fetch_demo_data',
    'run_real_demo',
]

#: The wheel that carries the recording (pip requirement).
DEMO_REQUIREMENT = 'pose2sim==0.10.49'
#: Folder of the recording inside the wheel.
DEMO_FOLDER = 'Pose2Sim/Demo_SinglePerson'
#: Tracker settings the demo runs with on real footage (see the README, "Real footage").
REAL_FOOTAGE_SETTINGS: dict[str, Any] = {'confidence_threshold': 0.1, 'pyramid_levels': 2}
Progress = Callable[[str], None]


class RealDemoError(MocapError):
    """A step of the real demo failed (the message names the step and the file)."""


@dataclass(frozen=True)
class RealScene:
    """The recording and how the demo treats it.

    Attributes:
        videos: camera name -> video file, relative to the recording's folder.
        calibration: calibration file, relative to the recording's folder.
        calibration_format: its ``calib import`` format.
        size_rules: camera -> rule for a video size that is not a uniform scale of the calibrated
            one (:mod:`constrained_mocap_ros.camera.formats.sizes`).
        scale: ingest scale of the 1088x1920 (1080x1920) videos: 1/8 (136x240) tracked all 100
            frames with the real-footage settings, 1/4 lost 55 (see the README).
        model: the model tracked.
        init_frame: frame set the initial pose is made for (tracking starts there: 0).
        landmark: the landmark clicked for the manual initialisation.
        clicks: camera -> ``(u, v)`` of the landmark at ``init_frame`` in full-size video pixels.
        facing: camera the athlete faces at ``init_frame``.
    """

    videos: Mapping[str, str] = field(default_factory=lambda: {f'cam0{i}': f'videos/cam0{i}.mp4' for i in range(1, 5)})
    calibration: str = 'calibration/Calib.qca.txt'
    calibration_format: str = 'qca'
    size_rules: Mapping[str, str] = field(default_factory=lambda: {'cam01': 'crop', 'cam02': 'crop'})
    scale: float = 0.125
    model: str = 'human'
    init_frame: int = 0
    landmark: str = 'pelvis'
    # Read off `pose preview` grids (hip-joint height, middle of the shorts) at frame 0.
    clicks: Mapping[str, tuple[float, float]] = field(default_factory=lambda: {
        'cam01': (409.5, 781.5), 'cam02': (565.5, 781.5), 'cam03': (681.5, 913.5), 'cam04': (401.5, 1001.5)})
    facing: str = 'cam01'


# ------------------------------------------------------------------------------------------------
# 1. data


def _download(requirement: str, dest: Path) -> None:
    """``python -m pip download --no-deps REQUIREMENT -d DEST`` (the package registry)."""
    cmd = [sys.executable, '-m', 'pip', 'download', '--no-deps', requirement, '-d', str(dest)]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        msg = f'fetch: {" ".join(cmd)} exited {done.returncode}: {done.stderr.strip()[-800:]}'
        raise RealDemoError(msg)


def fetch_demo_data(cache: Path, *, download: Callable[[str, Path], None] = _download,
                    progress: Progress = print) -> Path:
    """The recording's folder in ``cache``, downloaded and unzipped if it is not there yet.

    Args:
        cache: cache folder (the wheel and ``pose2sim/`` with the unzipped recording go there).
        download: fetches the wheel of a requirement into a folder (default: pip download).
        progress: one line per step.

    Returns:
        ``cache/pose2sim/Pose2Sim/Demo_SinglePerson``.

    Raises:
        RealDemoError: the download failed or the wheel has no recording.
    """
    cache = Path(cache)
    target = cache / 'pose2sim' / DEMO_FOLDER
    if target.is_dir():
        return target
    cache.mkdir(parents=True, exist_ok=True)
    name = DEMO_REQUIREMENT.replace('==', '-')
    wheels = sorted(cache.glob(f'{name}-*.whl'))
    if not wheels:
        progress(f'[demo-real] downloading {DEMO_REQUIREMENT} (its demo recording) into {cache}')
        download(DEMO_REQUIREMENT, cache)
        wheels = sorted(cache.glob(f'{name}-*.whl'))
    if not wheels:
        msg = f'fetch: no {name}-*.whl in {cache} after the download'
        raise RealDemoError(msg)
    with zipfile.ZipFile(wheels[-1]) as wheel:
        members = [m for m in wheel.namelist() if m.startswith(DEMO_FOLDER + '/')]
        if not members:
            msg = f'fetch: {wheels[-1]} has no {DEMO_FOLDER}/'
            raise RealDemoError(msg)
        progress(f'[demo-real] unzipping {len(members)} files of {DEMO_FOLDER} from {wheels[-1].name}')
        wheel.extractall(cache / 'pose2sim', members)
    return target


def _check_data(data: Path, scene: RealScene) -> None:
    missing = [p for p in [scene.calibration, *scene.videos.values()] if not (data / p).is_file()]
    if missing:
        msg = f'data folder {data}: missing {missing} (expected Pose2Sim\'s Demo_SinglePerson layout)'
        raise RealDemoError(msg)


# ------------------------------------------------------------------------------------------------
# 4. initialisation


def _manual_init(model: Any, rig: Any, bag: Path, scene: RealScene, out: Path, scale: float,
                 **_: Any) -> dict[str, Any]:
    """Manual initialisation from the scene's clicks (full-size pixels scaled to the bag's)."""
    from constrained_mocap_ros.pose_init import manual_initial_pose
    from constrained_mocap_ros.region import write_initial_pose

    # Pixel centres scale as u' + 0.5 = s (u + 0.5), as Camera.resized does.
    pixels = {c: ((u + 0.5) * scale - 0.5, (v + 0.5) * scale - 0.5) for c, (u, v) in scene.clicks.items()}
    made = manual_initial_pose(model, {c.name: c for c in rig}, pixels, facing=scene.facing,
                               landmark=scene.landmark)
    path = out / 'initial_pose.yaml'
    write_initial_pose(path, model, made.pose)
    return {'method': 'manual', 'file': path, 'pose': made.pose, 'landmark': scene.landmark,
            'point_m': [float(x) for x in made.triangulated.point], 'facing': scene.facing,
            'reprojection_px': made.reprojection_px, 'pixels': pixels}


#: ``--init`` name -> initialiser ``(model, rig, bag, scene, out_dir, scale) -> dict`` with at least
#: ``file`` (initial-pose YAML) and ``pose``; automatic initialisation from keypoints plugs in here.
def _auto_init(model: Any, rig: Any, bag: Path, scene: RealScene, out: Path, scale: float, *,
               keypoints: str | None = None, keypoint_rig: Any = None) -> dict[str, Any]:
    """Automatic initialisation from keypoints of the bag's first frame set (BlazePose on the bag's
    images, or ``keypoints``: a JSON folder in ``keypoint_rig``'s pixels), triangulated over the
    cameras and fitted by the solver (:func:`~constrained_mocap_ros.keypoints.autoinit.initial_pose_for_bag`)."""
    from constrained_mocap_ros.camera import Rig
    from constrained_mocap_ros.keypoints.autoinit import initial_pose_for_bag
    from constrained_mocap_ros.keypoints.source import keypoint_cameras
    from constrained_mocap_ros.region import write_initial_pose
    from constrained_mocap_ros.sync import DEFAULT_SLOP_S

    spec = keypoints or AUTO_INIT_DETECTOR
    kp_rig = Rig(rig.name, tuple(keypoint_cameras(list(rig), keypoint_rig)), rig.world_frame)
    found = initial_pose_for_bag(str(bag), model, kp_rig, spec, slop_ns=round(DEFAULT_SLOP_S * 1e9))
    path = out / 'initial_pose.yaml'
    write_initial_pose(path, model, found.pose)
    return {'method': 'auto', 'pose': found.pose, 'file': path, 'text': f'keypoints {spec}: {found.describe()}'}


#: The detector of ``--init auto``; its keypoints also enter every solve (:data:`AUTO_SETTINGS`).
AUTO_INIT_DETECTOR = 'blazepose'
#: Tracker settings added by ``--init auto``: keypoint rows in the solve (README "Keypoints").
AUTO_SETTINGS: dict[str, Any] = {'keypoint_weight': 0.3}
INITIALISERS: dict[str, Callable[..., dict[str, Any]]] = {'manual': _manual_init, 'auto': _auto_init}


def run_real_demo(
    out_dir: Path, *, data_dir: Path | None = None, cache_dir: Path | None = None, frames: int | None = None,
    overrides: Sequence[str] = (), init: str = 'auto', scene: RealScene | None = None,
    progress: Progress = print, download: Callable[[str, Path], None] = _download,
    cameras: Sequence[str] = (), scale: float | None = None, keypoint_check: bool = True,
    keypoints_from: str = 'video', scale_subject: bool | None = None,
) -> Path:
    """Fetch, import, ingest, initialise, track and report; returns the path of ``report.html``.

    Args:
        out_dir: output folder (bag, result bag, figures, report).
        data_dir: the recording's folder (skips the fetch), e.g. an unzipped ``Demo_SinglePerson``.
        cache_dir: where the fetch keeps the wheel and the unzipped recording (default
            ``out_dir/cache``).
        frames: track at most this many frame sets (default: all 100).
        overrides: tracker ``KEY=VALUE`` items over :data:`REAL_FOOTAGE_SETTINGS`.
        init: a key of :data:`INITIALISERS`.
        scene: the recording's settings (default :class:`RealScene`).
        progress: one line per step.
        download: fetches a wheel (tests replace pip).
        cameras: track with these cameras only (default: all); the others are held out and the
            model is projected into them (step 6).
        scale: ingest scale (default the scene's).
        keypoint_check: run step 6 (BlazePose on the full-size videos and the agreement).
        keypoints_from: where ``--init auto`` and the keypoint rows take their keypoints from:
            ``video`` (the default: BlazePose on the full-size videos, step 6's detections, made
            before the initialisation) or ``bag`` (BlazePose on the ingested, scaled images).
        scale_subject: scale the model to the subject first (``model scale``: median
            triangulated bone lengths of the first 20 frame sets) and track the scaled model;
            None (default): with ``init='auto'`` (the keypoints are used anyway), not with
            ``manual`` (silhouettes only). Full-size keypoints and the scaled model measured best
            over the 100 frames (README "Checking a real-footage result against the keypoints").

    Raises:
        RealDemoError: a step failed (names it); MocapError from the steps' own checks.
    """
    from constrained_mocap_ros.camera.formats import import_calibration
    from constrained_mocap_ros.model.loader import load_model
    from constrained_mocap_ros.report.preview import pose_preview, write_png
    from constrained_mocap_ros.pipeline.parameters import parse_overrides
    from constrained_mocap_ros.report.real import OVERLAY_TILE_HEIGHT, real_figures, write_real_report
    from constrained_mocap_ros.tools.track import DEFAULT_SLOP_MS, track_bag
    from constrained_mocap_ros.video import ingest_videos, open_frames

    start = time.monotonic()
    scene = scene or RealScene()
    if scale is not None:
        if not 0 < scale <= 1:
            raise RealDemoError(f'--scale {scale}: expected 0 < scale <= 1')
        scene = replace(scene, scale=float(scale))
    unknown = [c for c in cameras if c not in scene.videos]
    if unknown or len(set(cameras)) != len(cameras) or (cameras and len(cameras) < 2):
        msg = f'--cameras {list(cameras)}: expected 2 or more distinct cameras of {sorted(scene.videos)}'
        raise RealDemoError(msg)
    if keypoints_from not in ('bag', 'video'):
        raise RealDemoError(f'--keypoints-from {keypoints_from!r}: expected bag or video')
    if scale_subject is None:
        scale_subject = init == 'auto'
    if init not in INITIALISERS:
        msg = f'--init {init!r}: not available; initialisers: {sorted(INITIALISERS)}'
        raise RealDemoError(msg)
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    data = Path(data_dir).resolve() if data_dir is not None else fetch_demo_data(
        Path(cache_dir) if cache_dir is not None else out / 'cache', download=download, progress=progress)
    _check_data(data, scene)

    # 2. calibration fitted to the videos.
    videos = {cam: data / rel for cam, rel in scene.videos.items()}
    sizes, rates = {}, {}
    for cam, path in videos.items():
        with open_frames(path, where=f'camera {cam}') as reader:
            sizes[cam] = (reader.info.width, reader.info.height)
            rates[cam] = reader.info.fps
    rig = import_calibration(data / scene.calibration, scene.calibration_format, image_sizes=sizes,
                             size_rules={c: r for c, r in scene.size_rules.items() if c in sizes}, rate_hz=rates)
    rig_path = out / 'rig.yaml'
    rig_path.write_text(rig.to_yaml(), encoding='utf-8')
    progress(f'[demo-real] calibration {data / scene.calibration} -> {rig_path} ({len(rig)} cameras)')

    # 3. ingest.
    bag, result = out / 'bag', out / 'result'
    for old in (bag, result):
        if old.exists():
            shutil.rmtree(old)
    model = load_model(scene.model)
    progress(f'[demo-real] ingest {len(videos)} videos at scale {scene.scale:g} -> {bag}')
    ingested = ingest_videos(videos, rig, bag, model=model, scale=scene.scale, compressed=True, frames=frames)
    progress(f'[demo-real] ingested {ingested.frames} frame sets in {ingested.seconds:.1f} s '
             f'({ingested.frames_per_s:.2f} frame sets/s)')

    # Keypoints of the full-size videos (step 6's), first if the tracking uses them.
    bag_rig = ingested.rig
    kp_spec, kp_rig, kp_folder = AUTO_INIT_DETECTOR, None, None
    if keypoints_from == 'video':
        kp_folder = _detect_videos(videos, out, frames, progress)
        kp_spec, kp_rig = str(kp_folder), rig
    model_file = None
    if scale_subject:
        from constrained_mocap_ros.keypoints.scaling import write_scaled_model

        model_file = out / 'subject.yaml'
        scaled = write_scaled_model(scene.model, str(bag), str(model_file), keypoints=kp_spec, frames=20,
                                    keypoint_rig=kp_rig)
        model = load_model(model_file)
        progress(f'[demo-real] model scaled to the subject ({kp_spec}) -> {model_file}: '
                 + ', '.join(f'{b["bone"]} x{b["factor"]:.3f}' for b in scaled['bones']))

    # 4. initial pose (from the tracked cameras only).
    tracked_rig = bag_rig.subset(list(cameras)) if cameras else bag_rig
    made = INITIALISERS[init](model, tracked_rig, bag, scene, out, scene.scale, keypoints=kp_spec, keypoint_rig=kp_rig)
    init_images = _bag_frame(bag, scene.init_frame, bag_rig.names)
    errors = ', '.join(f'{c} {e:.1f} px' for c, e in made.get('reprojection_px', {}).items())
    init_text = made.get('text') or (
        f'{made["method"]}: {made.get("landmark", "")} point {np.round(made.get("point_m", []), 3).tolist()} m, '
        f'facing {made.get("facing", "")}; reprojection {errors}')
    write_png(out / 'initial_pose.png', pose_preview(init_images, bag_rig, model, made['pose'],
                                                     title=f'initial pose ({init}), frame {scene.init_frame}',
                                                     grid_px=None, tile_height=OVERLAY_TILE_HEIGHT))
    progress(f'[demo-real] initial pose ({init}) -> {made["file"]}: {init_text}')

    # 5. track.
    settings = {**REAL_FOOTAGE_SETTINGS, **(AUTO_SETTINGS if init == 'auto' else {}), **parse_overrides(list(overrides))}
    set_items = [f'{k}={json.dumps(v)}' for k, v in settings.items()]
    progress(f'[demo-real] track {bag} ({", ".join(set_items)})')
    t_track = time.monotonic()
    summary_track = track_bag(argparse.Namespace(
        bag=str(bag), out=str(result), model=str(model_file) if model_file else None, rig=None, config=None,
        no_constraints=False, initial_pose=str(made['file']), no_truth_init=True, save_initial_pose=None,
        max_frames=frames or 0, slop=DEFAULT_SLOP_MS, set=set_items, no_progress=False, keypoints=kp_spec,
        keypoint_rig=str(rig_path) if kp_rig is not None else None, cameras=','.join(cameras) if cameras else None))
    track_s = time.monotonic() - t_track
    progress(f'[demo-real] tracked {summary_track["frames"]} frames in {track_s:.1f} s, '
             f'{summary_track["frames_lost"]} lost')

    # 6. keypoint check.
    agreement = None
    if keypoint_check:
        agreement = _keypoint_check(videos, rig_path, bag, result, out, frames, progress, folder=kp_folder)
    # 7. report.
    drawn = real_figures(bag, result, model, bag_rig, float(settings['confidence_threshold']), out,
                         slop_ns=round(DEFAULT_SLOP_MS * 1e6))
    drawn['figures']['initial'] = 'initial_pose.png'
    commands = [
        f'constrained-mocap calib import {data / scene.calibration} --format {scene.calibration_format} '
        + ' '.join(f'--video {c}={p}' for c, p in videos.items()) + ' '
        + ' '.join(f'--size-rule {c}={r}' for c, r in scene.size_rules.items()) + ' --out rig.yaml',
        'constrained-mocap ingest ' + ' '.join(f'--video {c}={p}' for c, p in videos.items())
        + f' --rig rig.yaml --scale {scene.scale:g} --compressed --out bag',
    ]
    detect_cmd = ('constrained-mocap keypoints detect ' + ' '.join(f'--video {c}={p}' for c, p in videos.items())
                  + (f' --frames {frames}' if frames else '') + ' --out keypoints_video')
    kp_args = '--keypoints keypoints_video --keypoint-rig rig.yaml' if kp_folder else f'--keypoints {AUTO_INIT_DETECTOR}'
    if kp_folder:
        commands.append(detect_cmd)
    if model_file:
        commands.append(f'constrained-mocap model scale {scene.model} --from bag {kp_args} --out subject.yaml')
    track_opts = ((' --model subject.yaml' if model_file else '') + (f' --cameras {",".join(cameras)}' if cameras else '')
                  + ''.join(f' --set {item}' for item in set_items))
    if init == 'manual':
        commands += [
            'constrained-mocap pose init bag --landmark ' + scene.landmark + ' '
            + ' '.join(f'--point {c}={u:.1f},{v:.1f}' for c, (u, v) in made.get('pixels', {}).items())
            + f' --facing {scene.facing} --out initial_pose.yaml --preview initial_pose.png',
            'constrained-mocap track bag --initial-pose initial_pose.yaml --out result' + track_opts]
    else:
        commands.append(f'constrained-mocap track bag --init auto {kp_args} --out result' + track_opts)
    if keypoint_check:
        if not kp_folder:
            commands.append(detect_cmd)
        commands.append('constrained-mocap eval result --keypoints keypoints_video --bag bag --keypoint-rig rig.yaml '
                        '--out .')
    wall = time.monotonic() - start
    summary = {
        'version': __version__, 'data': str(data), 'bag': str(bag), 'result': str(result), 'rig': str(rig_path),
        'settings': settings, 'init': init, 'init_text': init_text,
        'reprojection_px': made.get('reprojection_px', {}), 'ingest_fps': ingested.frames_per_s,
        'ingest_s': ingested.seconds, 'track_s': track_s,
        'track_fps': summary_track['frames'] / track_s if track_s > 0 else 0.0,
        'wall_s': wall, 'numbers': drawn['numbers'], 'figures': drawn['figures'], 'commands': commands,
        'counters': summary_track['counters'], 'keypoints': summary_track.get('keypoints'),
        'tracked_cameras': summary_track.get('cameras'), 'scale': scene.scale, 'agreement': agreement,
    }
    report = write_real_report(out, summary)
    (out / 'report.json').write_text(json.dumps(summary, indent=2, default=str), encoding='utf-8')
    return report


def _detect_videos(videos: Mapping[str, Path], out: Path, frames: int | None, progress: Progress) -> Path:
    """BlazePose on the full-size videos (``keypoints detect --video``) into ``out/keypoints_video``."""
    from constrained_mocap_ros.tools.keypoints import run_detect

    folder = out / 'keypoints_video'
    if folder.exists():
        shutil.rmtree(folder)
    t0 = time.monotonic()
    run_detect(argparse.Namespace(video=[f'{c}={p}' for c, p in videos.items()], bag=None, camera=None, out=folder,
                                  model_dir=None, start=0, frames=frames, no_tracking=False, npz=None,
                                  overlay_dir=None, overlay_frames=''))
    progress(f'[demo-real] BlazePose on the full-size videos -> {folder} ({time.monotonic() - t0:.1f} s)')
    return folder


def _keypoint_check(videos: Mapping[str, Path], rig_path: Path, bag: Path, result: Path, out: Path,
                    frames: int | None, progress: Progress, *, folder: Path | None = None) -> dict[str, Any]:
    """Step 6: BlazePose on the full-size videos (unless ``folder`` has them), then ``eval --keypoints``."""
    from constrained_mocap_ros.tools.eval import run_keypoint_agreement

    folder = folder or _detect_videos(videos, out, frames, progress)
    try:
        numbers = run_keypoint_agreement(argparse.Namespace(
            result=str(result), bag=str(bag), keypoints=str(folder), keypoint_rig=str(rig_path), holdout=None,
            within=100.0, fast_frames=3, slop=None, model=None, out=str(out), max_frames=frames or 0))
    except MocapError as err:  # e.g. nobody detected: the tracking result and its report still stand
        progress(f'[demo-real] keypoint check not possible: {err}')
        return {'error': str(err)}
    a = numbers['agreement']
    progress(f'[demo-real] keypoint agreement: mean {a["mean_mm"]:.1f} mm, worst joint within '
             f'{a["within_m"] * 1e3:g} mm in {100 * a["worst_within"]:.0f} % of frames'
             + ''.join(f'; held out {c}: median {h["median_px"]:.1f} px, p95 {h["p95_px"]:.1f} px'
                       for c, h in numbers.get('holdout', {}).items()))
    return numbers


def _bag_frame(bag: Path, index: int, cameras: list[str]) -> dict[str, Any]:
    """Camera -> RGB image of frame set ``index`` of ``bag``."""
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.report.preview import frame_set_at
    from constrained_mocap_ros.tools.track import DEFAULT_SLOP_MS

    with BagReader(bag) as reader:
        return frame_set_at(reader, index, cameras, slop_ns=round(DEFAULT_SLOP_MS * 1e6))[1]
