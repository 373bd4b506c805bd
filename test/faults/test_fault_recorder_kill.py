"""Fault injection, recording survives a crash (issue 17): ``kill -9`` of the recorder.

The recorder checkpoints every ``flush_period`` s; after SIGKILL at a random moment the bag opens
with rosbags (MCAP after ``constrained-mocap reindex``) and holds every message up to at most
about one flush period (plus delivery) before the kill, without gaps. The nodes run with the
Fast DDS profile `run` gives them (100 ms writer heartbeat): with the default 3 s heartbeat a lost
sample holds back every later one of the reliable stream for up to 3 s, which is delivery, not the
recorder (seen: 3.3 s "lost" with the recorder's checkpoints intact).
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag import typestore
from node_procs import stop_node

PUBLISHER = Path(__file__).with_name('joint_publisher.py')
FLUSH_PERIOD_S = 0.5
RATE_HZ = 50.0
#: Delivery and scheduling delay the loss bound allows for (s), see the test.
DELIVERY_ALLOWANCE_S = 2.0


def record_and_kill(out: Path, storage: str, kill_after_s: float, env: dict[str, str]) -> tuple[float, list[tuple[int, int]]]:
    """Record /faults/joints, SIGKILL the recorder ``kill_after_s`` after the first message was written.

    Returns:
        the wall time of the kill (s) and the recorded ``(index, header stamp ns)`` after reindexing.
    """
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'constrained_mocap_ros.nodes.recorder', '--ros-args', '-p', f'output:={out}',
         '-p', f'storage:={storage}', '-p', "topics:=['/faults/joints']", '-p', f'flush_period:={FLUSH_PERIOD_S}'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    publisher = subprocess.Popen([sys.executable, str(PUBLISHER), str(RATE_HZ)], env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        storage_file = out / f'{out.name}.{"mcap" if storage == "mcap" else "db3"}'
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (out / 'metadata.yaml').exists():
            time.sleep(0.05)  # the first checkpoint: the recorder subscribed and wrote
        assert (out / 'metadata.yaml').exists(), 'the recorder never checkpointed'
        time.sleep(kill_after_s)
        killed_at = time.time()
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
    finally:
        stop_node(publisher, timeout=10)
        stop_node(recorder, timeout=5)
    assert storage_file.exists()
    subprocess.run([sys.executable, '-m', 'constrained_mocap_ros', 'reindex', str(out)], env=env, check=True,
                   capture_output=True, text=True, timeout=60)
    ts = typestore()
    rows = []
    with Reader(out) as reader:
        for conn, _, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            rows.append((int(msg.position[0]), msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec))
    return killed_at, rows


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_recorder_killed_with_sigkill_leaves_a_readable_bag_missing_only_the_last_moments(
        tmp_path: Path, ros_env, storage: str) -> None:
    from constrained_mocap_ros.tools.run import node_environment

    rng = np.random.default_rng(1 if storage == 'mcap' else 2)
    env = node_environment(ros_env)
    try:
        # 3-4 s: a recorder that checkpointed only once would lose more than 3 s.
        killed_at, rows = record_and_kill(tmp_path / 'out', storage, float(rng.uniform(3.0, 4.0)), env)
    finally:
        Path(env['FASTRTPS_DEFAULT_PROFILES_FILE']).unlink(missing_ok=True)
    assert rows, 'nothing recorded'
    indices = [i for i, _ in rows]
    assert indices == list(range(indices[0], indices[0] + len(indices)))  # no gap, no duplicate
    lost_s = killed_at - rows[-1][1] / 1e9
    # The recorder checkpoints every 0.5 s; the bound adds 2 s for delivery on a loaded 2-core machine
    # (seen here: 0.25-0.6 s typically, 1.7 s once). A recorder that stopped checkpointing after its
    # first checkpoint loses the whole 3-4 s.
    assert lost_s < FLUSH_PERIOD_S + DELIVERY_ALLOWANCE_S, f'{lost_s:.2f} s lost before the kill'
