"""Stopping node processes in tests so that none outlives its test.

A node left running (e.g. a recorder whose ``communicate(timeout=...)`` expired in a ``finally``
and raised before ``kill``) keeps publishing and subscribing on the test domain and breaks later
tests. Every test that starts a node stops it with :func:`stop_node` in ``finally``.
"""
from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

__all__ = ['stop_node', 'wait_for_receipts']


def stop_node(proc: subprocess.Popen, *, sig: int = signal.SIGINT, timeout: float = 20.0) -> str:
    """Stop ``proc`` with ``sig`` (a clean shutdown), killing it after ``timeout`` s; return its output.

    Never raises for a slow process and never returns while it is alive.

    Returns:
        The captured stdout (merged stderr if the test merged it), '' when not captured.
    """
    if proc.poll() is None:
        try:
            proc.send_signal(sig)
        except ProcessLookupError:
            pass
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        out = (out or '') + f'\n[test] killed: no exit within {timeout} s of signal {sig}\n'
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    return out or ''


def wait_for_receipts(receive_log: Path, wanted: Mapping[str, int], *, timeout: float = 120.0,
                      procs: Sequence[subprocess.Popen] = ()) -> dict[str, int]:
    """Wait until a recorder started with ``receive_log:=FILE`` has received ``wanted`` messages per topic.

    Instead of a fixed sleep: a loaded machine takes seconds just to import the nodes. Returns the
    counts per topic at the end: when all are reached, ``timeout`` s passed, or one of ``procs`` exited.
    """
    deadline = time.monotonic() + timeout
    counts: dict[str, int] = {}
    while True:
        counts = {}
        if receive_log.exists():
            for line in receive_log.read_text(encoding='utf-8').splitlines():
                parts = line.split()
                if len(parts) >= 4 and parts[0] == 'R':
                    counts[parts[2]] = counts.get(parts[2], 0) + 1
        done = all(counts.get(topic, 0) >= n for topic, n in wanted.items())
        if done or time.monotonic() > deadline or any(p.poll() is not None for p in procs):
            return counts
        time.sleep(0.1)
