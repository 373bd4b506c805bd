"""Geometry core: twists ([omega, v]), exponential maps, kinematic trees and their Jacobians."""
from __future__ import annotations

from .errors import KinematicsError
from .grubler import coincidence_rows, grubler_dof, numerical_rank, point_contact_freedom
from .se3 import (
    adjoint,
    exp_se3,
    exp_so3,
    hat3,
    hat6,
    joint_twist,
    log_se3,
    log_so3,
    transform_points,
    vee3,
    vee6,
)
from .rotations import (
    matrix_from_quaternion,
    matrix_from_rpy,
    matrix_taking_z_to,
    quaternion_from_matrix,
    rpy_from_matrix,
)
from .tree import Joint, KinematicTree, Pose

__all__ = [
    'Joint',
    'KinematicTree',
    'KinematicsError',
    'Pose',
    'adjoint',
    'coincidence_rows',
    'exp_se3',
    'exp_so3',
    'grubler_dof',
    'hat3',
    'hat6',
    'joint_twist',
    'log_se3',
    'log_so3',
    'matrix_from_quaternion',
    'matrix_from_rpy',
    'matrix_taking_z_to',
    'numerical_rank',
    'point_contact_freedom',
    'quaternion_from_matrix',
    'rpy_from_matrix',
    'transform_points',
    'vee3',
    'vee6',
]
