"""Subcommands of the ``constrained-mocap`` command, one module per verb.

Contract of a module ``tools/<verb>.py`` (listed in ``COMMANDS`` of
:mod:`constrained_mocap_ros.cli`):

* ``add_parser(subparsers) -> argparse.ArgumentParser``: adds the subparser
  ``subparsers.add_parser('<verb>', help=...)`` with its arguments and returns it.
* ``run(args: argparse.Namespace) -> int``: does the work, returns the exit status.
  Bad input raises a :class:`~constrained_mocap_ros.errors.MocapError` subclass; the
  CLI prints its message and exits 1.

Every listed module is imported to build ``--help``, so keep module-level imports
light (argparse, pathlib, the package's own light modules) and import heavy ones
(OpenCV, matplotlib, the solver) inside ``run``. Never import rclpy here.
"""

from __future__ import annotations

__all__: list[str] = []
