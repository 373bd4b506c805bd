"""Initial poses of the tracker without ground truth (paper sec. 4: manual initialisation).

``manual``: a landmark clicked in two or more views, triangulated, and a heading
(:mod:`.manual`); the result is written as an initial-pose file
(:func:`constrained_mocap_ros.region.write_initial_pose`) for ``track --initial-pose``.
Automatic initialisation from 2D keypoints lives in :mod:`constrained_mocap_ros.keypoints`.
"""
from __future__ import annotations

from .errors import PoseInitError
from .manual import LANDMARKS, ManualInit, heading_towards, manual_initial_pose, place_model

__all__ = ['LANDMARKS', 'ManualInit', 'PoseInitError', 'heading_towards', 'manual_initial_pose', 'place_model']
