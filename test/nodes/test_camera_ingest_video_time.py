"""camera_ingest in file mode stamps frame sets by video time, not by its publishing clock."""
from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag import typestore

from node_procs import wait_for_receipts
from video_clips import write_video


def test_video_file_is_stamped_by_video_time_across_loops(tmp_path: Path, ros_env: dict[str, str]):
    video = write_video(tmp_path / 'clip.avi', 5, fps=25.0)  # 40 ms frames, published at 50 Hz
    out, log = tmp_path / 'out', tmp_path / 'receive.log'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'constrained_mocap_ros.nodes.recorder', '--ros-args', '-p', f'output:={out}',
         '-p', 'topics:=[/cam0/image_raw]', '-p', f'receive_log:={log}'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    ingest = subprocess.Popen(
        [sys.executable, '-m', 'constrained_mocap_ros.nodes.camera_ingest', '--ros-args', '-p', 'cameras:=[cam0]',
         '-p', f'sources:=[{video}]', '-p', 'rate:=50.0', '-p', 'loop:=true', '-p', 'reliable:=true'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        wait_for_receipts(log, {'/cam0/image_raw': 12}, procs=[recorder, ingest])  # more than two loops of the file
    finally:
        ingest.send_signal(signal.SIGINT)
        ingest_log, _ = ingest.communicate(timeout=20)
        recorder.send_signal(signal.SIGINT)
        rec_log, _ = recorder.communicate(timeout=20)
    assert ingest.returncode == 0, ingest_log
    assert recorder.returncode == 0, rec_log
    ts = typestore()
    stamps = []
    with Reader(out) as reader:
        for conn, _, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
    assert len(stamps) >= 10, ingest_log
    # Every step is one video frame (40 ms), within loops and across the restart of the file,
    # although the node published every 20 ms.
    assert set(np.diff(sorted(stamps)).tolist()) == {40_000_000}
