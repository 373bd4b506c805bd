"""Rigid-body motions as twists: so(3)/se(3) hat and vee, exponential and logarithm maps, adjoint.

Twist convention (one for the whole package, as in the paper and ModernRobotics):
a twist is ``xi = [omega, v]`` in R^6, angular part first. Its matrix is
``xi^ = [[omega^, v], [0, 0]]``. A scaled twist ``theta * xi`` with ``|omega| = 1`` is a screw motion
of angle ``theta`` about the axis; a zero-pitch joint through point ``q`` with unit axis ``omega`` is
``xi = (omega, -omega x q)``.

Every function accepts a single element or a stack (leading batch dimensions) and is vectorised.
"""
from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = [
    'adjoint',
    'exp_se3',
    'exp_so3',
    'hat3',
    'hat6',
    'joint_twist',
    'log_se3',
    'log_so3',
    'transform_points',
    'vee3',
    'vee6',
]

FloatArray = npt.NDArray[np.float64]

# Below this rotation angle (rad) the series forms of the maps are used instead of the closed forms,
# whose sin(theta)/theta style quotients lose precision.
SMALL_ANGLE = 1e-8


def hat3(omega: npt.ArrayLike) -> FloatArray:
    """Skew-symmetric matrix of a 3-vector: ``hat3(a) @ b == cross(a, b)``.

    Args:
        omega: shape (..., 3).

    Returns:
        shape (..., 3, 3).
    """
    w = np.asarray(omega, dtype=np.float64)
    out = np.zeros((*w.shape[:-1], 3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def vee3(mat: npt.ArrayLike) -> FloatArray:
    """Inverse of :func:`hat3`: shape (..., 3, 3) -> (..., 3)."""
    m = np.asarray(mat, dtype=np.float64)
    return np.stack([m[..., 2, 1], m[..., 0, 2], m[..., 1, 0]], axis=-1)


def hat6(xi: npt.ArrayLike) -> FloatArray:
    """4x4 matrix of a twist ``[omega, v]``: shape (..., 6) -> (..., 4, 4)."""
    x = np.asarray(xi, dtype=np.float64)
    out = np.zeros((*x.shape[:-1], 4, 4))
    out[..., :3, :3] = hat3(x[..., :3])
    out[..., :3, 3] = x[..., 3:]
    return out


def vee6(mat: npt.ArrayLike) -> FloatArray:
    """Inverse of :func:`hat6`: shape (..., 4, 4) -> (..., 6) as ``[omega, v]``."""
    m = np.asarray(mat, dtype=np.float64)
    return np.concatenate([vee3(m[..., :3, :3]), m[..., :3, 3]], axis=-1)


def _sin_cos_coeffs(theta: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A = sin(t)/t, B = (1 - cos t)/t^2, C = (t - sin t)/t^3, with series near zero."""
    small = theta < SMALL_ANGLE
    t = np.where(small, 1.0, theta)
    t2 = t * t
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(t) / t)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(t)) / t2)
    c = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (t - np.sin(t)) / (t2 * t))
    return a, b, c


def exp_so3(omega_theta: npt.ArrayLike) -> FloatArray:
    """Rodrigues' formula: rotation matrix of the scaled axis ``omega * theta``.

    Args:
        omega_theta: shape (..., 3), rotation axis times angle (rad).

    Returns:
        shape (..., 3, 3).
    """
    w = np.asarray(omega_theta, dtype=np.float64)
    theta = np.linalg.norm(w, axis=-1)
    a, b, _ = _sin_cos_coeffs(theta)
    k = hat3(w)
    return np.eye(3) + a[..., None, None] * k + b[..., None, None] * (k @ k)


def log_so3(rot: npt.ArrayLike) -> FloatArray:
    """Scaled axis ``omega * theta`` (theta in [0, pi]) of a rotation matrix: (..., 3, 3) -> (..., 3)."""
    r = np.asarray(rot, dtype=np.float64)
    cos_t = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos_t)
    skew = vee3(r - np.swapaxes(r, -1, -2)) / 2.0  # sin(theta) * axis
    small = theta < 1e-6
    near_pi = theta > np.pi - 1e-4
    sin_t = np.sin(theta)
    with np.errstate(invalid='ignore', divide='ignore'):
        scale = np.where(small, 1.0 + theta**2 / 6.0, theta / np.where(sin_t == 0, 1.0, sin_t))
    out = skew * scale[..., None]
    if np.any(near_pi):
        # Near pi, sin(theta) ~ 0: read the axis off the symmetric part R + R^T = 2 cos I + 2 (1 - cos) a a^T.
        rr = r[near_pi]
        sym = (rr + np.swapaxes(rr, -1, -2)) / 2.0 - cos_t[near_pi][..., None, None] * np.eye(3)
        col = np.argmax(np.diagonal(sym, axis1=-2, axis2=-1), axis=-1)
        axis = np.take_along_axis(sym, col[..., None, None].repeat(3, -1), axis=-2)[..., 0, :]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        # Pick the sign consistent with the (small) skew part.
        sign = np.where(np.sum(axis * skew[near_pi], axis=-1) < 0, -1.0, 1.0)
        out[near_pi] = axis * (sign * theta[near_pi])[..., None]
    return out


def exp_se3(xi: npt.ArrayLike) -> FloatArray:
    """Exponential of a scaled twist ``theta * [omega, v]``: (..., 6) -> (..., 4, 4).

    For unit ``omega`` this is ``R = exp(theta omega^)``, ``t = (I - R)(omega x v) + omega omega^T v theta``
    (the paper's form); the implementation uses the equivalent ``t = V v`` with the left Jacobian ``V``,
    which also covers pure translations (``omega = 0``).
    """
    x = np.asarray(xi, dtype=np.float64)
    if x.shape == (6,):
        return _exp_se3_one(x)
    w, v = x[..., :3], x[..., 3:]
    theta = np.linalg.norm(w, axis=-1)
    a, b, c = _sin_cos_coeffs(theta)
    k = hat3(w)
    k2 = k @ k
    eye = np.eye(3)
    rot = eye + a[..., None, None] * k + b[..., None, None] * k2
    left_jac = eye + b[..., None, None] * k + c[..., None, None] * k2
    out = np.zeros((*x.shape[:-1], 4, 4))
    out[..., :3, :3] = rot
    out[..., :3, 3] = np.einsum('...ij,...j->...i', left_jac, v)
    out[..., 3, 3] = 1.0
    return out


def _exp_se3_one(x: FloatArray) -> FloatArray:
    """:func:`exp_se3` of one twist in scalar arithmetic (a pose increment; the batched form's
    dozen array operations cost more than the arithmetic): the same formulas, ``k @ k`` of
    ``k = hat(omega)`` written out entry by entry (~6 us a call against ~25 us with 3 x 3 arrays)."""
    wx, wy, wz, vx, vy, vz = x.tolist()
    theta = math.sqrt(wx * wx + wy * wy + wz * wz)
    if theta < SMALL_ANGLE:
        t2 = theta * theta
        a, b, c = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    else:
        s, t2 = math.sin(theta), theta * theta
        a, b, c = s / theta, (1.0 - math.cos(theta)) / t2, (theta - s) / (t2 * theta)
    # k2 = k @ k: the symmetric w w^T - |w|^2 I, each entry summed as the matrix product does.
    q00, q11, q22 = -wz * wz - wy * wy, -wz * wz - wx * wx, -wy * wy - wx * wx
    q01, q02, q12 = wy * wx, wz * wx, wz * wy
    q10, q20, q21 = wx * wy, wx * wz, wy * wz
    v0 = (1.0 + c * q00) * vx + (-b * wz + c * q01) * vy + (b * wy + c * q02) * vz
    v1 = (b * wz + c * q10) * vx + (1.0 + c * q11) * vy + (-b * wx + c * q12) * vz
    v2 = (-b * wy + c * q20) * vx + (b * wx + c * q21) * vy + (1.0 + c * q22) * vz
    return np.array([
        [1.0 + b * q00, -a * wz + b * q01, a * wy + b * q02, v0],
        [a * wz + b * q10, 1.0 + b * q11, -a * wx + b * q12, v1],
        [-a * wy + b * q20, a * wx + b * q21, 1.0 + b * q22, v2],
        [0.0, 0.0, 0.0, 1.0],
    ])


def log_se3(transform: npt.ArrayLike) -> FloatArray:
    """Scaled twist ``theta * [omega, v]`` of a rigid motion: (..., 4, 4) -> (..., 6)."""
    t = np.asarray(transform, dtype=np.float64)
    w = log_so3(t[..., :3, :3])
    theta = np.linalg.norm(w, axis=-1)
    k = hat3(w)
    small = theta < SMALL_ANGLE
    th = np.where(small, 1.0, theta)
    # Inverse left Jacobian: I - k/2 + (1/t^2)(1 - (t/2) cot(t/2)) k^2.
    with np.errstate(invalid='ignore', divide='ignore'):
        coef = np.where(small, 1.0 / 12.0, (1.0 - th / 2.0 / np.tan(th / 2.0)) / th**2)
    v_inv = np.eye(3) - 0.5 * k + coef[..., None, None] * (k @ k)
    v = np.einsum('...ij,...j->...i', v_inv, t[..., :3, 3])
    return np.concatenate([w, v], axis=-1)


def adjoint(transform: npt.ArrayLike) -> FloatArray:
    """Adjoint of a rigid motion acting on ``[omega, v]`` twists: (..., 4, 4) -> (..., 6, 6).

    ``Ad(g) xi`` is the twist ``g xi^ g^-1``: ``omega' = R omega``, ``v' = t^ R omega + R v``.
    """
    t = np.asarray(transform, dtype=np.float64)
    rot, trans = t[..., :3, :3], t[..., :3, 3]
    out = np.zeros((*t.shape[:-2], 6, 6))
    out[..., :3, :3] = rot
    out[..., 3:, 3:] = rot
    out[..., 3:, :3] = hat3(trans) @ rot
    return out


def joint_twist(axis: npt.ArrayLike, point: npt.ArrayLike) -> FloatArray:
    """Zero-pitch (revolute) joint twist ``(omega, -omega x q)`` for a unit axis through ``point``."""
    w = np.asarray(axis, dtype=np.float64)
    q = np.asarray(point, dtype=np.float64)
    return np.concatenate([w, -np.cross(w, q)], axis=-1)


def transform_points(transform: npt.ArrayLike, points: npt.ArrayLike) -> FloatArray:
    """Apply 4x4 rigid motion(s) to points: transform (..., 4, 4), points (..., 3) -> (..., 3)."""
    t = np.asarray(transform, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    return np.einsum('...ij,...j->...i', t[..., :3, :3], p) + t[..., :3, 3]
