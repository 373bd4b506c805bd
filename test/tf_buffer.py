"""A small tf2 stand-in for the tests (tf2's Python types cannot be installed here).

* :class:`TfBuffer`: transforms by (parent, child) with their stamps; ``lookup(target, source,
  stamp)`` chains them through the tree as ``tf2_ros.Buffer.lookup_transform`` does (linear
  interpolation of translation, slerp of rotation between the two neighbouring stamps; a stamp
  outside a dynamic transform's time range is an extrapolation error; static transforms hold at
  any time).
* :func:`urdf_joints` and :func:`robot_state_transforms`: what robot_state_publisher publishes
  for a URDF and one JointState (moving joints on /tf, fixed ones on /tf_static), read straight
  from the URDF XML, independent of the package's kinematics.
"""
from __future__ import annotations

import bisect
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


class LookupError_(Exception):
    """A lookup tf2 would refuse: unknown frame, frames not connected, extrapolation."""


class UrdfJoint(NamedTuple):
    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray  # (4, 4) child-at-zero to parent
    axis: np.ndarray  # (3,)


def _matrix(rotation: Rotation, translation) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation.as_matrix()
    out[:3, 3] = translation
    return out


def urdf_joints(urdf: str) -> list[UrdfJoint]:
    """The joints of a URDF document (origin rpy as URDF defines it: fixed-axis roll, pitch, yaw)."""
    root = ET.fromstring(urdf)
    joints = []
    for joint in root.findall('joint'):
        origin = joint.find('origin')
        xyz = [float(v) for v in (origin.get('xyz', '0 0 0') if origin is not None else '0 0 0').split()]
        rpy = [float(v) for v in (origin.get('rpy', '0 0 0') if origin is not None else '0 0 0').split()]
        axis = joint.find('axis')
        joints.append(UrdfJoint(
            joint.get('name'), joint.get('type'), joint.find('parent').get('link'), joint.find('child').get('link'),
            _matrix(Rotation.from_euler('xyz', rpy), xyz),
            np.array([float(v) for v in (axis.get('xyz') if axis is not None else '1 0 0').split()]),
        ))
    return joints


def urdf_links(urdf: str) -> list[str]:
    return [link.get('name') for link in ET.fromstring(urdf).findall('link')]


def robot_state_transforms(joints: list[UrdfJoint], positions: dict[str, float]) -> tuple[dict, dict]:
    """``(moving, fixed)``: ``{(parent, child): child2parent (4, 4)}`` as robot_state_publisher computes them."""
    moving, fixed = {}, {}
    for joint in joints:
        if joint.kind == 'fixed':
            fixed[(joint.parent, joint.child)] = joint.origin
        else:
            angle = float(positions[joint.name])
            axis = joint.axis / np.linalg.norm(joint.axis)
            moving[(joint.parent, joint.child)] = joint.origin @ _matrix(Rotation.from_rotvec(axis * angle), (0, 0, 0))
    return moving, fixed


class TfBuffer:
    """Transforms of one tree; each child has one parent (a second parent is refused, see :meth:`add`)."""

    def __init__(self) -> None:
        self._parent: dict[str, str] = {}
        self._static: dict[str, np.ndarray] = {}
        self._dynamic: dict[str, tuple[list[int], list[np.ndarray]]] = {}

    @property
    def edges(self) -> set[tuple[str, str]]:
        """``(parent, child)`` of every transform added."""
        return {(parent, child) for child, parent in self._parent.items()}

    @property
    def frames(self) -> set[str]:
        return set(self._parent) | set(self._parent.values())

    def add(self, parent: str, child: str, child2parent: np.ndarray, stamp_ns: int, *, static: bool) -> None:
        """Add one transform.

        Raises:
            LookupError_: ``child`` already has another parent (tf2 would flip between them).
        """
        if self._parent.setdefault(child, parent) != parent:
            msg = f'frame {child} has two parents: {self._parent[child]} and {parent}'
            raise LookupError_(msg)
        if static:
            self._static[child] = np.asarray(child2parent, dtype=float)
            return
        stamps, poses = self._dynamic.setdefault(child, ([], []))
        k = bisect.bisect_left(stamps, stamp_ns)
        if k < len(stamps) and stamps[k] == stamp_ns:
            poses[k] = np.asarray(child2parent, dtype=float)
        else:
            stamps.insert(k, stamp_ns)
            poses.insert(k, np.asarray(child2parent, dtype=float))

    def add_all(self, transforms: Iterable, *, static: bool) -> None:
        """Add bag.StampedTransform records."""
        for tr in transforms:
            self.add(tr.parent, tr.child, tr.child2parent, tr.stamp_ns, static=static)

    def _to_parent(self, child: str, stamp_ns: int) -> np.ndarray:
        if child in self._static:
            return self._static[child]
        stamps, poses = self._dynamic[child]
        k = bisect.bisect_left(stamps, stamp_ns)
        if k < len(stamps) and stamps[k] == stamp_ns:
            return poses[k]
        if k == 0 or k == len(stamps):
            msg = f'{self._parent[child]} -> {child}: extrapolation to {stamp_ns} ns (has {stamps[0]}..{stamps[-1]})'
            raise LookupError_(msg)
        t0, t1 = stamps[k - 1], stamps[k]
        a = (stamp_ns - t0) / (t1 - t0)
        rot = Slerp([0.0, 1.0], Rotation.from_matrix([poses[k - 1][:3, :3], poses[k][:3, :3]]))([a])[0]
        return _matrix(rot, (1 - a) * poses[k - 1][:3, 3] + a * poses[k][:3, 3])

    def _chain(self, frame: str) -> list[str]:
        if frame not in self.frames:
            msg = f'unknown frame {frame!r}'
            raise LookupError_(msg)
        chain = [frame]
        while chain[-1] in self._parent:
            chain.append(self._parent[chain[-1]])
        return chain

    def lookup(self, target: str, source: str, stamp_ns: int) -> np.ndarray:
        """``source2target`` (4, 4) at ``stamp_ns``: maps points in ``source`` into ``target``."""
        up, down = self._chain(source), self._chain(target)
        common = next((f for f in up if f in down), None)
        if common is None:
            msg = f'{source} and {target} are not connected'
            raise LookupError_(msg)
        source2common = np.eye(4)
        for frame in up[:up.index(common)]:
            source2common = self._to_parent(frame, stamp_ns) @ source2common
        target2common = np.eye(4)
        for frame in down[:down.index(common)]:
            target2common = self._to_parent(frame, stamp_ns) @ target2common
        return np.linalg.inv(target2common) @ source2common


def parents_by_frame(edges: Iterable[tuple[str, str]]) -> dict[str, set[str]]:
    """``{child: {parents}}`` of ``(parent, child)`` edges."""
    out: dict[str, set[str]] = {}
    for parent, child in edges:
        out.setdefault(child, set()).add(parent)
    return out
