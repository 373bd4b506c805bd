"""Rotation conventions of the package, one function per pair of representations.

Everything is built on :class:`scipy.spatial.transform.Rotation`; these wrappers fix the two
conventions the package uses so that no caller has to remember them:

* roll-pitch-yaw (rad) means ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (URDF, REP 103), i.e. SciPy's
  extrinsic ``'xyz'`` Euler sequence; :func:`rpy_from_matrix` returns pitch in [-pi/2, pi/2];
* quaternions are ``(x, y, z, w)`` (ROS message order, SciPy's default scalar-last order).

Every function accepts one rotation or a stack (leading batch dimensions). Inputs are copied:
SciPy 1.11 (Ubuntu 24.04's) refuses read-only arrays such as the kinematic tree's cached
transforms. SciPy's ``spatial`` package is imported on the first call, not with this module:
it costs about a second, and most node processes (player, recorder, camera workers) never
convert a rotation.
"""
from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation as _RotationType


def _rotation() -> type[_RotationType]:
    from scipy.spatial.transform import Rotation

    return Rotation

__all__ = [
    'matrix_from_quaternion',
    'matrix_from_rpy',
    'matrix_taking_z_to',
    'quaternion_from_matrix',
    'rpy_from_matrix',
]

FloatArray = npt.NDArray[np.float64]


def matrix_from_rpy(rpy: npt.ArrayLike) -> FloatArray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` of roll-pitch-yaw angles.

    Args:
        rpy: shape (..., 3), ``(roll, pitch, yaw)`` in rad.

    Returns:
        shape (..., 3, 3).
    """
    rpy = np.array(rpy, dtype=np.float64)
    return _rotation().from_euler('xyz', rpy.reshape(-1, 3)).as_matrix().reshape(*rpy.shape[:-1], 3, 3)


def rpy_from_matrix(rot: npt.ArrayLike) -> FloatArray:
    """Inverse of :func:`matrix_from_rpy` (pitch in [-pi/2, pi/2]; yaw 0 at pitch = +-pi/2).

    Args:
        rot: shape (..., 3, 3), rotation matrices.

    Returns:
        shape (..., 3), ``(roll, pitch, yaw)`` in rad.
    """
    rot = np.array(rot, dtype=np.float64)
    with warnings.catch_warnings():
        # At pitch +-pi/2 only roll - yaw (or roll + yaw) is determined; SciPy then sets yaw to 0
        # and warns. That is a valid answer (e.g. a URDF cylinder along x), not a problem to report.
        warnings.filterwarnings('ignore', message='Gimbal lock detected', category=UserWarning)
        flat = _rotation().from_matrix(rot.reshape(-1, 3, 3)).as_euler('xyz')
    return flat.reshape(*rot.shape[:-2], 3)


def matrix_from_quaternion(xyzw: npt.ArrayLike) -> FloatArray:
    """Rotation matrix of a quaternion, normalised here.

    Args:
        xyzw: shape (..., 4), ``(x, y, z, w)`` (ROS order).

    Returns:
        shape (..., 3, 3).
    """
    xyzw = np.array(xyzw, dtype=np.float64)
    return _rotation().from_quat(xyzw.reshape(-1, 4)).as_matrix().reshape(*xyzw.shape[:-1], 3, 3)


def quaternion_from_matrix(rot: npt.ArrayLike) -> FloatArray:
    """Unit quaternion of a rotation matrix, with ``w >= 0``.

    Args:
        rot: shape (..., 3, 3), rotation matrices.

    Returns:
        shape (..., 4), ``(x, y, z, w)`` (ROS order).
    """
    rot = np.array(rot, dtype=np.float64)
    quat = _rotation().from_matrix(rot.reshape(-1, 3, 3)).as_quat(canonical=True)
    return quat.reshape(*rot.shape[:-2], 4)


def matrix_taking_z_to(direction: npt.ArrayLike) -> FloatArray:
    """The smallest rotation that takes ``+z`` onto ``direction``.

    Args:
        direction: shape (3,), any non-zero length.

    Returns:
        shape (3, 3); a half turn about x when ``direction`` is ``-z``.
    """
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s, c = float(np.linalg.norm(axis)), float(np.dot(z, d))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return _rotation().from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()
