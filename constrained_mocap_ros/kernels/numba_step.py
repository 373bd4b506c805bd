"""Compiled (numba) kernel of one whole Levenberg-Marquardt step of the pose solver.

``solver.optimizer._step`` composes about twenty calls per step: the forward kinematics, the
joints' world twists and the segment twist maps, the data and constraint normal equations, the
robust cost, the damped solve, the increment, and the forward kinematics and cost again at the new
pose. With the compiled kernels each of those is already one compiled call, but the Python between
them cost ~0.4 of the ~0.6 ms a step took (7 x VGA, 2026-12-25). :func:`lm_step` runs the same
sequence in one call, calling the same compiled pieces (:func:`.numba_solver.data_normal_equations`,
:func:`.numba_solver.pair_normal_equations`, :func:`.numba_solver.damped_solve`,
:func:`.numba_kinematics.forward_kinematics`, ...).

Agreement: to round-off, not bit for bit. The joint angles' sines are libm's here (numpy's SIMD
``np.sin`` is not), and the dot products, norms and 3 x 3 / 4 x 4 products are plain loops where
numpy calls BLAS. ``test/solver/test_fused_step.py`` keeps the poses, increments and costs within
1e-9 (relative) of ``_step`` on the composed kernels, with and without joint limits hit, rejected
steps and every robust loss.

See :mod:`.numba_impl` (the module the rest of the package imports) for the conventions.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types as nt

from .numba_kinematics import forward_kinematics
from .numba_solver import damped_solve, data_distances, data_normal_equations, pair_normal_equations, pair_residuals
from .numba_types import _JIT, _F1, _F2, _F3, _I1

__all__ = ['STEP_STATUS', 'lm_step']

#: The status codes :func:`lm_step` returns: an accepted step, converged because the increment is
#: below the tolerance, converged because the cost barely changed, and no step lowered the cost.
STEP_STATUS = ('step', 'converged', 'converged (cost change)', 'rejected')

#: ``kinematics.se3.SMALL_ANGLE``: below it the exponential's coefficients are their series.
_SMALL_ANGLE = 1e-8


@numba.njit(**_JIT)
def _motions(m2w, theta, axis_scale, order, hat, hat2, q, pred, seg_pos, joint_pos):  # pragma: no cover - compiled
    """``KinematicTree._forward_uncached``: the segment and joint motions at ``(m2w, theta)``."""
    n = order.shape[0]
    s = np.empty(n)
    c = np.empty(n)
    for i in range(n):
        j = order[i]
        a = theta[j] * axis_scale[j]
        s[i] = np.sin(a)
        c[i] = np.cos(a)
    return forward_kinematics(s, c, hat, hat2, q, m2w, pred, seg_pos, joint_pos)


@numba.njit(**_JIT)
def _twist_map(joints, axes, twist_v, affects):  # pragma: no cover - compiled
    """``solver.rows.segment_twist_map`` from the joint motions (``KinematicTree.world_joint_twists``:
    ``omega' = R omega``, ``v' = R v + t x omega'``), shape (S, 6, 6 + n)."""
    n = axes.shape[0]
    n_seg = affects.shape[0]
    tw = np.empty((n, 6))
    for j in range(n):
        for r in range(3):
            tw[j, r] = joints[j, r, 0] * axes[j, 0] + joints[j, r, 1] * axes[j, 1] + joints[j, r, 2] * axes[j, 2]
        for r in range(3):
            tw[j, 3 + r] = joints[j, r, 0] * twist_v[j, 0] + joints[j, r, 1] * twist_v[j, 1] + joints[j, r, 2] * twist_v[j, 2]
        t0, t1, t2 = joints[j, 0, 3], joints[j, 1, 3], joints[j, 2, 3]
        tw[j, 3] += t1 * tw[j, 2] - t2 * tw[j, 1]
        tw[j, 4] += t2 * tw[j, 0] - t0 * tw[j, 2]
        tw[j, 5] += t0 * tw[j, 1] - t1 * tw[j, 0]
    out = np.zeros((n_seg, 6, 6 + n))
    for s in range(n_seg):
        for r in range(6):
            out[s, r, r] = 1.0
            for j in range(n):
                if affects[s, j] != 0.0:
                    out[s, r, 6 + j] = tw[j, r]
    return out


@numba.njit(**_JIT)
def _data_cost(dist, l_weights, t_weights, loss, scale, data_scale):  # pragma: no cover - compiled
    """``Problem.data_cost``: ``data_scale * sum_i w_i rho(d_i)`` (``solver.robust.robust_cost``)."""
    k = l_weights.shape[0]
    total = 0.0
    for i in range(dist.shape[0]):
        d = dist[i]
        if loss == 1:
            rho = d * d if d <= scale else 2.0 * scale * d - scale * scale
        elif loss == 2:
            u = d / scale
            rho = scale * scale * np.log1p(u * u)
        else:
            rho = d * d
        total += (l_weights[i] if i < k else t_weights[i - k]) * rho
    return data_scale * total


@numba.njit(**_JIT)
def _pair_cost(c, weights):  # pragma: no cover - compiled
    """``sum_i w_i |c_i|^2`` of the constraint residuals ``c`` (k, 3)."""
    total = 0.0
    for i in range(c.shape[0]):
        total += weights[i] * (c[i, 0] * c[i, 0] + c[i, 1] * c[i, 1] + c[i, 2] * c[i, 2])
    return total


@numba.njit(**_JIT)
def _exp_twist(x):  # pragma: no cover - compiled
    """``kinematics.se3._exp_se3_one`` of the root increment ``x`` (6,): the same formulas."""
    wx, wy, wz, vx, vy, vz = x[0], x[1], x[2], x[3], x[4], x[5]
    theta = np.sqrt(wx * wx + wy * wy + wz * wz)
    if theta < _SMALL_ANGLE:
        t2 = theta * theta
        a, b, c = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    else:
        s, t2 = np.sin(theta), theta * theta
        a, b, c = s / theta, (1.0 - np.cos(theta)) / t2, (theta - s) / (t2 * theta)
    q00, q11, q22 = -wz * wz - wy * wy, -wz * wz - wx * wx, -wy * wy - wx * wx
    q01, q02, q12 = wy * wx, wz * wx, wz * wy
    q10, q20, q21 = wx * wy, wx * wz, wy * wz
    out = np.zeros((4, 4))
    out[0, 0], out[0, 1], out[0, 2] = 1.0 + b * q00, -a * wz + b * q01, a * wy + b * q02
    out[1, 0], out[1, 1], out[1, 2] = a * wz + b * q10, 1.0 + b * q11, -a * wx + b * q12
    out[2, 0], out[2, 1], out[2, 2] = -a * wy + b * q20, a * wx + b * q21, 1.0 + b * q22
    out[0, 3] = (1.0 + c * q00) * vx + (-b * wz + c * q01) * vy + (b * wy + c * q02) * vz
    out[1, 3] = (b * wz + c * q10) * vx + (1.0 + c * q11) * vy + (-b * wx + c * q12) * vz
    out[2, 3] = (-b * wy + c * q20) * vx + (b * wx + c * q21) * vy + (1.0 + c * q22) * vz
    out[3, 3] = 1.0
    return out


@numba.njit((
    _F2, _F1,                                   # the pose: model2world (4, 4), theta (n,)
    _F1, _I1, _F3, _F3, _F2, _I1, _I1, _I1,     # the tree's forward kinematics (KinematicTree._fk_kernel_args)
    _F2, _F2, _F2,                              # joint axes (n, 3), joint twist v parts (n, 3), affects (S, n)
    _I1, _F2, _F2, _F2, _F1,                    # point-line rows
    _I1, _F2, _F2, _F1,                         # point targets
    _I1, _F2, _F2, _F2, _F1,                    # keypoint point-line rows (none: zero rows)
    _I1, _F2, _I1, _F2, _F1,                    # constraint pairs (side b -1: a world point)
    nt.int64, nt.float64, nt.float64,           # robust loss code, its scale, the data normalisation
    nt.int64, nt.float64, nt.float64,           # the keypoint rows' loss code, scale and normalisation
    nt.float64, nt.float64, nt.float64, nt.float64, nt.float64, nt.float64, nt.float64, nt.float64,
    nt.boolean, _F1, _F1,                       # clamp to the joint limits, lower, upper
), **_JIT)
def lm_step(m2w, theta, axis_scale, order, hat, hat2, q, pred, seg_pos, joint_pos, axes, twist_v, affects,
            l_segments, l_points, lines_n, lines_m, l_weights, t_segments, t_points, t_targets, t_weights,
            k_segments, k_points, k_lines_n, k_lines_m, k_weights,
            seg_a, pts_a, seg_b, pts_b, pair_weights, loss, scale, data_scale, k_loss, k_scale, k_data_scale,
            lam, damping_factor, min_damping, max_damping, max_step, pose_tolerance, cost_tolerance, diagonal_floor,
            clamp, lower, upper):  # pragma: no cover - compiled
    """One adaptive Levenberg-Marquardt step: ``solver.optimizer._step`` (adaptive damping, the
    relative constraint rows, no soft joint-limit rows) in one call.

    The keypoint rows are point-line rows with their own robust loss and normalisation
    (``Problem.keypoint_scale``): their normal equations and cost are added to the data rows'.

    At the pose: the normal equations of the data rows and the constraint pairs and the cost; then
    ``(H + lambda diag(H)) chi = g`` (diagonal floored at ``diagonal_floor`` times its largest
    entry), ``chi`` bounded to ``max_step``, the increment applied (clamped to the joint limits
    with ``clamp``) and the cost at the new pose; lambda grows by ``damping_factor`` until the cost
    does not rise, or past ``max_damping`` the step is given up.

    Returns:
        ``(model2world (4, 4), theta (n,), chi (D,), status, damping, cost, cost_after, rms,
        attempts, step_norm)``: the new pose (the old one when rejected), the increment (zeros when
        rejected), an index into :data:`STEP_STATUS`, the lambda for the next step, the costs before
        and after, the RMS data distance before the step (m; NaN without data), the linear solves tried
        and ``|chi|``.
    """
    n = theta.shape[0]
    dof = 6 + n
    seg, joints = _motions(m2w, theta, axis_scale, order, hat, hat2, q, pred, seg_pos, joint_pos)
    tmap = _twist_map(joints, axes, twist_v, affects)
    dist, hess, grad = data_normal_equations(seg, tmap, l_segments, l_points, lines_n, lines_m, l_weights,
                                             t_segments, t_points, t_targets, t_weights, loss, scale, data_scale)
    cost = _data_cost(dist, l_weights, t_weights, loss, scale, data_scale)
    no_t_segments = np.zeros(0, np.int64)
    no_t_points = np.zeros((0, 3))
    no_t_weights = np.zeros(0)
    if k_points.shape[0]:
        k_dist, k_hess, k_grad = data_normal_equations(seg, tmap, k_segments, k_points, k_lines_n, k_lines_m, k_weights,
                                                       no_t_segments, no_t_points, no_t_points, no_t_weights,
                                                       k_loss, k_scale, k_data_scale)
        hess += k_hess
        grad += k_grad
        cost += _data_cost(k_dist, k_weights, no_t_weights, k_loss, k_scale, k_data_scale)
    rms = np.nan
    if dist.shape[0]:
        acc = 0.0
        for i in range(dist.shape[0]):
            acc += dist[i] * dist[i]
        rms = np.sqrt(acc / dist.shape[0])
    if seg_a.shape[0]:
        c = pair_normal_equations(seg, tmap, seg_a, pts_a, seg_b, pts_b, pair_weights, hess, grad)
        cost += _pair_cost(c, pair_weights)
    top = -np.inf
    for i in range(dof):
        top = max(top, hess[i, i])
    floor = diagonal_floor * max(top, 1e-300)
    damp = np.empty(dof)
    attempts = 0
    new_m2w = m2w.copy()
    new_theta = theta.copy()
    while True:
        attempts += 1
        for i in range(dof):
            damp[i] = lam * max(hess[i, i], floor)
        chi, ok = damped_solve(hess, grad, damp, theta, lower, upper, clamp)
        if not ok:
            lam *= damping_factor
        else:
            norm = 0.0
            for i in range(dof):
                norm += chi[i] * chi[i]
            norm = np.sqrt(norm)
            if norm > max_step:
                f = max_step / norm
                norm = 0.0
                for i in range(dof):
                    chi[i] *= f
                    norm += chi[i] * chi[i]
                norm = np.sqrt(norm)
            inc = _exp_twist(chi[:6])
            for a in range(4):
                for b in range(4):
                    new_m2w[a, b] = (inc[a, 0] * m2w[0, b] + inc[a, 1] * m2w[1, b]) + (inc[a, 2] * m2w[2, b] + inc[a, 3] * m2w[3, b])
            for j in range(n):
                v = theta[j] + chi[6 + j]
                new_theta[j] = min(max(v, lower[j]), upper[j]) if clamp else v
            seg1, _ = _motions(new_m2w, new_theta, axis_scale, order, hat, hat2, q, pred, seg_pos, joint_pos)
            cost_after = _data_cost(data_distances(seg1, l_segments, l_points, lines_n, lines_m, t_segments, t_points,
                                                   t_targets), l_weights, t_weights, loss, scale, data_scale)
            if k_points.shape[0]:
                cost_after += _data_cost(data_distances(seg1, k_segments, k_points, k_lines_n, k_lines_m, no_t_segments,
                                                        no_t_points, no_t_points), k_weights, no_t_weights, k_loss,
                                         k_scale, k_data_scale)
            if seg_a.shape[0]:
                cost_after += _pair_cost(pair_residuals(seg1, seg_a, pts_a, seg_b, pts_b), pair_weights)
            down = max(lam / damping_factor, min_damping)
            if norm < pose_tolerance:
                # Below the threshold the cost comparison is round-off; take the step and stop.
                return new_m2w, new_theta, chi, 1, down, cost, cost_after, rms, attempts, norm
            if np.isfinite(cost_after) and cost_after <= cost:
                status = 2 if cost - cost_after <= cost_tolerance * cost else 0
                return new_m2w, new_theta, chi, status, down, cost, cost_after, rms, attempts, norm
            lam *= damping_factor
        if lam > max_damping:
            return m2w.copy(), theta.copy(), np.zeros(dof), 3, max_damping, cost, cost, rms, attempts, 0.0
