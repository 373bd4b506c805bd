"""Two processes exchange a sensor_msgs/Image over DDS on loopback, payload intact."""

from __future__ import annotations

import hashlib
import json
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SEED = 20240611


def test_image_crosses_processes_intact(ros_env: dict[str, str]) -> None:
    # A topic no other concurrent run can share, even in the same ROS domain.
    topic = f'/test_{uuid.uuid4().hex}/image_raw'
    expected = np.random.default_rng(SEED).integers(0, 256, size=(48, 64, 3), dtype=np.uint8)
    publisher = subprocess.Popen(
        [sys.executable, str(HERE / 'dds_image_pub.py'), topic, str(SEED), '60'],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        subscriber = subprocess.run(
            [sys.executable, str(HERE / 'dds_image_sub.py'), topic, '45'],
            env=ros_env,
            capture_output=True,
            text=True,
            timeout=90,
            check=False,
        )
    finally:
        publisher.send_signal(signal.SIGINT)
        try:
            pub_out, pub_err = publisher.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            publisher.kill()
            pub_out, pub_err = publisher.communicate()
    assert subscriber.returncode == 0, (
        f'subscriber failed\n{subscriber.stderr}\npublisher stdout:\n{pub_out}\n'
        f'publisher stderr:\n{pub_err}'
    )
    assert pub_out.splitlines()[0] == 'ready'
    report = json.loads(subscriber.stdout.strip().splitlines()[-1])
    assert report == {
        'sha256': hashlib.sha256(expected.tobytes()).hexdigest(),
        'bytes': 48 * 64 * 3,
        'height': 48,
        'width': 64,
        'step': 64 * 3,
        'encoding': 'rgb8',
        'frame_id': 'cam0_optical',
        'stamp_ns': 1_000_000_002,
    }
