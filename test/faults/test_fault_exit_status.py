"""Fault injection, exit status tells the truth (issue 17).

``constrained-mocap run`` is driven with stand-in node processes (``fake_node.py`` next to this
file: sleep until SIGINT, exit with a status, write a result bag), so each failure mode is
exact; the player's own bounded wait is tested on the real node.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from constrained_mocap_ros.tools import run as run_tool

FAKE_NODE = Path(__file__).with_name('fake_node.py')
REPO_ROOT = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO_ROOT / 'bags' / 'cyclist_lab4_sample'

# Runs ``constrained-mocap run`` in a child with node_command replaced by the fake nodes
# (argv[1]: JSON node name -> behaviour).
LAUNCHER = f"""
import json, sys
sys.path.insert(0, {str(FAKE_NODE.parent)!r})
from constrained_mocap_ros.tools import run as run_tool
behaviour = json.loads(sys.argv[1])
run_tool.node_command = lambda name, params, params_files=(): [
    sys.executable, {str(FAKE_NODE)!r}, behaviour.get(name, 'sleep'), *params]
run_tool.bag_images_compressed = lambda bag: False
from constrained_mocap_ros.cli import main
sys.argv = ['constrained-mocap', 'run', *sys.argv[2:]]
sys.exit(main())
"""


def _launch(behaviour: dict[str, str], *argv: str, env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', LAUNCHER, json.dumps(behaviour), *argv], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc: subprocess.Popen, timeout: float = 60.0) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, err


@pytest.mark.parametrize(('behaviour', 'why'), [
    ({'bag_player': 'exit:0', 'tracker': 'exit:3'}, 'the tracker published no pose'),
    ({'bag_player': 'exit:0', 'tracker': 'exit:1'}, 'tracker exited with status 1'),
    ({'bag_player': 'exit:1'}, 'bag_player exited with status 1'),
    ({'bag_player': 'exit:0', 'recorder': 'record'}, 'published no pose'),
    ({'bag_player': 'sleep'}, 'timeout after'),
])
def test_run_exits_non_zero_when_the_run_failed(tmp_path: Path, ros_env, behaviour, why) -> None:
    argv = ['--bag', str(SAMPLE_BAG), '--record', str(tmp_path / 'out'), '--timeout', '3']
    code, out, err = _finish(_launch(behaviour, *argv, env=ros_env))
    assert code == 1, (out, err)
    assert why in err
    assert why in ' '.join(json.loads(out[out.index('{'):])['failures'])


def test_a_clean_run_exits_zero(tmp_path: Path, ros_env) -> None:
    behaviour = {'bag_player': 'exit:0', 'recorder': 'record:1'}
    code, out, err = _finish(_launch(behaviour, '--bag', str(SAMPLE_BAG), '--record', str(tmp_path / 'out'),
                                     env=ros_env))
    assert code == 0, (out, err)


def test_ctrl_c_gives_130_without_a_traceback(tmp_path: Path, ros_env) -> None:
    proc = subprocess.Popen([sys.executable, '-c', LAUNCHER, json.dumps({'bag_player': 'sleep'}), '--bag',
                             str(SAMPLE_BAG)], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None and _children_started(proc.pid) < 2:
            time.sleep(0.2)
        time.sleep(0.5)
        # A terminal's Ctrl-C goes to the whole foreground process group.
        os.killpg(proc.pid, signal.SIGINT)
        code, out, err = _finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code == 130, (out, err)
    assert 'Traceback' not in err and 'KeyboardInterrupt' not in err


def _children_started(pid: int) -> int:
    count = 0
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            count += 1
    return count


def test_the_fastdds_profile_is_a_private_file_removed_after_the_run(tmp_path: Path, ros_env) -> None:
    behaviour = {'bag_player': 'exit:0', 'tracker': 'profile'}
    code, out, err = _finish(_launch(behaviour, '--bag', str(SAMPLE_BAG), env=ros_env))
    assert code == 0, (out, err)
    seen = json.loads(err[err.index('PROFILE ') + 8:].splitlines()[0])
    assert seen['mode'] & 0o077 == 0  # private to the user
    assert Path(seen['path']).name != f'constrained_mocap_ros_fastdds_{os.getuid()}.xml'
    assert not Path(seen['path']).exists()  # removed when the run ended
    first = run_tool.fastdds_profile_file()
    second = run_tool.fastdds_profile_file()
    try:
        assert first != second and first.read_text() == run_tool.FASTDDS_PROFILE
    finally:
        first.unlink()
        second.unlink()


def test_a_player_whose_consumer_died_stops_after_a_bounded_wait(ros_env) -> None:
    cmd = [sys.executable, '-m', 'constrained_mocap_ros.nodes.bag_player', '--ros-args',
           '-p', f'bag:={SAMPLE_BAG}', '-p', 'ack_topic:=/faults/no_tracker_ack', '-p', 'ack_timeout:=0.5',
           '-p', 'max_ack_timeouts:=2', '-p', 'wait_for_subscribers:=0', '-p', 'subscriber_timeout:=0.5',
           '-p', 'ack_window:=1']
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    code, out, _ = _finish(proc, timeout=60)
    assert code == 1, out
    assert 'the consumer is gone; stopped before the end of the bag' in out
    assert time.monotonic() - t0 < 30
