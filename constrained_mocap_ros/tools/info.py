"""``constrained-mocap info``: what is installed where, and the ROS network settings."""

from __future__ import annotations

import argparse
import importlib.metadata
import importlib.util
import json
import os
import sys
from pathlib import Path
from typing import Any

from constrained_mocap_ros import __version__
from constrained_mocap_ros.paths import PACKAGE_NAME, share_dir

__all__ = ['add_parser', 'collect', 'run']


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``info`` subcommand."""
    parser = subparsers.add_parser(
        'info',
        help='show version, install locations, shipped models/rigs, executables and ROS settings',
        description='Show where constrained_mocap_ros is installed, which models, rigs and '
        'executables it ships, whether rclpy is available, and the ROS 2 discovery settings.',
    )
    parser.add_argument('--json', action='store_true', help='print one JSON object instead of text')
    return parser


def _yaml_stems(directory: Path) -> list[str]:
    if not directory.is_dir():
        return []
    return sorted(p.stem for p in directory.glob('*.yaml'))


def _executables() -> list[str]:
    names = {
        ep.name
        for ep in importlib.metadata.entry_points(group='console_scripts')
        if ep.value.startswith(f'{PACKAGE_NAME}.')
    }
    return sorted(names)


def collect() -> dict[str, Any]:
    """Gather the facts ``info`` prints.

    Returns:
        JSON-serialisable dict: version, package/share/config paths, model and rig names,
        executables, rclpy availability (found, not imported) and the ROS_* settings.
    """
    share = share_dir()
    config = share / 'config'
    discovery = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    return {
        'version': __version__,
        'python': sys.executable,
        'package_dir': str(Path(__file__).resolve().parent.parent),
        'share_dir': str(share),
        'config_dir': str(config),
        'models': _yaml_stems(config / 'models'),
        'rigs': _yaml_stems(config / 'rigs'),
        'executables': _executables(),
        # find_spec locates rclpy without importing it (importing starts the ROS libraries).
        'rclpy_available': importlib.util.find_spec('rclpy') is not None,
        'ros_domain_id': os.environ.get('ROS_DOMAIN_ID'),
        'ros_automatic_discovery_range': discovery,
        'loopback_only': discovery == 'LOCALHOST',
    }


def run(args: argparse.Namespace) -> int:
    """Print the facts of :func:`collect` as text or JSON; always returns 0."""
    facts = collect()
    if args.json:
        print(json.dumps(facts, indent=2))
        return 0
    width = max(len(key) for key in facts)
    for key, value in facts.items():
        shown = ', '.join(value) if isinstance(value, list) else value
        print(f'{key:<{width}}  {shown if shown not in ("", None) else "-"}')
    if not facts['loopback_only']:
        print(
            'warning: ROS_AUTOMATIC_DISCOVERY_RANGE is not LOCALHOST: DDS discovery may '
            'leave this machine',
            file=sys.stderr,
        )
    return 0
