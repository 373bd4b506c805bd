"""Pose solvers: soft-constrained point-line / point-point Gauss-Newton-LM, explicit (hard) constraints,
and the planar pedal example (paper sections 2.3, 3.1, 3.2).

Pure numpy / scipy, no ROS. Increments follow :mod:`constrained_mocap_ros.kinematics`: ``chi`` is a
world-frame root twist ``[omega, v]`` followed by one angle per joint (6 + n numbers).

* :class:`PoseSolver` / :func:`solve` / :func:`step`: soft constraints (eq. 6, 18, 19 stacked).
* :func:`solve_explicit`: the constraints as equalities (null-space Gauss-Newton), also an IK solver.
* :mod:`.rows`: the residual-row producers; :mod:`.problems`: synthetic cameras and data;
  :mod:`.planar`: the section 3.1 example with its closed form.
"""
from __future__ import annotations

from .config import SolverConfig
from .data import Correspondences, PointTargets
from .errors import SolverError
from .explicit import solve_explicit
from .optimizer import PoseSolver, SolveResult, StepInfo, solve, step

__all__ = [
    'Correspondences',
    'PointTargets',
    'PoseSolver',
    'SolveResult',
    'SolverConfig',
    'SolverError',
    'StepInfo',
    'solve',
    'solve_explicit',
    'step',
]
