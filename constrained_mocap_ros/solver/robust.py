"""Robust losses for iteratively reweighted least squares on distances.

Each loss ``rho(d)`` is scaled so that ``rho(d) ~ d^2`` for small ``d`` (an inlier costs what it
would in plain least squares); its IRLS weight is ``w(d) = rho'(d) / (2 d)``.
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .errors import SolverError

__all__ = ['LOSS_CODES', 'robust_cost', 'robust_weights']

FloatArray = npt.NDArray[np.float64]

#: The losses by the code the compiled data kernels take (``kernels.numba_solver.data_normal_equations``).
LOSS_CODES = {'none': 0, 'huber': 1, 'cauchy': 2}


def robust_weights(distance: FloatArray, loss: str, scale: float) -> FloatArray:
    """IRLS weights of distances (m), shape (P,) -> (P,), in (0, 1]."""
    if loss == 'none':
        return np.ones_like(distance)
    if loss == 'huber':
        return np.minimum(1.0, scale / np.maximum(distance, 1e-300))
    if loss == 'cauchy':
        return 1.0 / (1.0 + (distance / scale) ** 2)
    msg = f'unknown robust loss {loss!r}'
    raise SolverError(msg)


def robust_cost(distance: FloatArray, loss: str, scale: float) -> FloatArray:
    """``rho(d)`` per distance (m^2), shape (P,) -> (P,)."""
    if loss == 'none':
        return distance**2
    if loss == 'huber':
        return np.where(distance <= scale, distance**2, 2.0 * scale * distance - scale**2)
    if loss == 'cauchy':
        return scale**2 * np.log1p((distance / scale) ** 2)
    msg = f'unknown robust loss {loss!r}'
    raise SolverError(msg)
