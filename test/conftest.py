"""Test-wide set-up: DDS isolation for every ROS process, and subprocess helpers.

At import time (before any test module, hence before any ``import rclpy``) this calls
:func:`ros_isolation.isolate_environment` on ``os.environ``, so the test process and
every child inherits:

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: Fast DDS discovers only on loopback;
* ``ROS_DOMAIN_ID``: kept if already set (the Makefile sets one per run), otherwise
  ``pid % 100 + 1``, so concurrent test runs do not see each other;
* no ``ROS_STATIC_PEERS``/``ROS_LOCALHOST_ONLY``/Fast DDS profile files.

For the whole session an :class:`ros_isolation.RtpsGuard` watches every interface but
``lo``; any RTPS packet sent out of one fails the run at the end.

Helper modules for tests live next to this file (``test/*.py`` without ``test_``) and
are importable by name, e.g. ``from ros_isolation import rtps_destination``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest

TEST_DIR = Path(__file__).resolve().parent
REPO_ROOT = TEST_DIR.parent
if str(TEST_DIR) not in sys.path:
    sys.path.insert(0, str(TEST_DIR))

from ros_isolation import RtpsGuard, isolate_environment  # noqa: E402

isolate_environment(os.environ)

RunPython = Callable[..., subprocess.CompletedProcess]


@pytest.fixture(scope='session', autouse=True)
def rtps_guard() -> Iterator[RtpsGuard]:
    """Fail the run if any RTPS (DDS) packet leaves over a non-loopback interface."""
    guard = RtpsGuard().start()
    yield guard
    leaks = guard.stop()
    if leaks:
        shown = '\n'.join(leaks[:20])
        pytest.fail(f'{len(leaks)} DDS packets left loopback during the tests:\n{shown}')


#: Variables a test must not leave changed: the DDS isolation, and the kernel cache every later
#: subprocess (camera workers, nodes) would otherwise compile into afresh.
_KEPT_ENVIRONMENT = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'NUMBA_CACHE_DIR')


@pytest.fixture(autouse=True)
def environment_kept() -> Iterator[None]:
    """Fail a test that leaves a variable of :data:`_KEPT_ENVIRONMENT` changed, and restore it."""
    before = {name: os.environ.get(name) for name in _KEPT_ENVIRONMENT}
    yield
    changed = {name: (value, os.environ.get(name)) for name, value in before.items()
               if os.environ.get(name) != value}
    for name, (value, _) in changed.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    if changed:
        shown = ', '.join(f'{name}: {old!r} -> {new!r}' for name, (old, new) in changed.items())
        pytest.fail(f'the test left the environment changed (restored now): {shown}')


@pytest.fixture
def repo_root() -> Path:
    """Root of the source tree (the directory holding package.xml)."""
    return REPO_ROOT


@pytest.fixture
def ros_env() -> dict[str, str]:
    """A fresh copy of the environment for subprocesses, with the DDS isolation settings.

    Pass it as ``env=`` to every process that may touch ROS; modify it freely (it is a
    new dict for each test), but never drop the ``ROS_*`` entries.
    """
    env = dict(os.environ)
    isolate_environment(env)
    return env


@pytest.fixture
def run_python(ros_env: dict[str, str]) -> RunPython:
    """Return ``run(args, *, timeout=120, env=None, cwd=None, check=True)``.

    ``run`` starts ``sys.executable *args`` (e.g. ``['-m', 'constrained_mocap_ros', 'info']``
    or ``[str(script), ...]``) with :func:`ros_env` (or ``env``), captures text stdout and
    stderr, and with ``check`` fails the test showing both when the exit status is not 0.
    """

    def run(
        args: Sequence[str],
        *,
        timeout: float = 120.0,
        env: dict[str, str] | None = None,
        cwd: Path | None = None,
        check: bool = True,
    ) -> subprocess.CompletedProcess:
        completed = subprocess.run(
            [sys.executable, *args],
            env=ros_env if env is None else env,
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )
        if check and completed.returncode != 0:
            pytest.fail(
                f'{args} exited {completed.returncode}\n'
                f'--- stdout ---\n{completed.stdout}\n--- stderr ---\n{completed.stderr}'
            )
        return completed

    return run
