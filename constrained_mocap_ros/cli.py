"""The ``constrained-mocap`` command: subcommand dispatch.

Subcommands live in ``constrained_mocap_ros/tools/<verb>.py`` (contract in
:mod:`constrained_mocap_ros.tools`); registering one is adding its module name to
:data:`COMMANDS`. ``--help`` imports only those modules, so it stays fast and never
imports rclpy.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from constrained_mocap_ros import __version__
from constrained_mocap_ros.errors import MocapError

__all__ = ['COMMANDS', 'build_parser', 'main']

PROG = 'constrained-mocap'

# Module names under constrained_mocap_ros.tools, in the order --help lists them.
COMMANDS: tuple[str, ...] = ('info',)
COMMANDS += ('track',)
COMMANDS += ('eval',)
COMMANDS += ('run',)
COMMANDS += ('reindex',)
COMMANDS += ('bench_nodes',)
COMMANDS += ('model', 'export_urdf', 'export')
COMMANDS += ('synth',)
COMMANDS += ('ingest', 'pose')
COMMANDS += ('bench',)
COMMANDS += ('demo',)
COMMANDS += ('keypoints',)
COMMANDS += ('calib',)


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with one subparser per module in :data:`COMMANDS`.

    Returns:
        The parser; each subcommand's namespace carries its ``run`` function as ``_run``.
    """
    parser = argparse.ArgumentParser(
        prog=PROG,
        description='Markerless multi-camera motion capture of athletes with sports gear '
        '(constrained_mocap_ros).',
    )
    parser.add_argument('--version', action='version', version=f'{PROG} {__version__}')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name in COMMANDS:
        module = importlib.import_module(f'constrained_mocap_ros.tools.{name}')
        before = set(subparsers.choices)
        module.add_parser(subparsers)
        added = set(subparsers.choices) - before
        if not added:
            msg = f'constrained_mocap_ros.tools.{name}.add_parser added no subcommand'
            raise RuntimeError(msg)
        for verb in added:
            subparsers.choices[verb].set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Args:
        argv: Arguments without the program name; ``None`` means ``sys.argv[1:]``.

    Returns:
        Exit status: the subcommand's, 1 on a :class:`MocapError`, 2 on a usage error.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    run = getattr(args, '_run', None)
    if run is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(run(args))
    except MocapError as err:
        print(f'{PROG} {args.command}: error: {err}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
