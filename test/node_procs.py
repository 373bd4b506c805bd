"""Stopping node processes in tests so that none outlives its test.

A node left running (e.g. a recorder whose ``communicate(timeout=...)`` expired in a ``finally``
and raised before ``kill``) keeps publishing and subscribing on the test domain and breaks later
tests. Every test that starts a node stops it with :func:`stop_node` in ``finally``.
"""
from __future__ import annotations

import signal
import subprocess

__all__ = ['stop_node']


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
