"""The tracker's start for the next frame set, from the time since the last tracked ones.

A live tracker that falls behind drops frame sets (``mode: live`` works on the newest), so the sets
it tracks are irregular gaps apart (7 x VGA at 30 Hz on a 2-core machine: 100 of 391 tracked, gaps
of 2-6 sets). Per unit time, not per processed frame:

* :func:`velocity_scale`: the constant-velocity prediction applies the last change (between the two
  last tracked sets) times the ratio of the new gap to the old one, with the new gap capped at a
  horizon: at 130 ms (every 13th set of the 100 Hz snowboarder, hops and jump turns) a
  constant-velocity guess from the true poses is farther off (183 mm mean joint-centre error) than
  the last pose (148 mm), at 40 ms nearer (34 vs 56 mm);
* :func:`gap_levels`: the pyramid levels added after a gap, one more per doubling of the gap (each
  level doubles the contour search range);
* :func:`extrapolate`: the pose a scaled change ahead, in pose space (root twist, joint angles).
"""
from __future__ import annotations

import numpy as np

from constrained_mocap_ros.kinematics import Pose, exp_se3, log_se3

__all__ = ['extrapolate', 'gap_levels', 'velocity_scale']


def velocity_scale(previous_ns: int | None, current_ns: int | None, next_ns: int, horizon_ms: float) -> float:
    """How many times the change ``previous -> current`` to apply once more for the set at ``next_ns``.

    ``min(next - current, horizon) / (current - previous)``. Stamps that do not increase (equal,
    zero everywhere, unknown, out of order) or ``horizon_ms`` 0 give 1: the last change once more,
    per processed frame, as with no stamps at all.

    Args:
        previous_ns: stamp (ns) of the older of the two poses, or None.
        current_ns: stamp (ns) of the newer, or None.
        next_ns: stamp (ns) of the set to predict.
        horizon_ms: the longest time extrapolated (ms).
    """
    if horizon_ms <= 0 or previous_ns is None or current_ns is None:
        return 1.0
    dt0 = int(current_ns) - int(previous_ns)
    dt1 = int(next_ns) - int(current_ns)
    if dt0 <= 0 or dt1 <= 0:
        return 1.0
    return min(float(dt1), horizon_ms * 1e6) / float(dt0)


def gap_levels(last_ns: int | None, next_ns: int, gap_level_ms: float, max_levels: int) -> int:
    """Pyramid levels to add for the set at ``next_ns`` after the last tracked one at ``last_ns``.

    One above ``gap_level_ms``, one more each time the gap doubles (``2 *``, ``4 *`` ...), at most
    ``max_levels``; 0 for an unknown last stamp, ``gap_level_ms`` 0 or a gap that does not exceed it.
    """
    if last_ns is None or gap_level_ms <= 0 or max_levels <= 0:
        return 0
    ratio = (int(next_ns) - int(last_ns)) / (gap_level_ms * 1e6)
    if not ratio > 1.0:
        return 0
    return int(min(max_levels, 1 + int(np.floor(np.log2(ratio)))))


def extrapolate(previous: Pose, current: Pose, scale: float) -> Pose:
    """``current`` moved on by ``scale`` times the change ``previous -> current``.

    The root by ``exp(scale * log(current @ previous^-1))`` (a constant world-frame twist), the joint
    angles linearly; joint limits are the caller's.
    """
    twist = log_se3(current.model2world @ np.linalg.inv(previous.model2world))
    return Pose(exp_se3(scale * twist) @ current.model2world, current.theta + scale * (current.theta - previous.theta))
