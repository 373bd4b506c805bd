"""Pose trajectories read back from bags: JointState + TFMessage (world -> segment frames).

The track command writes ``/joint_states`` and ``/tf``; synthetic bags carry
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

__all__ = ['pose_from_frames', 'read_diagnostics', 'read_frame_stamps', 'read_pose_track']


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
        EvalError: a topic is missing.
    """
    from constrained_mocap_ros.bag import BagReader, joint_state_from_msg, tf_message_to_transforms

    from .errors import EvalError

    root = model.tree.segment_names[0]
    joints: dict[int, tuple[list[str], np.ndarray]] = {}
    roots: dict[int, np.ndarray] = {}
    with BagReader(path) as bag:
        for topic in (joint_topic, tf_topic):
            if topic not in bag.topics:
                msg = f'bag {path}: no topic {topic} (has: {sorted(bag.topics)})'
                raise EvalError(msg)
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


def read_diagnostics(path: str | Path, topic: str) -> dict[int, dict]:
    """Per-frame diagnostics JSON (String messages) by their ``stamp_ns`` field."""
    import json

    from constrained_mocap_ros.bag import BagReader, string_from_msg

    out = {}
    with BagReader(path) as bag:
        if topic not in bag.topics:
            return out
        for item in bag.messages([topic]):
            d = json.loads(string_from_msg(item.msg))
            out[int(d.get('stamp_ns', item.stamp_ns))] = d
    return out


def read_frame_stamps(path: str | Path) -> set[int]:
    """Header stamps (ns) of every camera image in a bag: the frame sets a tracker is given.

    A stamp counts when at least one camera has an image at it (the tracker processes partial
    sets). Only the header stamp is read from each image's CDR bytes; nothing is decoded.

    Returns:
        The stamps; empty when the bag has no ``/<cam>/image_raw`` (or ``/compressed``) topic.
    """
    from constrained_mocap_ros.bag import BagReader, image_topic
    from constrained_mocap_ros.msgconv import MsgconvError, header_stamp_ns

    from .errors import EvalError

    stamps: set[int] = set()
    with BagReader(path) as bag:
        topics = bag.topics
        wanted = [t for name in bag.camera_names() for t in (image_topic(name), image_topic(name, compressed=True))
                  if t in topics]
        if not wanted:
            return stamps
        for item in bag.raw_messages(wanted):
            try:
                stamps.add(header_stamp_ns(item.data))
            except MsgconvError as err:
                msg = f'bag {path}: topic {item.topic}: image at {item.stamp_ns} ns has no readable header: {err}'
                raise EvalError(msg) from err
    return stamps
