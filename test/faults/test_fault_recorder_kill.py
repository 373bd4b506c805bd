"""Fault injection, recording survives a crash (issue 17): ``kill -9`` of the recorder.

The recorder checkpoints every ``flush_period`` s; after SIGKILL at a random moment the bag opens
with rosbags (MCAP after ``constrained-mocap reindex``) and holds, without a gap, every message the
recorder *received* up to at most the last second before the kill. What the recorder received and
when comes from its ``receive_log`` (one unbuffered line per message as its callback runs, with the
CRC-32 of its bytes, one per checkpoint, one per transport loss; it survives the kill), so the bound is
on recording: received -> durable. Messages the recorder never received (a publisher's history
overwrote them while the recorder process was starved: the floor run of CI on 2026-12-23 had
publisher indices 27..53, 64, 69, 70 in the bag) are not recording losses, but they must not be silent:
the middleware's message_lost event reports them, and the recorder logs and counts them. The time from
sending to the callback (``Killed.delivery_s``) is measured apart from it: with a second subscriber
process as witness (``record_and_kill(witness_log=...)``, joint_witness.py), the late arrivals seen on
a loaded machine (up to 3 s) were the recorder process's callbacks running late, while DDS had
delivered the same messages to the witness within 16 ms. The nodes run with the Fast DDS profile
`run` gives them (100 ms writer heartbeat).
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time
import zlib
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag import typestore
from node_procs import stop_node

PUBLISHER = Path(__file__).with_name('joint_publisher.py')
WITNESS = Path(__file__).with_name('joint_witness.py')
TOPIC = '/faults/joints'
FLUSH_PERIOD_S = 0.5
RATE_HZ = 50.0
#: Rate and padding (zeros after the index) of the publisher in the transport-loss test.
LOSS_RATE_HZ, LOSS_PAD = 200.0, 256
#: The issue's bound: everything received up to at most the last second is in the bag. Causes of the
#: misses seen in clean-clone runs before 2026-12-23 (1.19 s once): sqlite3 commits that fsynced (up to
#: 0.8 s each while other tests wrote files; bag.crash_safe.prepare), and a recorder process that itself
#: ran late, its MultiThreadedExecutor taking 10x the CPU of the events executor it now runs (checkpoints
#: 1.43 s apart at load ~1.5 then; 0.67 s at most over 22 kills at load 6-12 after).
RECORDER_LOSS_BOUND_S = 1.0


class Killed(NamedTuple):
    """One recording killed with SIGKILL.

    Attributes:
        killed_ns: wall time of the kill (ns).
        rows: the bag after reindexing, ``(index, header stamp ns)``: index = the publisher's
            counter, stamp = its wall time at sending.
        received_ns: the recorder's receive times of its 1st, 2nd, ... message (receive_log).
        checkpoints: ``(wall ns, messages durable)`` of each checkpoint (receive_log).
        received_crc: CRC-32 of the bytes of its 1st, 2nd, ... message (receive_log).
        row_crc: CRC-32 of the bytes of each message in the bag.
        lost_in_transport: messages the middleware reported lost before the recorder took them.
    """

    killed_ns: int
    rows: list[tuple[int, int]]
    received_ns: list[int]
    checkpoints: list[tuple[int, int]]
    received_crc: Sequence[int] = ()
    row_crc: Sequence[int] = ()
    lost_in_transport: int = 0

    @property
    def recorder_lost_s(self) -> float:
        """Seconds of received messages not in the bag: kill time - receipt of the first one lost (0: none)."""
        if len(self.received_ns) <= len(self.rows):
            return 0.0
        return (self.killed_ns - self.received_ns[len(self.rows)]) / 1e9

    @property
    def sent_lost_s(self) -> float:
        """Kill time - send stamp of the last message in the bag: delivery and recording together."""
        return (self.killed_ns - self.rows[-1][1]) / 1e9

    @property
    def delivery_s(self) -> list[float]:
        """Send -> receive delay of every message in the bag (s)."""
        return [(r - stamp) / 1e9 for r, (_, stamp) in zip(self.received_ns, self.rows)]

    @property
    def checkpoint_gaps_s(self) -> list[float]:
        """Time between consecutive checkpoints (s)."""
        times = [t for t, _ in self.checkpoints]
        return [(b - a) / 1e9 for a, b in zip(times, times[1:])]


class ReceiveLog(NamedTuple):
    """The recorder's receive_log: receive times and CRC-32s in order, checkpoints, transport losses."""

    received_ns: list[int]
    crc: list[int]
    checkpoints: list[tuple[int, int]]
    lost: int


def read_receive_log(path: Path) -> ReceiveLog:
    received, crc, checkpoints, lost = [], [], [], 0
    for line in path.read_text(encoding='utf-8').splitlines():
        parts = line.split()
        if len(parts) == 5 and parts[0] == 'R' and parts[2] == TOPIC:
            assert int(parts[3]) == len(received) + 1, f'receive_log out of sequence: {line!r}'
            received.append(int(parts[1]))
            crc.append(int(parts[4]))
        elif len(parts) == 3 and parts[0] == 'C':
            checkpoints.append((int(parts[1]), int(parts[2])))
        elif len(parts) == 4 and parts[0] == 'L' and parts[2] == TOPIC:
            lost = max(lost, int(parts[3]))
        # A line cut by the kill can only be the last one; it is ignored.
    return ReceiveLog(received, crc, checkpoints, lost)


