"""Locating package resources and resolving ``file://`` / ``package://`` URLs.

This package's data (``config/``) is found by :func:`constrained_mocap_ros.paths.share_dir`
(source tree, colcon install or wheel); other packages' data in ``<prefix>/share/<package>`` for the
prefixes of ``AMENT_PREFIX_PATH`` and ``sys.prefix``. No ROS import is needed.
"""
from __future__ import annotations

import os
from pathlib import Path
import sys
from urllib.parse import unquote, urlparse

from constrained_mocap_ros import paths
from constrained_mocap_ros.errors import MocapError

from .errors import CameraError

__all__ = ['PACKAGE_NAME', 'find_package_file', 'package_share_dirs', 'resolve_url']

PACKAGE_NAME = 'constrained_mocap_ros'


def package_share_dirs(package: str = PACKAGE_NAME) -> list[Path]:
    """Directories that may hold a package's share data, most specific first.

    Args:
        package: ROS package name.

    Returns:
        Existing directories: for this package the source tree root first, then
        ``<prefix>/share/<package>`` for each prefix of ``AMENT_PREFIX_PATH`` and ``sys.prefix``.
    """
    dirs: list[Path] = []
    if package == PACKAGE_NAME:
        # One source of truth for this package's layout (source tree, colcon, wheel).
        try:
            dirs.append(paths.share_dir())
        except MocapError:
            pass
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    for prefix in prefixes:
        share = Path(prefix) / 'share' / package
        if share.is_dir() and share not in dirs:
            dirs.append(share)
    return dirs


def find_package_file(relpath: str, package: str = PACKAGE_NAME) -> Path:
    """Find a file of a package's share data.

    Args:
        relpath: path relative to the package share dir, e.g. ``config/rigs/lab4.yaml``.
        package: ROS package name.

    Returns:
        The existing file.

    Raises:
        CameraError: not found, or ``relpath`` leads outside the share directory (``..``, an
            absolute path or a symlink out of it); the message lists where it looked.
    """
    candidates = [d / relpath for d in package_share_dirs(package)]
    for share, path in zip(package_share_dirs(package), candidates):
        # package:// names a file of the package: '..' (also percent-encoded, decoded by the
        # caller) must not climb out of it, e.g. package://pkg/../../../../etc/passwd.
        if not path.resolve().is_relative_to(share.resolve()):
            msg = f'package://{package}/{relpath}: the path leads outside the package directory {share}'
            raise CameraError(msg)
        if path.is_file():
            return path
    looked = ', '.join(str(p) for p in candidates) or f'no share directory of {package!r} found'
    msg = f'package://{package}/{relpath}: file not found (looked in: {looked})'
    raise CameraError(msg)


def resolve_url(url: str, *, base_dir: Path | str | None = None, camera_name: str | None = None) -> Path:
    """Resolve a calibration URL or path the way camera_info_manager does.

    Supported: ``file:///abs/path``, ``package://<pkg>/<relpath>``, absolute paths, and relative
    paths (relative to ``base_dir``, e.g. the directory of the rig file, else the working
    directory). ``${NAME}`` is replaced by ``camera_name`` and ``${ROS_HOME}`` by ``$ROS_HOME``
    (default ``~/.ros``).

    Args:
        url: the URL or path.
        base_dir: directory for relative paths.
        camera_name: value of ``${NAME}``.

    Returns:
        The path (not checked to exist, except for ``package://`` which must be found).

    Raises:
        CameraError: unsupported scheme or an unresolvable ``package://`` URL.
    """
    text = str(url).strip()
    if '${NAME}' in text:
        if camera_name is None:
            msg = f'calibration URL {url!r} uses ${{NAME}} but no camera name is given'
            raise CameraError(msg)
        text = text.replace('${NAME}', camera_name)
    ros_home = os.environ.get('ROS_HOME', str(Path('~/.ros').expanduser()))
    text = text.replace('${ROS_HOME}', ros_home)
    parsed = urlparse(text)
    if parsed.scheme == 'file':
        if parsed.netloc not in {'', 'localhost'}:
            msg = f'calibration URL {url!r}: file:// URLs must be local (file:///abs/path)'
            raise CameraError(msg)
        return Path(unquote(parsed.path))
    if parsed.scheme == 'package':
        if not parsed.netloc or not parsed.path.strip('/'):
            msg = f'calibration URL {url!r}: expected package://<package>/<path>'
            raise CameraError(msg)
        return find_package_file(unquote(parsed.path).lstrip('/'), parsed.netloc)
    if parsed.scheme:
        msg = f'calibration URL {url!r}: unsupported scheme {parsed.scheme!r} (use file:// or package://)'
        raise CameraError(msg)
    path = Path(text).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    return path
