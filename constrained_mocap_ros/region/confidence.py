"""How well the silhouettes at a pose agree with the images: the tracker's confidence (paper sec. 3.2).

A contour sample *agrees* when the colour evidence along its normal splits object from background
within a tolerance of the rendered contour and the evidence is decided (its force weight is above
:data:`DECIDED_WEIGHT`): :func:`sample_agreement` is that one test, and everything here counts it,
per segment (which limbs to search, whose densities to update) or over all cameras (the frame's
confidence, whether a limb hypothesis helped).

Two tolerances: the per-segment decisions and the limb hypotheses judge how exactly a segment fits
(:data:`AGREEMENT_SHIFT_PX`, 1.5 px); the frame's confidence judges whether the model is on the
person at all (``TrackerConfig.confidence_agreement_px``, default 2.5 px: half the default normal
search). The generic capsule model does not have a real person's outline: on the Pose2Sim clip
(1/8 size) only 37 % of the samples were within 1.5 px at a pose on the person (synthetic: 85 %),
52 % within 2.5 px; a pose 10 cm off scores 18-28 % and 31-42 %, and on a synthetic cyclist 11 %
and 20 % (measured; README "Real footage").
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from .forces import ContourForces

__all__ = [
    'AGREEMENT_SHIFT_PX',
    'DECIDED_WEIGHT',
    'FrameScore',
    'agreement_fraction',
    'frame_score',
    'sample_agreement',
    'segment_agreement',
    'segment_agreement_counts',
]

FloatArray = npt.NDArray[np.float64]

#: A sample agrees when the image's object/background split is at most this far from its contour (px).
AGREEMENT_SHIFT_PX = 1.5
#: ... and its evidence is decided: force weight above this (undecided samples get ForceConfig.min_weight).
DECIDED_WEIGHT = 0.5


def sample_agreement(forces: ContourForces, tolerance_px: float = AGREEMENT_SHIFT_PX) -> npt.NDArray[np.bool_]:
    """Per contour sample, shape (N,): the split is within ``tolerance_px`` (px) and the evidence is decided."""
    return (np.abs(forces.shift) <= tolerance_px) & (forces.weights > DECIDED_WEIGHT)


def segment_agreement_counts(forces: Mapping[str, ContourForces], n_segments: int) -> tuple[FloatArray, FloatArray]:
    """Per segment, shape (S,) each: agreeing contour samples and all its samples, over all cameras."""
    agree = np.zeros(n_segments)
    count = np.zeros(n_segments)
    for fc in forces.values():
        if fc.n == 0:
            continue
        agree += np.bincount(fc.segments, weights=sample_agreement(fc).astype(float), minlength=n_segments)
        count += np.bincount(fc.segments, minlength=n_segments)
    return agree, count


def segment_agreement(forces: Mapping[str, ContourForces], n_segments: int, min_samples: int) -> FloatArray:
    """Per segment, shape (S,): fraction of its contour samples that agree (1 with fewer than ``min_samples``)."""
    agree, count = segment_agreement_counts(forces, n_segments)
    return np.where(count >= min_samples, agree / np.maximum(count, 1), 1.0)


def _totals(forces: Mapping[str, ContourForces], tolerance_px: float = AGREEMENT_SHIFT_PX) -> tuple[float, int, float]:
    """Agreeing samples (within ``tolerance_px``), all samples, and the sum of |shift| (px) over all cameras."""
    agree, count, shift = 0.0, 0, 0.0
    for fc in forces.values():
        if fc.n == 0:
            continue
        agree += float(np.sum(sample_agreement(fc, tolerance_px)))
        count += fc.n
        shift += float(np.sum(np.abs(fc.shift)))
    return agree, count, shift


def agreement_fraction(forces: Mapping[str, ContourForces]) -> float:
    """Fraction of all cameras' contour samples that agree (0 without samples)."""
    agree, count, _ = _totals(forces)
    return agree / count if count else 0.0


@dataclass(frozen=True)
class FrameScore:
    """The confidence of a frame's final pose.

    Attributes:
        confidence: contour agreement times the constraint factor, in [0, 1].
        n_samples: contour samples over all cameras.
        residual_px: mean |shift| of the contour forces (px, at the forces' level).
    """

    confidence: float
    n_samples: int
    residual_px: float


def frame_score(
    forces: Mapping[str, ContourForces],
    constraint_distances: Mapping[str, FloatArray],
    used_constraints: Sequence[str],
    tolerance_m: float,
    agreement_px: float = AGREEMENT_SHIFT_PX,
) -> FrameScore:
    """Confidence = fraction of agreeing samples times ``exp(-worst / tolerance_m)``.

    Args:
        forces: the final contour forces by camera.
        constraint_distances: pair distances (m) per constraint set name at the pose.
        used_constraints: the sets the solve used (only they are judged).
        tolerance_m: constraint distance at which the factor is exp(-1) (m).
        agreement_px: a sample agrees when its split is within this of the contour (px).
    """
    agree, count, shift = _totals(forces, agreement_px)
    worst = max((float(np.max(constraint_distances[n])) for n in used_constraints if constraint_distances[n].size),
                default=0.0)
    conf = (agree / count if count else 0.0) * float(np.exp(-worst / tolerance_m))
    return FrameScore(conf, count, shift / count if count else 0.0)