def read_bag_messages(out: Path, topic: str) -> list:
    """The messages of ``topic`` in the bag, deserialised, in bag order."""
    ts = typestore()
    with Reader(out) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [ts.deserialize_cdr(raw, conn.msgtype) for conn, _, raw in reader.messages(connections=conns)]


def read_bag_rows_of(out: Path, topic: str = TOPIC) -> tuple[list[tuple[int, int]], list[int]]:
    """``(publisher index, header stamp ns)`` and the CRC-32 of every message of ``topic`` in the bag, in bag order."""
    ts = typestore()
    rows, crc = [], []
    with Reader(out) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _, raw in reader.messages(connections=conns):
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            rows.append((int(msg.position[0]), msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec))
            crc.append(zlib.crc32(raw))
    return rows, crc


def record_and_kill(out: Path, storage: str, kill_after_s: float, env: dict[str, str],
                    witness_log: Path | None = None) -> Killed:
    """Record /faults/joints, SIGKILL the recorder ``kill_after_s`` after its first checkpoint; reindex and read.

    ``witness_log``: also run joint_witness.py, a second subscriber logging its receive times there.
    """
    log = out.with_name(f'{out.name}.receive_log')
    witness = None if witness_log is None else subprocess.Popen(
        [sys.executable, str(WITNESS), str(witness_log)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'constrained_mocap_ros.nodes.recorder', '--ros-args', '-p', f'output:={out}',
         '-p', f'storage:={storage}', '-p', f"topics:=['{TOPIC}']", '-p', f'flush_period:={FLUSH_PERIOD_S}',
         '-p', f'receive_log:={log}'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    publisher = subprocess.Popen([sys.executable, str(PUBLISHER), str(RATE_HZ)], env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    storage_file = out / f'{out.name}.{"mcap" if storage == "mcap" else "db3"}'
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (out / 'metadata.yaml').exists() and recorder.poll() is None:
            time.sleep(0.05)  # the first checkpoint: the recorder subscribed and wrote
        checkpointed = (out / 'metadata.yaml').exists()
        if checkpointed:
            time.sleep(kill_after_s)
            killed_ns = time.time_ns()
            recorder.send_signal(signal.SIGKILL)
            recorder.wait(timeout=10)
    finally:
        stop_node(publisher, timeout=10)
        output = stop_node(recorder, timeout=5)
        if witness is not None:
            stop_node(witness, timeout=10)
    assert checkpointed, f'the recorder never checkpointed:\n{output}'
    assert storage_file.exists()
    subprocess.run([sys.executable, '-m', 'constrained_mocap_ros', 'reindex', str(out)], env=env, check=True,
                   capture_output=True, text=True, timeout=60)
    rows, row_crc = read_bag_rows_of(out)
    got = read_receive_log(log)
    return Killed(killed_ns, rows, got.received_ns, got.checkpoints, got.crc, row_crc, got.lost)


def test_the_loss_measure_charges_the_recorder_only_with_what_it_received() -> None:
    base = 1_000_000_000_000
    rows = [(i, base + i * 20_000_000) for i in range(10)]
    # Received 5 ms after sending, two more after the last durable one, killed 0.3 s after the 11th arrived.
    received = [stamp + 5_000_000 for _, stamp in rows] + [base + 200_000_000 + 5_000_000, base + 220_000_000]
    killed = Killed(base + 505_000_000, rows, received, [])
    assert killed.recorder_lost_s == pytest.approx(0.3)
    assert killed.sent_lost_s == pytest.approx(0.325)
    # Delivery held everything back: nothing received after the bag's last message, nothing lost by the recorder.
    stalled = Killed(base + 3_000_000_000, rows, received[:10], [])
    assert stalled.recorder_lost_s == 0.0 and stalled.sent_lost_s == pytest.approx(2.82)
    assert max(stalled.delivery_s) == pytest.approx(0.005)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_recorder_killed_with_sigkill_keeps_all_it_received_but_the_last_second(
        tmp_path: Path, ros_env, storage: str) -> None:
    from constrained_mocap_ros.tools.run import node_environment

    rng = np.random.default_rng(1 if storage == 'mcap' else 2)
    env = node_environment(ros_env)
    try:
        # 3-4 s: a recorder that checkpointed only once would lose more than 3 s.
        killed = record_and_kill(tmp_path / 'out', storage, float(rng.uniform(3.0, 4.0)), env)
    finally:
        Path(env['FASTRTPS_DEFAULT_PROFILES_FILE']).unlink(missing_ok=True)
    assert killed.rows, 'nothing recorded'
    # The bag holds exactly what the recorder received, in order, up to a point: no gap, no duplicate.
    assert list(killed.row_crc) == list(killed.received_crc[:len(killed.rows)])
    indices = [i for i, _ in killed.rows]
    if indices != list(range(indices[0], indices[0] + len(indices))):
        # Never received (see the module docstring): allowed only when the middleware said so.
        assert killed.lost_in_transport > 0, (
            f'publisher indices with a gap and no loss reported: {indices}; received {len(killed.received_ns)}, '
            f'max delivery {max(killed.delivery_s):.2f} s')
    # The checkpoint when the topic was added (no message yet), then at least one with messages.
    assert len(killed.checkpoints) >= 2 and killed.checkpoints[0][1] == 0 and killed.checkpoints[-1][1] > 0
    # The bound is on the recorder: delivery delays (reliable stream held back) are not in it.
    assert killed.recorder_lost_s < RECORDER_LOSS_BOUND_S, (
        f'{killed.recorder_lost_s:.2f} s of received messages lost (max checkpoint gap '
        f'{max(killed.checkpoint_gaps_s):.2f} s, max delivery {max(killed.delivery_s):.2f} s)')


def test_messages_lost_in_transport_are_reported_not_silent(tmp_path: Path, ros_env) -> None:
    """A recorder stopped (SIGSTOP) longer than the publisher's history covers misses messages: it says so."""
    from constrained_mocap_ros.pipeline.diagnostics import WARN
    from constrained_mocap_ros.tools.run import node_environment
    from node_procs import wait_for_receipts

    env = node_environment(ros_env)
    out, log = tmp_path / 'out', tmp_path / 'out.receive_log'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'constrained_mocap_ros.nodes.recorder', '--ros-args', '-p', f'output:={out}',
         '-p', f"topics:=['{TOPIC}', '/diagnostics']", '-p', 'diagnostics_period:=0.2', '-p', f'receive_log:={log}'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    # 200 Hz of 2 KiB messages: 5 s stopped is ~1000 messages, ~2 MiB. The publisher keeps 100 of them
    # (0.5 s); the rest must not fit in what the transport holds for a stopped reader either. At 50 Hz
    # of 1-value messages a clean-clone CI run on 2026-12-24 lost none (they all waited in the
    # shared-memory port or socket buffer), while this machine lost ~142 of the ~250.
    publisher = subprocess.Popen([sys.executable, str(PUBLISHER), str(LOSS_RATE_HZ), str(LOSS_PAD)], env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        before = wait_for_receipts(log, {TOPIC: 20}, procs=[recorder, publisher]).get(TOPIC, 0)
        assert before >= 20, 'the recorder received nothing'
        recorder.send_signal(signal.SIGSTOP)
        time.sleep(5.0)
        recorder.send_signal(signal.SIGCONT)
        wait_for_receipts(log, {TOPIC: before + 600}, timeout=60, procs=[recorder, publisher])
        time.sleep(1.0)  # at least one more diagnostics period after the loss was reported
    finally:
        recorder.send_signal(signal.SIGCONT)
        stop_node(publisher, timeout=10)
        output = stop_node(recorder, timeout=20)
        Path(env['FASTRTPS_DEFAULT_PROFILES_FILE']).unlink(missing_ok=True)
    assert recorder.returncode == 0, output
    got = read_receive_log(log)
    rows, row_crc = read_bag_rows_of(out, TOPIC)
    assert row_crc == got.crc  # closed cleanly: everything received is in the bag, in order
    indices = [i for i, _ in rows]
    missing = indices[-1] - indices[0] + 1 - len(indices)
    print(f'stopped 5 s: {missing} messages never arrived, {got.lost} reported lost, {len(rows)} recorded')
    assert missing > 0, 'the stop lost nothing: the test did not test anything'
    assert got.lost > 0, f'{missing} messages never arrived, no loss reported'
    assert 'lost in transport' in output and TOPIC in output
    statuses = [s for msg in read_bag_messages(out, '/diagnostics') for s in msg.status if s.name == 'recorder']
    warned = [s for s in statuses if s.level == WARN]
    assert warned and 'lost in transport' in warned[-1].message
    values = {kv.key: kv.value for kv in warned[-1].values}
    assert int(values[f'lost {TOPIC}']) > 0


def test_an_unknown_executor_is_refused_naming_the_parameter(tmp_path: Path, ros_env) -> None:
    from constrained_mocap_ros.tools.run import node_environment

    env = node_environment(ros_env)
    try:
        done = subprocess.run(
            [sys.executable, '-m', 'constrained_mocap_ros.nodes.recorder', '--ros-args', '-p', f'output:={tmp_path / "o"}',
             '-p', f"topics:=['{TOPIC}']", '-p', 'executor:=threads'],
            env=env, capture_output=True, text=True, timeout=120)
    finally:
        Path(env['FASTRTPS_DEFAULT_PROFILES_FILE']).unlink(missing_ok=True)
    assert done.returncode == 1
    assert "parameter executor: 'threads' is not multi, single or events" in done.stdout + done.stderr
    assert not (tmp_path / 'o').exists()  # refused before the bag was created
