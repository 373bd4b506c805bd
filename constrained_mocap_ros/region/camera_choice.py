"""Which cameras a frame set is tracked with when the tracker uses fewer than it has.

A live tracker that cannot keep up with all of a rig's cameras (``TrackerConfig.camera_subset``,
the live ``camera_subset`` effort step) tracks with some of them. Which ones matters: the views
must still surround the athlete (two cameras side by side see nearly the same silhouette and little
depth between them), and the tracker's camera groups compute in parallel. Measured on the 30 Hz
7 x VGA snowboarder (100 sets; ``bench tracker --bag B --cameras 7 --frames 100 --compare
camera_subset=4``, interleaved with all cameras): 8.18 against 6.03 mm at 0.82x the time (the
solve and the limb search do not shrink with the cameras). With the bag's rig cut to a subset (a
measurement script, not a CLI command; separate runs): the subset spread around the ring (cam0, 2,
4, 6) 6.1-6.2 mm, one with a 154 degree gap (cam0, 3, 5, 6) 8.6-9.0 mm; 3 cameras 11.8-15.2 mm and
slower (more iterations).
"""
from __future__ import annotations

import itertools
import math
from typing import Mapping, Sequence

import numpy as np
import numpy.typing as npt

__all__ = ['spread_cameras']


#: Above this many candidate subsets the choice is greedy instead of exhaustive.
MAX_SUBSETS = 20000


def spread_cameras(names: Sequence[str], centres: Mapping[str, npt.ArrayLike], count: int,
                   groups: Sequence[Sequence[str]] = ()) -> list[str]:
    """``count`` of ``names`` that surround the athlete, shared evenly between the camera groups.

    Every subset of ``count`` names is scored on the unit directions from the cameras' mean centre:
    first the split over ``groups`` (the tracker's processes compute in parallel: an uneven
    share leaves one idle, and the worker's calls cost ~1.5 ms each more than in the tracker's own
    process), then the length of the directions' mean (0: views all around; a subset on one
    side has a long mean), then the smallest angle between two chosen cameras (larger first),
    then rig order. Deterministic, so a tracker keeps the same subset from frame to frame while
    the same cameras have images. Above :data:`MAX_SUBSETS` subsets, greedy farthest-point
    selection instead.

    Args:
        names: the cameras to choose from, in rig order.
        centres: camera name -> its centre in the world (m).
        count: how many (all of ``names`` when it has no more; 0: all).
        groups: camera names per group (``Tracker.group_cameras``); none: one group.

    Returns:
        The chosen names, in rig order.
    """
    names = list(names)
    if count <= 0 or len(names) <= count:
        return names
    group_of = {n: i for i, g in enumerate(groups) for n in g}
    labels = [group_of.get(n, -1) for n in names]
    n_groups = len(set(labels))
    points = np.array([np.asarray(centres[n], np.float64) for n in names])
    dirs = points - points.mean(axis=0)
    norms = np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs = np.divide(dirs, norms, out=np.zeros_like(dirs), where=norms > 0)
    angles = np.arccos(np.clip(dirs @ dirs.T, -1.0, 1.0))
    if math.comb(len(names), count) > MAX_SUBSETS:
        chosen = [0]
        nearest = angles[0].copy()
        while len(chosen) < count:
            best = max((i for i in range(len(names)) if i not in chosen), key=lambda i: (nearest[i], -i))
            chosen.append(best)
            nearest = np.minimum(nearest, angles[best])
        return [names[i] for i in sorted(chosen)]

    def score(subset: tuple[int, ...]) -> tuple[float, float, float]:
        shares = [sum(1 for i in subset if labels[i] == g) for g in set(labels)]
        uneven = max(shares) - min(shares) if len(shares) == n_groups else float(count)
        spread = float(np.linalg.norm(dirs[list(subset)].mean(axis=0)))
        closest = min(angles[i, j] for i, j in itertools.combinations(subset, 2))
        return uneven, round(spread, 9), -round(float(closest), 9)

    best = min(itertools.combinations(range(len(names)), count), key=score)
    return [names[i] for i in best]
