"""The limb hypothesis search: a wider search for limbs whose contour disagrees with the image.

After a frame's refinement, segments (with joints) whose contour-sample agreement
(:func:`~.confidence.segment_agreement_counts`) is below ``limb_agreement`` get a coordinate search
over their own and their ancestors' joints (``+-limb_search_deltas`` rad, and the neutral angle);
a hypothesis is kept if it raises the region energy (minus paper eq. 8, summed over all cameras)
by more than ``limb_energy_gain`` per contour sample of the limb. The tracker refines a found
hypothesis once more and keeps it only if its contour agrees better overall.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import KinematicTree, Pose

from .confidence import segment_agreement_counts
from .forces import ContourForces

__all__ = ['LimbSearch', 'LimbSearchConfig']

FloatArray = npt.NDArray[np.float64]

#: Trial angles closer than this to the current one are not tried (rad).
MIN_TRIAL_MOVE_RAD = 1e-3


@dataclass(frozen=True)
class LimbSearchConfig:
    """The search's settings: the ``limb_*`` fields of :class:`~.config.TrackerConfig`, which documents them.

    ``limb_agreement`` (agreement below which a segment is searched), ``limb_min_samples`` (samples
    needed to judge a segment), ``limb_search_deltas`` (rad), ``limb_energy_gain`` (per contour
    sample), ``limb_search_max_segments``, ``limb_chain_depth``, ``limb_retry_interval``,
    ``limb_retry_max_interval`` and ``limb_hidden_interval`` (frames).
    """

    limb_agreement: float
    limb_min_samples: int
    limb_search_deltas: tuple[float, ...]
    limb_energy_gain: float
    limb_search_max_segments: int
    limb_chain_depth: int
    limb_retry_interval: int
    limb_hidden_interval: int
    limb_retry_max_interval: int


class LimbSearch:
    """The search with its per-segment hysteresis (which segments disagreed, when each was searched).

    Args:
        tree: the model's kinematic tree.
        neutral_theta: shape (n,), the model's neutral joint angles (rad), a second start.
        config: the settings.
    """

    def __init__(self, tree: KinematicTree, neutral_theta: FloatArray, config: LimbSearchConfig) -> None:
        self.tree = tree
        self.config = config
        self._neutral = np.array(neutral_theta, dtype=np.float64)
        nseg = len(tree.segment_names)
        self._low = np.zeros(nseg, bool)
        self._last = np.full(nseg, -10**9)
        self._interval = np.full(nseg, config.limb_retry_interval)

    def search(
        self, pose: Pose, forces: Mapping[str, ContourForces], frame: int, region_energy: Callable[[Pose], float],
    ) -> tuple[Pose, str] | None:
        """Search the limbs that disagree at ``pose``.

        Args:
            pose: the refined pose of the frame.
            forces: its contour forces by camera.
            frame: the frame's number (for the retry and hidden-limb intervals).
            region_energy: the region energy of a pose over all cameras (larger is better).

        Returns:
            The better pose and the moved joints (described), or None.
        """
        cfg = self.config
        tree = self.tree
        agree, count = segment_agreement_counts(forces, len(self._low))
        frac = np.where(count >= cfg.limb_min_samples, agree / np.maximum(count, 1), 1.0)
        # A limb hidden inside the body's silhouette (e.g. a forearm folded onto the upper arm)
        # has no contour and hence no force: every `limb_hidden_interval` frames, segments with
        # too few samples are searched too (most often legitimately occluded: then no hypothesis
        # gains enough energy and nothing moves).
        if cfg.limb_hidden_interval and frame % cfg.limb_hidden_interval == 0:
            frac = np.where(count < cfg.limb_min_samples, 0.0, frac)
        frac[0] = 1.0
        low = frac < cfg.limb_agreement
        # Hysteresis: a segment is searched when its agreement drops, then again only every
        # limb_retry_interval frames while it stays low (some segments disagree chronically,
        # e.g. a hand on the handlebar, where searching every frame only costs time). A search
        # that moves nothing doubles the segment's interval, up to limb_retry_max_interval (also
        # when its agreement drops again: a chronic disagreement comes and goes); one that moves
        # it sets the interval back.
        backoff = self._interval > cfg.limb_retry_interval
        due = low & (((~self._low) & ~backoff) | (frame - self._last >= self._interval))
        self._low = low
        candidates = [s for s in np.argsort(frac) if due[s] and tree.segment_joints[s]]
        for c in candidates[: cfg.limb_search_max_segments]:
            self._last[c] = frame
        if not candidates:
            return None
        best_pose, base = pose, region_energy(pose)
        moved: list[str] = []
        searched: set[int] = set()
        for s in candidates[: cfg.limb_search_max_segments]:
            # The joints of the segment and of up to limb_chain_depth - 1 ancestors, proximal
            # first: a hand that disagrees is often wrong because its shoulder is.
            chain, cur = [], s
            while cur > 0 and len(chain) < cfg.limb_chain_depth:
                chain.insert(0, cur)
                cur = tree.parents[cur]
            if any(c in searched for c in chain):
                continue
            searched.update(chain)
            joints = [j for c in chain for j in tree.segment_joints[c]]
            gain_needed = cfg.limb_energy_gain * max(count[s], 1.0)
            # Coordinate search from the current angles and from the whole chain at the model's
            # neutral angles (several coupled joints can be wrong at once, e.g. a folded, axially
            # twisted arm, which one-joint moves from the current angles cannot undo); the better
            # end point wins. The region energy is sharply peaked, so the neutral start is judged
            # after its search, not before.
            reset = best_pose.theta.copy()
            reset[joints] = np.clip(self._neutral[joints], tree.lower[joints], tree.upper[joints])
            reset_pose = Pose(best_pose.model2world, reset)
            reset_energy = region_energy(reset_pose)
            runs = [
                self._coordinate_search(best_pose, base, joints, gain_needed, region_energy, []),
                self._coordinate_search(reset_pose, reset_energy, joints, gain_needed, region_energy,
                                        [f'{tree.segment_names[s]} chain reset']),
            ]
            e_best, p_best, m_best = max(runs, key=lambda r: r[0])
            if e_best > base + gain_needed and m_best:
                best_pose, base = p_best, e_best
                moved += m_best
                self._interval[s] = cfg.limb_retry_interval
            else:
                self._interval[s] = min(2 * self._interval[s], max(cfg.limb_retry_max_interval, cfg.limb_retry_interval))
        if not moved:
            return None
        return best_pose, ', '.join(moved)

    def _coordinate_search(
        self, start: Pose, energy: float, joints: list[int], gain_needed: float,
        region_energy: Callable[[Pose], float], moved: list[str],
    ) -> tuple[float, Pose, list[str]]:
        """One joint after the other: the trial angle that gains most energy (if enough) is kept.

        Returns:
            ``(energy, pose, moved)``: the end point and ``moved`` plus the joints that moved.
        """
        tree = self.tree
        cur_pose, cur_e, cur_moved = start, energy, list(moved)
        for j in joints:
            trial_best = None
            values = [cur_pose.theta[j] + sign * d for d in self.config.limb_search_deltas for sign in (-1.0, 1.0)]
            values.append(self._neutral[j])
            for value in values:
                theta = cur_pose.theta.copy()
                theta[j] = np.clip(value, tree.lower[j], tree.upper[j])
                if abs(theta[j] - cur_pose.theta[j]) < MIN_TRIAL_MOVE_RAD:
                    continue
                trial = Pose(cur_pose.model2world, theta)
                e = region_energy(trial)
                if e > cur_e + gain_needed and (trial_best is None or e > trial_best[1]):
                    trial_best = (trial, e)
            if trial_best is not None:
                cur_pose, cur_e = trial_best
                cur_moved.append(tree.joint_names[j])
        return cur_e, cur_pose, cur_moved
