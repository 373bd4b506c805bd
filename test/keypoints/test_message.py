"""/<camera>/keypoints as geometry_msgs/PolygonStamped: conversion both ways and refusals naming the topic."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.bag import typestore
from constrained_mocap_ros.keypoints import KeypointError, keypoint_set
from constrained_mocap_ros.keypoints.message import (
    KEYPOINTS_MSGTYPE,
    keypoints_from_cdr,
    keypoints_from_msg,
    keypoints_to_cdr,
    keypoints_to_msg,
)
from constrained_mocap_ros.msgconv import header_stamp_ns

COCO = keypoint_set('coco17')


def two_people() -> np.ndarray:
    rng = np.random.default_rng(3)
    people = np.concatenate([rng.uniform(0, 600, (2, 17, 2)), rng.uniform(0.1, 1.0, (2, 17, 1))], axis=2)
    people[0, 4] = (np.nan, np.nan, 0.0)  # not found
    return people


def test_people_round_trip_through_cdr_with_stamp_and_frame():
    people = two_people()
    raw = keypoints_to_cdr(people, 1_700_000_000_123_456_789, 'cam2_optical')
    assert header_stamp_ns(raw) == 1_700_000_000_123_456_789  # the tracker's grouping reads it without decoding
    msg = typestore().deserialize_cdr(raw, KEYPOINTS_MSGTYPE)
    assert msg.header.frame_id == 'cam2_optical'
    assert len(msg.polygon.points) == 34
    back = keypoints_from_cdr(raw, COCO, topic='/cam2/keypoints')
    assert back.shape == (2, 17, 3)
    found = np.isfinite(people[..., 0])
    np.testing.assert_allclose(back[found], people[found], atol=1e-3)  # float32 px
    assert np.isnan(back[0, 4, :2]).all() and back[0, 4, 2] == 0.0


def test_openpose_style_zero_keypoints_are_not_found_and_empty_means_nobody():
    person = np.zeros((17, 3))
    person[0] = (100.0, 50.0, 0.8)
    back = keypoints_from_msg(keypoints_to_msg(person, 5, 'c'), COCO)
    assert back.shape == (1, 17, 3)
    assert np.isnan(back[0, 1:, :2]).all()
    assert keypoints_from_msg(keypoints_to_msg(np.zeros((0, 17, 3)), 5, 'c'), COCO).shape == (0, 17, 3)


def test_a_point_count_of_another_set_is_refused_naming_topic_and_set():
    msg = keypoints_to_msg(np.ones((33, 3)) * 0.5, 5, 'c')  # BlazePose-33 read as COCO-17
    with pytest.raises(KeypointError, match=r"/cam0/keypoints: 33 points is not a multiple of the 17 keypoints of keypoint set 'coco17'"):
        keypoints_from_msg(msg, COCO, topic='/cam0/keypoints')


def test_bad_confidence_and_found_keypoint_without_position_are_refused():
    msg = keypoints_to_msg(np.full((17, 3), 0.5), 5, 'c')
    msg.polygon.points[3].z = 1.5
    with pytest.raises(KeypointError, match=r"/k: point 3 \(person 0, keypoint left_ear\): confidence z = 1.5 is not in 0..1"):
        keypoints_from_msg(msg, COCO, topic='/k')
    msg.polygon.points[3].z = 0.7
    msg.polygon.points[5].x = float('nan')
    with pytest.raises(KeypointError, match=r'point 5 .*left_shoulder.*position .* is not finite but its confidence is 0.500'):
        keypoints_from_msg(msg, COCO, topic='/k')


def test_bytes_that_are_not_a_polygon_are_refused():
    with pytest.raises(KeypointError, match='/k: not a geometry_msgs/msg/PolygonStamped'):
        keypoints_from_cdr(b'\x00\x01\x00\x00\x01', COCO, topic='/k')
