"""The linear half of one Levenberg-Marquardt step: the damped solve and the trust-radius bound.

:func:`damped_solve` solves ``(H + diag(damping)) chi = g``, with the joint-limit clamp of the
'clamp' mode; :func:`bounded` scales a step onto the trust radius. Used by the optimiser's steps
(:mod:`.optimizer`).
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kernels import compiled, numba_kernels

__all__ = ['bounded', 'damped_solve']

FloatArray = npt.NDArray[np.float64]


def bounded(chi: FloatArray, radius: float) -> FloatArray:
    """Scale ``chi`` onto the trust radius if it is longer (an ill-posed frame cannot blow up)."""
    norm = float(np.linalg.norm(chi))
    return chi * (radius / norm) if norm > radius else chi


def damped_solve(
    hess: FloatArray,
    grad: FloatArray,
    damping: FloatArray,
    limits: tuple[FloatArray, FloatArray, FloatArray] | None = None,
    kernels: str = 'numpy',
) -> FloatArray | None:
    """Solve ``(H + diag(damping)) chi = g``; None if singular or non-finite.

    Args:
        limits: ``(theta, lower, upper)`` in 'clamp' mode. A joint whose increment would leave its
            range gets the increment that lands exactly on the limit (zero if it is already there),
            and the other unknowns are re-solved with it fixed, so the step the linear model
            predicts is the step the clamp lets through (otherwise the damping would creep towards
            an active limit in ever smaller steps).
        kernels: ``SolverConfig.kernels``; compiled: the same passes in one call
            (:func:`constrained_mocap_ros.kernels.numba_impl.damped_solve`, equal to round-off).
    """
    dof = grad.shape[0]
    if compiled(kernels):
        none = np.zeros(0)
        theta, lower, upper = limits if limits is not None else (none, none, none)
        chi, ok = numba_kernels().damped_solve(
            np.ascontiguousarray(hess, np.float64), np.ascontiguousarray(grad, np.float64),
            np.ascontiguousarray(damping, np.float64), np.ascontiguousarray(theta, np.float64),
            np.ascontiguousarray(lower, np.float64), np.ascontiguousarray(upper, np.float64), limits is not None)
        return chi if ok else None
    mat = hess + np.diag(damping)
    free = np.ones(dof, dtype=bool)
    chi = np.zeros(dof)
    for _ in range(dof):
        try:
            if free.all():  # the first pass: nothing clamped yet
                chi = np.linalg.solve(mat, grad)
            else:
                rhs = grad[free] - mat[np.ix_(free, ~free)] @ chi[~free]
                chi[free] = np.linalg.solve(mat[np.ix_(free, free)], rhs)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(chi)):
            return None
        if limits is None:
            return chi
        theta, lower, upper = limits
        new = theta + chi[6:]
        out = free[6:] & ((new < lower) | (new > upper))
        if not out.any():
            return chi
        idx = 6 + np.flatnonzero(out)
        chi[idx] = np.clip(new[out], lower[out], upper[out]) - theta[out]
        free[idx] = False
    return chi
