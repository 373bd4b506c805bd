"""Setup script of the ament_python package ``constrained_mocap_ros``.

Works both for ``colcon build`` in a ROS 2 Jazzy workspace and for
``pip install -e .`` into a plain virtualenv (see the Makefile).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE_NAME = 'constrained_mocap_ros'

# ROS node executables: nodes/<name>.py defining main(). A name is registered once its
# module exists, so the planned nodes need no change here; a new node is one more name
# (test/package/test_layout.py checks every node module with main() is listed).
NODE_EXECUTABLES = ('camera_ingest', 'bag_player', 'tracker', 'recorder', 'keypoint_detector')


# Directories installed recursively to share/constrained_mocap_ros/<dir>/...
SHARE_DIRS = ('config', 'launch', 'bags')


def read_version() -> str:
    """Return ``__version__`` of the package without importing it."""
    text = Path(PACKAGE_NAME, '__init__.py').read_text(encoding='utf-8')
    match = re.search(r"^__version__ = '([^']+)'", text, re.MULTILINE)
    if match is None:
        msg = f'{PACKAGE_NAME}/__init__.py: no __version__ line'
        raise RuntimeError(msg)
    return match.group(1)


def existing_nodes() -> list[str]:
    """Return the names of NODE_EXECUTABLES whose module exists."""
    return [name for name in NODE_EXECUTABLES if Path(PACKAGE_NAME, 'nodes', f'{name}.py').is_file()]


def share_data_files() -> list[tuple[str, list[str]]]:
    """Return ``data_files`` entries for every file under SHARE_DIRS, keeping sub-folders."""
    entries: list[tuple[str, list[str]]] = []
    for top in SHARE_DIRS:
        for dirpath, dirnames, filenames in os.walk(top):
            dirnames[:] = sorted(d for d in dirnames if not d.startswith(('.', '__')))
            files = sorted(
                os.path.join(dirpath, name)
                for name in filenames
                if not name.startswith('.') and not name.endswith(('.pyc', '~'))
            )
            if files:
                entries.append((os.path.join('share', PACKAGE_NAME, dirpath), files))
    return entries


# All paths are relative to the working directory: pip and `colcon build` run setup.py
# in the package root, `colcon build --symlink-install` in the build directory, where
# colcon symlinks the package, setup.cfg and every data_files source.
setup(
    name=PACKAGE_NAME,
    version=read_version(),
    description='Markerless multi-camera motion capture of athletes with sports gear, '
    'with kinematic and gear constraints, as ROS 2 nodes',
    long_description=Path('README.md').read_text(encoding='utf-8')
    if Path('README.md').is_file()
    else '',
    long_description_content_type='text/markdown',
    license='Apache-2.0',
    python_requires='>=3.11',
    packages=find_packages(include=[PACKAGE_NAME, f'{PACKAGE_NAME}.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE_NAME}']),
        (f'share/{PACKAGE_NAME}', ['package.xml']),
        *share_data_files(),
    ],
    # Lower bounds = the oldest versions tested: Ubuntu 24.04's, which a ROS 2 Jazzy machine
    # gets from rosdep (requirements-floor.txt, `make test-floor`); requirements.txt and
    # requirements-lock.txt pin the newest tested set (`make test`). The ROS 2 client library is NOT listed: it comes from /opt/ros/jazzy
    # on a ROS machine, or from requirements-ros.txt (PyPI wheels) elsewhere.
    install_requires=[
        'numpy>=1.26',
        'scipy>=1.11',
        'opencv-python-headless>=4.6',
        'rosbags>=0.11.9',
        # rosbags reads metadata.yaml with ruamel.yaml, ~5x faster with its libyaml parser.
        'ruamel.yaml.clib>=0.2.8',
        'PyYAML>=6.0',
        'matplotlib>=3.6',
        'tqdm>=4.66',
        'c3d>=0.6',
        'threadpoolctl>=3.8',
        'numba>=0.68',
    ],
    extras_require={
        'test': [
            'pytest>=9.2',
            'mcap>=1.6.0',
            'yourdfpy>=0.0.60',
            'ezc3d>=1.7.2',
            'bvhio>=1.5.4',
            'colcon-common-extensions>=0.3.0',
            'ros-jazzy-ament-package>=0.16.4',
        ],
        # The BlazePose 2D keypoint detector (requirements-keypoints.txt; `make blazepose`).
        'keypoints': ['ai-edge-litert>=2.4'],
    },
    zip_safe=True,
    entry_points={
        'console_scripts': [
            f'constrained-mocap = {PACKAGE_NAME}.cli:main',
            *(f'{name} = {PACKAGE_NAME}.nodes.{name}:main' for name in existing_nodes()),
        ],
    },
)
