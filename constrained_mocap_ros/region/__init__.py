"""Region-based tracking: silhouettes, CIELab densities, contour forces and the per-frame Tracker.

Pure Python (numpy, OpenCV, scipy); no ROS import. The ROS tracker node and the offline
``constrained-mocap track`` command both run :class:`Tracker`.
"""
from __future__ import annotations

from .config import TrackerConfig
from .densities import ColourDensities, DensityConfig, lab_bins
from .errors import RegionError
from .forces import ContourForces, ForceConfig, contour_forces
from .initial_pose import parse_initial_pose, read_initial_pose, write_initial_pose
from .silhouette import BACKGROUND_LABEL, PartTable, Silhouette, build_part_table, render_silhouette
from .tracker import FrameResult, Tracker

__all__ = [
    'BACKGROUND_LABEL',
    'ColourDensities',
    'ContourForces',
    'DensityConfig',
    'ForceConfig',
    'FrameResult',
    'PartTable',
    'RegionError',
    'Silhouette',
    'Tracker',
    'TrackerConfig',
    'build_part_table',
    'contour_forces',
    'lab_bins',
    'parse_initial_pose',
    'read_initial_pose',
    'render_silhouette',
    'write_initial_pose',
]
