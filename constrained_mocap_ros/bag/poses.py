"""Pose trajectories read back from bags: JointState + TFMessage (world -> segment frames).

The track command and the tracker node write ``/joint_states`` and ``/tf``; synthetic bags carry
``/ground_truth/joint_states`` and ``/ground_truth/tf``. Both have one JointState with every model
joint and one TFMessage with every segment frame per stamp, which this module pairs by stamp into
:class:`~constrained_mocap_ros.kinematics.Pose` records (the root motion from the root segment's
frame: ``model2world = frame_root`` with its origin offset removed).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model

from .errors import BagError

__all__ = ['pose_from_frames', 'read_pose_track']


def pose_from_frames(model: Model, root_frame: np.ndarray, names: list[str], positions: np.ndarray) -> Pose:
    """Pose from the root segment's frame (4x4, to world) and named joint positions (rad)."""
    m2w = np.array(root_frame, dtype=np.float64)
    m2w[:3, 3] = m2w[:3, 3] - m2w[:3, :3] @ model.tree.origins[0]
    theta = np.zeros(model.tree.n_joints)
    index = {n: i for i, n in enumerate(names)}
    for j, name in enumerate(model.joint_names):
        if name in index:
            theta[j] = float(positions[index[name]])
    return Pose(m2w, theta)


def read_pose_track(path: str | Path, model: Model, *, joint_topic: str, tf_topic: str) -> dict[int, Pose]:
    """All poses of a bag by stamp (ns): JointState and the root segment's TF at equal stamps.

    Raises:
        BagError: a topic is missing.
    """
    from .messages import joint_state_from_msg, tf_message_to_transforms
    from .reader import BagReader

    root = model.tree.segment_names[0]
    joints: dict[int, tuple[list[str], np.ndarray]] = {}
    roots: dict[int, np.ndarray] = {}
    with BagReader(path) as bag:
        for topic in (joint_topic, tf_topic):
            if topic not in bag.topics:
                msg = f'bag {path}: no topic {topic} (has: {sorted(bag.topics)})'
                raise BagError(msg)
        for item in bag.messages([joint_topic, tf_topic]):
            if item.topic == joint_topic:
                rec = joint_state_from_msg(item.msg, topic=joint_topic)
                joints[rec.stamp_ns] = (list(rec.names), np.asarray(rec.position))
            else:
                for tr in tf_message_to_transforms(item.msg):
                    if tr.child == root:
                        roots[tr.stamp_ns] = tr.child2parent
    out = {}
    for stamp in sorted(set(joints) & set(roots)):
        names, pos = joints[stamp]
        out[stamp] = pose_from_frames(model, roots[stamp], names, pos)
    return out
