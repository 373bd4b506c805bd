"""Initial-pose files: the manual initialisation of the tracker (paper sec. 4), as YAML.

Format::

    model: cyclist              # optional; if present it must equal the model's name
    root:                       # model2world of the root segment
      position: [0.0, 0.0, 0.0] # m, world frame (REP 103, z up)
      rpy: [0.0, 0.0, 1.57]     # rad, roll/pitch/yaw about fixed x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)
      # quaternion_xyzw: [0, 0, 0.7071, 0.7071]   # alternative to rpy (ROS order)
    joints:                     # rad, by joint name; joints left out keep the model's initial pose
      knee_r: 0.6               # (or 0 if the model has none)
      hip_r_flex: -0.4

How to produce one: (1) start from ``constrained-mocap track BAG --save-initial-pose F`` which
writes the pose the run started from (the model's ``initial_pose``, or on a synthetic bag the first
ground-truth frame with ``--init-from-truth``) and edit the numbers; or (2) in code,
:func:`write_initial_pose` (model, pose) from any pose estimate, e.g. a hand-aligned overlay.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.kinematics.rotations import matrix_from_quaternion, matrix_from_rpy, rpy_from_matrix
from constrained_mocap_ros.model.types import Model
from constrained_mocap_ros.safe_yaml import parse_yaml, read_text_file

from .errors import RegionError

__all__ = ['parse_initial_pose', 'read_initial_pose', 'write_initial_pose']


def _vec(node: Any, n: int, where: str) -> np.ndarray:
    try:
        v = np.array(node, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise RegionError(f'{where}: expected {n} numbers, got {node!r}') from err
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise RegionError(f'{where}: expected {n} finite numbers, got {node!r}')
    return v


def parse_initial_pose(text: str, model: Model, *, source: str = '<string>') -> Pose:
    """Parse an initial-pose YAML document for ``model``.

    Raises:
        RegionError: malformed YAML, unknown joint or key, wrong model name (message names the
            file and field).
    """
    data = parse_yaml(text, source, error=RegionError)
    if not isinstance(data, dict):
        raise RegionError(f'{source}: an initial-pose file is a mapping, got {type(data).__name__}')
    unknown = set(data) - {'model', 'root', 'joints'}
    if unknown:
        raise RegionError(f'{source}: unknown keys {sorted(unknown)} (expected model, root, joints)')
    if 'model' in data and data['model'] != model.name:
        raise RegionError(f'{source}: model: file is for {data["model"]!r}, the tracked model is {model.name!r}')
    base = model.initial_pose or model.tree.zero_pose()
    m2w = np.array(base.model2world, dtype=np.float64)
    root = data.get('root') or {}
    if not isinstance(root, dict):
        raise RegionError(f'{source}: root: must be a mapping, got {root!r}')
    bad = set(root) - {'position', 'rpy', 'quaternion_xyzw'}
    if bad:
        raise RegionError(f'{source}: root: unknown keys {sorted(bad)}')
    if 'rpy' in root and 'quaternion_xyzw' in root:
        raise RegionError(f'{source}: root: give either rpy or quaternion_xyzw, not both')
    if 'position' in root:
        m2w[:3, 3] = _vec(root['position'], 3, f'{source}: root.position')
    if 'rpy' in root:
        m2w[:3, :3] = matrix_from_rpy(_vec(root['rpy'], 3, f'{source}: root.rpy'))
    if 'quaternion_xyzw' in root:
        q = _vec(root['quaternion_xyzw'], 4, f'{source}: root.quaternion_xyzw')
        if np.linalg.norm(q) < 1e-9:
            raise RegionError(f'{source}: root.quaternion_xyzw: zero quaternion')
        m2w[:3, :3] = matrix_from_quaternion(q)
    theta = np.array(base.theta, dtype=np.float64).copy()
    joints = data.get('joints') or {}
    if not isinstance(joints, dict):
        raise RegionError(f'{source}: joints: must be a mapping name -> angle (rad), got {joints!r}')
    names = list(model.joint_names)
    for name, value in joints.items():
        if name not in names:
            raise RegionError(f'{source}: joints.{name}: no such joint in model {model.name!r}')
        try:
            theta[names.index(name)] = float(value)
        except (TypeError, ValueError) as err:
            raise RegionError(f'{source}: joints.{name}: not a number: {value!r}') from err
    return Pose(m2w, theta)


def read_initial_pose(path: str | Path, model: Model) -> Pose:
    """Read an initial-pose file (see the module docstring)."""
    text = read_text_file(path, what='initial-pose file', error=RegionError)
    return parse_initial_pose(text, model, source=str(path))


def write_initial_pose(path: str | Path, model: Model, pose: Pose) -> None:
    """Write ``pose`` of ``model`` as an initial-pose file (rpy form)."""
    data = {
        'model': model.name,
        'root': {
            'position': [float(v) for v in pose.model2world[:3, 3]],
            'rpy': [float(v) for v in rpy_from_matrix(pose.model2world[:3, :3])],
        },
        'joints': {n: float(v) for n, v in zip(model.joint_names, pose.theta)},
    }
    Path(path).write_text(yaml.safe_dump(data, sort_keys=False), encoding='utf-8')
