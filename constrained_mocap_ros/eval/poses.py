"""Result bags read back for evaluation: per-frame diagnostics and the frame stamps a tracker was given.

Pose trajectories (JointState + TFMessage pairs) are read by :mod:`constrained_mocap_ros.bag.poses`;
``read_pose_track`` and ``pose_from_frames`` are re-exported here for the callers of this module.
"""
from __future__ import annotations

from pathlib import Path

from constrained_mocap_ros.bag.poses import pose_from_frames, read_pose_track

__all__ = ['pose_from_frames', 'read_diagnostics', 'read_frame_stamps', 'read_pose_track']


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
