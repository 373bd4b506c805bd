"""Pose solvers: soft-constrained point-line / point-point Gauss-Newton-LM, explicit (hard) constraints,
and the planar pedal example (paper sections 2.3, 3.1, 3.2).

Pure numpy / scipy, no ROS. Increments follow :mod:`constrained_mocap_ros.kinematics`: ``chi`` is a
world-frame root twist ``[omega, v]`` followed by one angle per joint (6 + n numbers).

Public API::

    Correspondences(segments (P,), points (P,3), lines_n (P,3), lines_m (P,3), weights=None)
        .from_rays(segments, points, centers, directions, weights=None)   # m = c x n
    PointTargets(segments (P,), points (P,3), targets (P,3), weights=None)
    SolverConfig(...)                      # frozen; field names = YAML keys = ROS parameters
        .from_dict(mapping, where=...) / .to_dict()
    PoseSolver(model_or_tree, *, config=None, constraints=None)
        .solve(pose, correspondences=None, *, targets=None, constraint_weights=None,
               enabled_constraints=None, max_iterations=None) -> SolveResult
        .step(pose, correspondences=None, *, targets=None, constraint_weights=None,
              enabled_constraints=None, damping=None) -> (Pose, StepInfo)
        .constraint_distances_mm(pose) -> {set name: (k,) mm}
    solve(model_or_tree, pose, correspondences=None, *, targets=None, constraints=None,
          config=None, constraint_weights=None, enabled_constraints=None) -> SolveResult
    step(...) -> (Pose, StepInfo)          # same arguments as solve, plus damping
    solve_explicit(model_or_tree, pose, correspondences=None, *, targets=None, constraints=None,
                   config=None, enabled_constraints=None, respect_limits=True) -> SolveResult
    SolveResult(pose, converged, iterations, data_residual_rms, constraint_distances_mm, status,
                cost, n_data, n_dropped)
    SolverError(MocapError)

* :class:`PoseSolver` / :func:`solve` / :func:`step`: soft constraints (eq. 6, 18, 19 stacked).
* :func:`solve_explicit`: the constraints as equalities (feasible null-space LM), also an IK solver.
* :mod:`.rows`: the residual-row producers; :mod:`.optimizer`: assembly and damped solves;
  :mod:`.results`: what a step and a solve return;
  :mod:`.problems`: synthetic cameras and data; :mod:`.planar`: the section 3.1 example with its
  closed form.

Weights: every weight is a cost weight. Data weights are divided by their sum
(``data_normalization='mean'``), so a constraint set's weight ``w`` makes one pair at distance ``c``
cost ``w c^2`` against the weighted *mean* squared point-line distance, whatever the number of
correspondences.
"""
from __future__ import annotations

from .config import SolverConfig
from .data import Correspondences, PointTargets
from .errors import SolverError
from .explicit import solve_explicit
from .optimizer import PoseSolver, solve, step
from .results import SolveResult, StepInfo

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
