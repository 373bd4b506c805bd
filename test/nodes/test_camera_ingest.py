"""camera_ingest over DDS: image folders in lockstep, CameraInfo adjusted for ROI + resize, clear errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag import typestore
from constrained_mocap_ros.camera import read_calibration
from node_procs import stop_node, wait_for_receipts

CALIBRATION = 'package://constrained_mocap_ros/config/cameras/lab4_cam0.yaml'


def node(name: str, *params: str) -> list[str]:
    args = [sys.executable, '-m', f'constrained_mocap_ros.nodes.{name}', '--ros-args']
    for p in params:
        args += ['-p', p]
    return args


def test_folders_are_published_in_lockstep_with_adjusted_camera_info(tmp_path: Path, ros_env: dict[str, str]):
    rng = np.random.default_rng(5)
    folders = []
    for cam in ('left', 'right'):
        folder = tmp_path / cam
        folder.mkdir()
        for i in range(3):
            cv2.imwrite(str(folder / f'{i:03d}.png'), rng.integers(0, 256, (480, 640, 3), dtype=np.uint8))
        folders.append(folder)
    out, log = tmp_path / 'out', tmp_path / 'receive.log'
    recorder = subprocess.Popen(
        node('recorder', f'output:={out}', f'receive_log:={log}',
             'topics:=[/left/image_raw, /right/image_raw, /left/camera_info, /left/image_raw/compressed]'),
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    ingest = subprocess.Popen(
        node('camera_ingest', 'cameras:=[left, right]', f'sources:=[{folders[0]}, {folders[1]}]',
             f"camera_info_urls:=['{CALIBRATION}', '']", 'rate:=5.0', 'loop:=true', 'roi:=[0, 0, 320, 240]',
             'resize:=[160, 120]', 'encoding:=bgr8', 'compressed:=true'),
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        # The recorder subscribes once it discovers the publishers; then a few looped sets.
        wait_for_receipts(log, {'/left/image_raw': 4, '/right/image_raw': 4, '/left/camera_info': 1,
                                '/left/image_raw/compressed': 1}, procs=[recorder, ingest])
    finally:
        ingest_log = stop_node(ingest, timeout=20)
        rec_log = stop_node(recorder, timeout=20)
    assert ingest.returncode == 0, ingest_log
    assert recorder.returncode == 0, rec_log
    ts = typestore()
    stamps: dict[str, list[int]] = {}
    info = None
    with Reader(out) as reader:
        for conn, _, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            stamps.setdefault(conn.topic, []).append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            if conn.topic == '/left/camera_info':
                info = msg
            elif conn.topic.endswith('/compressed'):
                decoded = cv2.imdecode(np.asarray(msg.data, dtype=np.uint8), cv2.IMREAD_COLOR)
                assert decoded.shape == (120, 160, 3) and 'jpeg' in msg.format
            else:
                assert (msg.width, msg.height, msg.encoding) == (160, 120, 'bgr8')
                assert msg.header.frame_id == conn.topic.split('/')[1] + '_optical'
    assert len(stamps['/left/image_raw']) >= 3
    # Lockstep: both cameras carry the same stamps (the recorder may have joined one tick apart).
    common = set(stamps['/left/image_raw']) & set(stamps['/right/image_raw'])
    assert len(common) >= len(stamps['/left/image_raw']) - 1
    assert set(stamps['/left/camera_info']) <= set(stamps['/left/image_raw'])
    assert stamps['/left/image_raw/compressed']
    calib = read_calibration(CALIBRATION)
    k = np.asarray(info.k).reshape(3, 3)
    assert (info.width, info.height) == (160, 120)
    np.testing.assert_allclose(k[0, 0], calib.K[0, 0] * 0.5)
    np.testing.assert_allclose(k[0, 2], (calib.K[0, 2] + 0.5) * 0.5 - 0.5)


@pytest.mark.parametrize(
    ('source', 'text'),
    [('/nonexistent/clip.mp4', 'neither a device'), ('EMPTY', 'no image files')],
)
def test_unopenable_source_exits_with_a_clear_message(tmp_path: Path, ros_env: dict[str, str], source, text):
    if source == 'EMPTY':
        source = str(tmp_path)
    done = subprocess.run(
        node('camera_ingest', 'cameras:=[cam0]', f'sources:=[{source}]'),
        env=ros_env, capture_output=True, text=True, timeout=30, check=False,
    )
    assert done.returncode == 1
    assert 'camera cam0' in done.stderr and text in done.stderr
