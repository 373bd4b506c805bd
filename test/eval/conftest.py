"""Fixture of the eval tests: a three-segment model of ellipsoids with one hand-bar constraint."""
from __future__ import annotations

import pytest

from constrained_mocap_ros.kinematics import Joint, KinematicTree
from constrained_mocap_ros.model.shapes import Ellipsoid, ellipsoid_mesh
from constrained_mocap_ros.model.types import ConstraintSet, Model, PointPair, Segment


@pytest.fixture
def model() -> Model:
    segments = (
        Segment('torso', None, (ellipsoid_mesh(Ellipsoid((0, 0, 1.0), (0.15, 0.1, 0.3))),)),
        Segment('upper_arm', 'torso', (ellipsoid_mesh(Ellipsoid((0.3, 0, 1.2), (0.15, 0.05, 0.05))),)),
        Segment('forearm', 'upper_arm', (ellipsoid_mesh(Ellipsoid((0.6, 0, 1.2), (0.15, 0.04, 0.04))),)),
    )
    joints = (
        Joint('shoulder_y', 1, (0, 1, 0), (0.15, 0, 1.2)),
        Joint('shoulder_z', 1, (0, 0, 1), (0.15, 0, 1.2)),
        Joint('elbow', 2, (0, 1, 0), (0.45, 0, 1.2)),
    )
    tree = KinematicTree([s.name for s in segments], [-1, 0, 1], joints)
    hand = ConstraintSet('hand_bar', 'point_world', 50.0, (PointPair(2, (0.75, 0, 1.2), -1, (0.75, 0, 1.2)),))
    return Model('testbot', 'test fixture', segments, tree, (hand,), tree.zero_pose())
