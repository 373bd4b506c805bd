"""Fault injection, the test harness itself (issue 17): a node that ignores SIGINT is still stopped.

A recorder that did not exit within ``communicate(timeout=20)`` used to survive its failed test
(the TimeoutExpired left the ``finally`` before any kill) for 20 minutes on the test domain.
"""
from __future__ import annotations

import subprocess
import sys
import time

from node_procs import stop_node

STUBBORN = 'import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nprint("up", flush=True)\ntime.sleep(600)\n'


def test_stop_node_kills_a_process_that_ignores_sigint() -> None:
    proc = subprocess.Popen([sys.executable, '-c', STUBBORN], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == 'up'
        t0 = time.monotonic()
        out = stop_node(proc, timeout=1.0)
        assert time.monotonic() - t0 < 10
        assert proc.poll() is not None
        assert 'killed: no exit within 1.0 s' in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_stop_node_stops_a_process_on_sigint() -> None:
    proc = subprocess.Popen([sys.executable, '-c', 'import time\nprint("bye", flush=True)\ntime.sleep(60)'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert proc.stdout.readline().strip() == 'bye'
        stop_node(proc, timeout=10.0)
        assert proc.returncode != 0 and proc.poll() is not None  # KeyboardInterrupt: stopped
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
