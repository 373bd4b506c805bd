"""The tracker reading its cameras itself (parameter ``sources``): the offline ``track``'s numbers, no image topics."""
from __future__ import annotations

import ast
import re
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag import BagReader
from constrained_mocap_ros.msgconv import HEADER, message_stamp_ns
from constrained_mocap_ros.bag.poses import read_pose_track
from constrained_mocap_ros.pipeline import load_model_for_bag
from node_procs import stop_node, wait_for_receipts

FRAMES = 6
FAST = ['iterations:=2', 'min_iterations:=1', 'limb_search:=false']


def _node(name: str, *params: str) -> list[str]:
    args = [sys.executable, '-m', f'constrained_mocap_ros.nodes.{name}', '--ros-args']
    for p in params:
        args += ['-p', p]
    return args


def _png_folders(bag: Path, root: Path) -> tuple[list[str], object]:
    """The bag's images as one PNG folder per camera (lossless: the tracker sees the same pixels); and its model."""
    folders = []
    with BagReader(bag) as reader:
        names = list(reader.rig().names)
        for name in names:
            (root / name).mkdir()
            folders.append(str(root / name))
        for k, frame_set in enumerate(reader.iter_frame_sets()):
            for name, rgb in frame_set.messages.items():
                cv2.imwrite(str(root / name / f'{k:04d}.png'), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        model = load_model_for_bag(reader, None)
    return folders, model


def _sources(folders: list[str]) -> str:
    return f"sources:=[{', '.join(repr(f) for f in folders)}]"


def _recorder_and_tracker(out: Path, receive_log: Path, topics: str, tracker_log: Path, env: dict[str, str],
                          *tracker_params: str) -> tuple[subprocess.Popen, subprocess.Popen]:
    """A recorder of ``topics`` (with a receive log) and a tracker it waits for, its output in ``tracker_log``."""
    recorder = subprocess.Popen(_node('recorder', f'output:={out}', f'topics:={topics}', f'receive_log:={receive_log}'),
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    with tracker_log.open('w') as log:
        tracker = subprocess.Popen(_node('tracker', *tracker_params, 'wait_for_output_subscribers:=1'),
                                   env=env, stdout=log, stderr=subprocess.STDOUT, text=True)
    return recorder, tracker


def _tracked_to_the_end(tmp_path: Path, env: dict[str, str], *tracker_params: str,
                        topics: str = "['/joint_states', '/mocap/tf']", receipts: dict[str, int] | None = None,
                        ) -> tuple[Path, str]:
    """A recorder of ``topics`` and a tracker with ``tracker_params`` until ``receipts`` arrived
    (default: all FRAMES results), both stopped: ``(result bag, tracker log)``."""
    out, receive_log, tracker_log = tmp_path / 'live', tmp_path / 'recorder.receive_log', tmp_path / 'tracker.log'
    recorder, tracker = _recorder_and_tracker(out, receive_log, topics, tracker_log, env, *tracker_params)
    try:
        wait_for_receipts(receive_log, receipts or {'/joint_states': FRAMES}, timeout=240, procs=[tracker, recorder])
    finally:
        stop_node(tracker, timeout=30)
        time.sleep(0.5)
        stop_node(recorder, timeout=30)
    return out, tracker_log.read_text()


def _assert_poses_of_the_core(ours: dict, bag: Path, folders: list[str], core_stamps: list[int],
                              scale: float = 1.0) -> None:
    """The node's poses (stamp -> Pose) are, in stamp order, those of a core with the FAST settings
    given frame k of the folders at ``core_stamps[k]``; with ``scale``, each frame resized as
    ``ingest --scale`` does (INTER_AREA) and tracked with ``Camera.scaled`` cameras."""
    from constrained_mocap_ros.pipeline import resolve_tracking_inputs
    from constrained_mocap_ros.region import Tracker, TrackerConfig

    inputs = resolve_tracking_inputs(bag=str(bag))
    cameras = [c.scaled(scale) for c in inputs.cameras] if scale != 1.0 else list(inputs.cameras)
    config = TrackerConfig.from_mapping({**TrackerConfig().to_dict(), 'iterations': 2, 'min_iterations': 1,
                                         'limb_search': False})
    with Tracker(inputs.model, cameras, config, inputs.initial_pose) as core:
        for k, stamp in enumerate(sorted(ours)):
            images = {}
            for cam, folder in zip(cameras, folders):
                frame = cv2.imread(str(Path(folder) / f'{k:04d}.png'))
                if scale != 1.0:
                    frame = cv2.resize(frame, cam.size, interpolation=cv2.INTER_AREA)
                images[cam.name] = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
            pose = core.process(images, core_stamps[k]).pose
            np.testing.assert_allclose(ours[stamp].theta, pose.theta, rtol=0, atol=1e-9)
            np.testing.assert_allclose(ours[stamp].model2world, pose.model2world, rtol=0, atol=1e-9)


@pytest.fixture(scope='module')
def synthetic_folders(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str], object]:
    """A 6-frame 160x120 synthetic bag and its images as PNG folders (shared by this module's tests)."""
    root = tmp_path_factory.mktemp('in_process')
    bag = root / 'synth'
    done = subprocess.run([sys.executable, '-m', 'constrained_mocap_ros', 'synth', '--frames', str(FRAMES),
                           '--resolution', '160x120', '--out', str(bag), '--json'],
                          capture_output=True, text=True, timeout=180, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    folders, model = _png_folders(bag, root)
    return bag, folders, model


def test_in_process_source_tracks_every_frame_as_the_offline_track_does(tmp_path: Path, run_python, ros_env,
                                                                         synthetic_folders):
    bag, folders, model = synthetic_folders
    offline = tmp_path / 'offline'
    run_python(['-m', 'constrained_mocap_ros', 'track', str(bag), '--out', str(offline), '--no-progress',
                *[item for p in FAST for item in ('--set', p.replace(':=', '='))]], timeout=300)

    out, receive_log, tracker_log = tmp_path / 'live', tmp_path / 'recorder.receive_log', tmp_path / 'tracker.log'
    recorder, tracker = _recorder_and_tracker(out, receive_log, "['/joint_states', '/mocap/tf']", tracker_log, ros_env,
                                              f'description_bag:={bag}', _sources(folders), 'mode:=replay',
                                              'source_rate:=50.0', *FAST)
    try:
        # Replay: the source hands a set over once the core took the previous one; at its end at
        # most the last set is still being tracked.
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and tracker.poll() is None and 'source: end of' not in tracker_log.read_text():
            time.sleep(0.2)
        # At the source's end at most the last set is still being tracked: wait for its result.
        wait_for_receipts(receive_log, {'/joint_states': FRAMES}, timeout=60, procs=[tracker, recorder])
    finally:
        stop_node(tracker, timeout=30)
        time.sleep(0.5)
        recorder_log = stop_node(recorder, timeout=30)
    logs = {'tracker': tracker_log.read_text(), 'recorder': recorder_log}
    assert 'in-process source: end of' in logs['tracker'], logs['tracker']
    assert 'image_raw' not in logs['tracker']
    ours = read_pose_track(out, model, joint_topic='/joint_states', tf_topic='/tf')
    theirs = read_pose_track(offline, model, joint_topic='/joint_states', tf_topic='/tf')
    assert len(ours) == len(theirs) == FRAMES, logs['tracker']
    # Stamped by video time (50 Hz) after the wall clock: the same frames, in order, the same numbers.
    assert np.allclose(np.diff(sorted(ours)), 20_000_000)
    for a, b in zip(sorted(ours), sorted(theirs)):
        np.testing.assert_allclose(ours[a].theta, theirs[b].theta, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours[a].model2world, theirs[b].model2world, rtol=0, atol=1e-9)


def test_a_stop_by_hand_publishes_the_set_being_tracked(tmp_path: Path, ros_env, synthetic_folders):
    """SIGINT to a live tracker that is always busy: the set it was tracking is still published and
    acknowledged, the waiting ones are dropped and counted, the exit is clean."""
    bag, folders, _ = synthetic_folders
    out, receive_log, tracker_log = tmp_path / 'live', tmp_path / 'recorder.receive_log', tmp_path / 'tracker.log'
    # Sources far faster than the tracking (looped): a set is being tracked at any moment.
    recorder, tracker = _recorder_and_tracker(out, receive_log, "['/joint_states']", tracker_log, ros_env,
                                              f'description_bag:={bag}', _sources(folders), 'mode:=live',
                                              'source_rate:=500.0', 'source_loop:=true')
    try:
        got = wait_for_receipts(receive_log, {'/joint_states': 3}, timeout=240, procs=[tracker, recorder])
        assert got.get('/joint_states', 0) >= 3, tracker_log.read_text()
        tracker_out = stop_node(tracker, timeout=60)
        time.sleep(1.0)  # the last result reaches the recorder
    finally:
        stop_node(tracker, timeout=30)
        recorder_log = stop_node(recorder, timeout=30)
    log_text = tracker_log.read_text() + tracker_out
    assert tracker.returncode == 0, log_text
    assert 'SIGINT: stopping; the frame set in progress is finished first' in log_text, log_text
    finished = re.search(r'stopped after the frame set in progress \((\d+)\) was tracked and published', log_text)
    assert finished is not None, log_text
    totals = ast.literal_eval(re.search(r'tracker totals: (\{.*?\})', log_text).group(1))
    with Reader(out) as reader:
        stamps = [message_stamp_ns(raw, HEADER) for _, _, raw in reader.messages()]
    # The set in progress is among the published, and every tracked set reached the recorder.
    assert int(finished.group(1)) in stamps, (finished.group(1), stamps[-3:])
    assert len(stamps) == totals['sets_tracked'], (len(stamps), totals, recorder_log)
    assert totals['sets_dropped'] >= 1  # the live source outran the tracker; the waiting sets were dropped


def test_source_scale_tracks_the_resized_frames_with_the_scaled_cameras(tmp_path: Path, ros_env, synthetic_folders):
    """``source_scale`` 0.5: the node tracks the frames resized as ``ingest --scale`` resizes them
    (INTER_AREA) with ``Camera.scaled`` cameras, so its poses are those of the core given exactly that."""
    bag, folders, model = synthetic_folders
    out, log = _tracked_to_the_end(tmp_path, ros_env, f'description_bag:={bag}', _sources(folders), 'mode:=replay',
                                   'source_rate:=50.0', 'source_scale:=0.5', *FAST)
    assert 'tracked at 80x60, 80x60' in log and '(source_scale 0.5)' in log, log
    ours = read_pose_track(out, model, joint_topic='/joint_states', tf_topic='/tf')
    _assert_poses_of_the_core(ours, bag, folders, sorted(ours), scale=0.5)
    assert len(ours) == FRAMES


def test_a_run_given_model_and_rig_records_them_so_its_result_describes_itself(tmp_path: Path, ros_env, run_python,
                                                                                 synthetic_folders):
    """Without a description bag (a live run: ``run --source ... --model M --rig R``) nobody else
    publishes /mocap/model and /mocap/rig: the tracker does, latched, so the recording can be
    exported and evaluated without naming model and rig again, as ``track``'s result bag can."""
    from constrained_mocap_ros.bag.reader import read_bag_description

    bag, folders, model = synthetic_folders
    with BagReader(bag) as reader:
        rig_yaml = reader.rig().to_yaml()
    (tmp_path / 'model.yaml').write_text(model.yaml_text)
    (tmp_path / 'rig.yaml').write_text(rig_yaml)
    out, log = _tracked_to_the_end(tmp_path, ros_env, f'model:={tmp_path / "model.yaml"}', f'rig:={tmp_path / "rig.yaml"}',
                                   _sources(folders), 'mode:=replay', 'source_rate:=50.0', *FAST,
                                   topics="['/joint_states', '/mocap/tf', '/mocap/model', '/mocap/rig']",
                                   receipts={'/joint_states': FRAMES, '/mocap/model': 1, '/mocap/rig': 1})
    model_yaml, rig_text = read_bag_description(out)
    assert rig_text == rig_yaml, log
    # The model's text as loaded from the file (its leading comment names where it was loaded from).
    def body(text: str) -> list[str]:
        lines = text.splitlines()
        return lines[next(i for i, line in enumerate(lines) if not line.startswith('#')):]

    assert model_yaml is not None and body(model_yaml) == body(model.yaml_text)
    # The recording exports with no --model (the model is in it).
    run_python(['-m', 'constrained_mocap_ros', 'export', str(out), '--format', 'csv', '--out', str(tmp_path / 'take.csv')],
               timeout=120)
    assert len((tmp_path / 'take.csv').read_text().splitlines()) == FRAMES + 1


def test_a_live_take_is_tracked_on_its_own_clock_and_published_at_the_due_times(tmp_path: Path, ros_env,
                                                                                synthetic_folders):
    """Live, a take from files waits for the tracker's first result and stamps the frames after
    frame 0 by that wait later (their wall-clock due times). The tracker must not see the wait as
    time between frames 0 and 1 (it would expect a fraction of the motion): its poses are those of
    the core given the take's own clock, while the messages keep the due times."""
    import re

    bag, folders, model = synthetic_folders
    period_ns = 100_000_000  # 10 Hz: the 160x120 sets take a few ms, none is dropped
    out, log = _tracked_to_the_end(tmp_path, ros_env, f'description_bag:={bag}', _sources(folders), 'mode:=live',
                                   'source_rate:=10.0', *FAST)
    base = int(re.search(r'frame 0 stamped (\d+) ns', log).group(1))
    shift = int(re.search(r'frames after 0 stamped (\d+) ns later', log).group(1))
    assert shift > 0, log
    ours = read_pose_track(out, model, joint_topic='/joint_states', tf_topic='/tf')
    assert sorted(ours) == [base] + [base + k * period_ns + shift for k in range(1, FRAMES)], (sorted(ours), log)

    _assert_poses_of_the_core(ours, bag, folders, [base + k * period_ns for k in range(FRAMES)])
