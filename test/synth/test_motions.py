"""Ground truth of the motions: constraints exact, motion present, seeded and deterministic."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.synth.errors import SynthError
from constrained_mocap_ros.synth.motions import CyclistScript, make_motion

TOLERANCE_M = 1e-4  # 0.1 mm


def test_cyclist_closed_chain_holds_and_the_crank_turns_at_the_cadence():
    motion = make_motion('cyclist', frames=12, rate_hz=100.0, seed=1, cadence_rpm=90.0)
    assert motion.max_constraint_violation() < TOLERANCE_M
    tree = motion.model.tree
    crank = tree.segment_index('crank')
    angles = []
    for pose in motion.poses:
        rot = tree.segment_transforms(pose)[crank][:3, :3]
        angles.append(np.arctan2(rot[0, 2], rot[0, 0]))  # rotation about the bottom-bracket axis y
    rate = np.diff(np.unwrap(angles)).mean() * 100.0
    # 90 rpm +-3 % seeded variation, forward pedalling (positive about +y).
    assert 0.96 * 3 * np.pi < rate < 1.04 * 3 * np.pi
    # The pedal trajectory stays on the crank circle (pedal_axle_on_bike exact).
    feet = np.array([tree.segment_frames(p)[tree.segment_index('foot_r')][:3, 3] for p in motion.poses])
    assert np.ptp(feet[:, 0]) > 0.05


def test_cyclist_stands_up_after_sitting():
    script = CyclistScript(start_standing_after_s=0.02, transition_s=0.05, stand_s=1.0)
    from constrained_mocap_ros.model import load_model
    from constrained_mocap_ros.synth.motions import cyclist_motion

    motion = cyclist_motion(load_model('cyclist'), 12, seed=0, script=script)
    assert motion.max_constraint_violation() < TOLERANCE_M
    assert motion.phases[0] == 'sitting' and motion.phases[-1] == 'standing'
    pelvis_z = [p.model2world[2, 3] for p in motion.poses]
    assert pelvis_z[-1] - pelvis_z[0] > 0.04  # standing = pelvis raised


def test_snowboarder_boot_stays_in_binding_while_hopping_and_turning():
    motion = make_motion('snowboard', frames=45, rate_hz=100.0, seed=2)
    assert motion.max_constraint_violation() < TOLERANCE_M
    tree = motion.model.tree
    board = tree.segment_index('board')
    frames = [tree.segment_frames(p)[board] for p in motion.poses]
    heights = np.array([f[2, 3] for f in frames])
    assert heights.max() - heights[0] > 0.1  # a hop
    yaw = np.unwrap([np.arctan2(f[1, 0], f[0, 0]) for f in frames])
    assert np.ptp(yaw) > 0.3  # a turn
    assert 'flight' in motion.phases and 'crouch' in motion.phases


def test_same_seed_same_motion_other_seed_other_motion():
    a = make_motion('snowboard', frames=3, seed=5)
    b = make_motion('snowboard', frames=3, seed=5)
    c = make_motion('snowboard', frames=3, seed=6)
    for pa, pb in zip(a.poses, b.poses):
        assert np.array_equal(pa.theta, pb.theta) and np.array_equal(pa.model2world, pb.model2world)
    assert not all(np.array_equal(pa.theta, pc.theta) for pa, pc in zip(a.poses, c.poses))


def test_pose_at_interpolates_between_frames():
    motion = make_motion('cyclist', frames=3, seed=0)
    st = motion.stamps_ns
    mid = motion.pose_at(int((st[0] + st[1]) // 2))
    assert np.allclose(mid.theta, (motion.poses[0].theta + motion.poses[1].theta) / 2)
    assert np.array_equal(motion.pose_at(int(st[-1]) + 10**9).theta, motion.poses[-1].theta)


def test_unknown_scene_and_bad_cadence_raise():
    with pytest.raises(SynthError, match='unknown'):
        make_motion('rowing', frames=2)
    with pytest.raises(SynthError, match='cadence'):
        make_motion('cyclist', frames=2, cadence_rpm=0.0)
