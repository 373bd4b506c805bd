"""Where the package's shared files (package.xml, config/, launch/, bags/) live.

Three layouts are supported, tried in this order:

* a source checkout or ``pip install -e .``: the directory above the Python package,
  recognised by its ``package.xml``;
* an installed package (``colcon build``, or a wheel): ``<prefix>/share/constrained_mocap_ros``,
  with ``<prefix>`` any ancestor of this file (colcon puts the package under
  ``<prefix>/lib/pythonX.Y/site-packages``) or ``sys.prefix``;
* a ROS 2 overlay: ``<p>/share/constrained_mocap_ros`` for ``p`` in ``AMENT_PREFIX_PATH``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from constrained_mocap_ros.errors import MocapError

__all__ = ['PACKAGE_NAME', 'config_file', 'share_dir']

PACKAGE_NAME = 'constrained_mocap_ros'


def _is_share_dir(path: Path) -> bool:
    manifest = path / 'package.xml'
    if not manifest.is_file():
        return False
    try:
        return f'<name>{PACKAGE_NAME}</name>' in manifest.read_text(encoding='utf-8')
    except OSError:
        return False


def _candidates() -> list[Path]:
    here = Path(__file__).resolve().parent
    candidates = [here.parent]
    candidates += [ancestor / 'share' / PACKAGE_NAME for ancestor in here.parents]
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE_NAME)
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / 'share' / PACKAGE_NAME)
    return candidates


def share_dir() -> Path:
    """Return the directory that holds ``package.xml`` and ``config/`` of this package.

    Returns:
        Absolute path of the source tree root or of ``share/constrained_mocap_ros``.

    Raises:
        MocapError: no candidate directory holds this package's ``package.xml``.
    """
    candidates = _candidates()
    for candidate in candidates:
        if _is_share_dir(candidate):
            return candidate
    tried = ', '.join(str(c) for c in candidates)
    msg = f'share directory of {PACKAGE_NAME} not found (no package.xml in: {tried})'
    raise MocapError(msg)


def config_file(*parts: str) -> Path:
    """Return the path of a shipped configuration file.

    Args:
        *parts: Path components below ``config/``, e.g. ``('models', 'cyclist.yaml')``.

    Returns:
        Absolute path of the file.

    Raises:
        MocapError: the file does not exist.
    """
    path = share_dir().joinpath('config', *parts)
    if not path.is_file():
        msg = f'configuration file {path} not found'
        raise MocapError(msg)
    return path
