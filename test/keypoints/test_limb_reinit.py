"""Per-limb re-initialisation from keypoints (keypoints/limbs.py): limbs, the limb-only re-fit, and
a tracked arm that silhouettes alone keep wrong."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.keypoints import load_keypoint_map
from constrained_mocap_ros.keypoints.limbs import LimbWatch, limb_chains, refit_limb
from constrained_mocap_ros.keypoints.lines import keypoint_correspondences
from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model import load_model

FRAMES = 14


def _arm_off(model, pose, joint='shoulder_l_abd', deg=90.0):
    theta = pose.theta.copy()
    theta[model.joint_names.index(joint)] += np.radians(deg)
    return Pose(pose.model2world.copy(), theta)


def test_limbs_of_the_human_model_and_the_keypoints_they_move():
    model = load_model('human')
    kmap = load_keypoint_map(model, 'coco17')
    limbs = {limb.name: [kmap.names[r] for r in limb.rows] for limb in limb_chains(model, kmap)}
    assert limbs == {'head': ['nose', 'left_eye', 'right_eye', 'left_ear', 'right_ear'],
                     'upperarm_l': ['left_elbow', 'left_wrist'], 'upperarm_r': ['right_elbow', 'right_wrist'],
                     'thigh_l': ['left_knee', 'left_ankle'], 'thigh_r': ['right_knee', 'right_ankle']}
    watch = LimbWatch(model, kmap)
    assert [kmap.names[r] for r in watch.body.rows] == ['left_shoulder', 'right_shoulder', 'left_hip', 'right_hip']


def test_refit_moves_only_the_limb_onto_the_keypoint_rays():
    from constrained_mocap_ros.camera import load_rig

    model = load_model('human')
    kmap = load_keypoint_map(model, 'halpe26')
    cams = list(load_rig('lab4').scaled_to(320, 240))
    truth = model.initial_pose or model.tree.zero_pose()
    truth = Pose(truth.model2world.copy(), truth.theta.copy())
    truth.model2world[:3, 3] = [0.0, 0.0, 0.0]
    points = kmap.world_points(model, truth)
    people = {}
    for cam in cams:
        det = np.full((len(kmap.keypoint_set), 3), np.nan)
        det[kmap.indices, :2] = cam.project(points)
        det[kmap.indices, 2] = 1.0
        people[cam.name] = det
    rows = keypoint_correspondences(cams, people, kmap)
    full = np.full((len(kmap.keypoint_set), 3), np.nan)
    full[kmap.indices] = points
    arm = next(limb for limb in limb_chains(model, kmap) if limb.name == 'upperarm_l')
    wrong = _arm_off(model, truth)
    fitted = refit_limb(model, wrong, arm, rows, full, kmap)
    assert fitted is not None
    pose, before, after = fitted
    assert before > 0.3 and after < 0.01
    others = np.setdiff1d(np.arange(model.tree.n_joints), arm.joints)
    assert np.array_equal(pose.model2world, wrong.model2world) and np.array_equal(pose.theta[others], wrong.theta[others])
    elbow_wrist = [kmap.names.index('left_elbow'), kmap.names.index('left_wrist')]
    got = kmap.world_points(model, pose)[elbow_wrist]
    assert np.linalg.norm(got - points[elbow_wrist], axis=1).max() < 0.01
    # A re-fit that cannot bring the limb closer is refused.
    assert refit_limb(model, truth, arm, rows, full, kmap) is None


@pytest.fixture(scope='module')
def snowboard_bag(tmp_path_factory):
    from constrained_mocap_ros.synth.scene import synthesize

    path = tmp_path_factory.mktemp('limb') / 'bag'
    synthesize('snowboard', 'lab4', FRAMES, (320, 240), path, seed=5)
    return path


def test_an_arm_started_90_degrees_off_is_refitted_where_silhouettes_keep_it_wrong(snowboard_bag):
    """Keypoints only for re-initialisation (``keypoint_weight`` 0: no keypoint rows in the solve),
    left arm started 90 degrees abducted. With ``keypoint_limb_reinit_frames`` 0 the arm ended the
    take 0.36 m off with the pinned versions (2026-12-23: the silhouettes pull it near at first, then
    lose it) but 0.03-0.09 m with the floor versions; with the default (3 frames beyond 0.1 m) the
    arm is re-fitted to the keypoints where it was lost. With the chroma bins that follow the pixel
    scale (8 x 8 at this 320x240) the silhouettes alone end it 0.4 m off. With the contour spacing
    scaled by the square of the pixel scale (1.25 px here, 2026-12-24) the re-fit comes at frame 3
    and the arm stays within 0.011 m of the truth from then on; with 2.5 px the re-fit came at
    frame 5 and the silhouettes then pulled the arm (its densities forgotten, learnt afresh) from
    0.03 m up to 0.084 m."""
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.keypoints.feed import open_keypoint_feed
    from constrained_mocap_ros.pipeline import resolve_tracking_inputs
    from constrained_mocap_ros.region import Tracker, TrackerConfig

    inputs = resolve_tracking_inputs(model=None, rig=None, bag=str(snowboard_bag), initial_pose_file=None, truth_init=True)
    model, cams = inputs.model, list(inputs.cameras)
    with BagReader(snowboard_bag) as reader:
        frames = [(fs.stamp_ns, dict(fs.messages)) for fs in reader.iter_frame_sets(complete_only=False)]
    arm = [model.tree.segment_index(s) for s in ('forearm_l', 'hand_l')]  # elbow and wrist centres
    wrong = _arm_off(model, inputs.initial_pose)

    def run(reinit_frames):
        feed = open_keypoint_feed('simulated', model, cams, bag_path=str(snowboard_bag))
        cfg = TrackerConfig(workers=0, keypoint_weight=0.0, keypoint_limb_reinit_m=0.1,
                            keypoint_limb_reinit_frames=reinit_frames)
        tracker = Tracker(model, cams, cfg, wrong)
        errors, reasons = [], []
        try:
            for k, (stamp, images) in enumerate(frames):
                result = tracker.process(images, stamp, feed.rows(k, stamp, images, tracker.pose))
                feed.after(result, tracker)
                truth = feed.source.truth_at(stamp)
                d = model.tree.segment_frames(result.pose)[arm, :3, 3] - model.tree.segment_frames(truth)[arm, :3, 3]
                errors.append(float(np.linalg.norm(d, axis=1).max()))
                reasons += list(result.reasons)
        finally:
            tracker.close()
        return np.array(errors), feed.counters, dict(tracker.counters), reasons

    off, off_feed, off_counts, _ = run(0)
    on, on_feed, on_counts, reasons = run(3)
    assert off_feed['limb_reinitialisations'] == 0 == off_counts['limb_reinitialisations']
    assert on_counts['limb_reinitialisations'] == on_feed['limb_reinitialisations']
    prefix = 'limb upperarm_l re-fitted to the keypoints of frame '
    refits = [int(r[len(prefix):].split()[0]) for r in reasons if r.startswith(prefix)]
    # Whether the silhouettes alone lose the arm depends on the library versions (numpy, OpenCV: with
    # the floor versions they bring it back); where they end with it off, the re-fit must bring it back.
    if off[-3:].min() > 0.1:
        assert refits and refits[0] <= len(on) - 3, refits
        assert on[refits[0] + 1:].max() < 0.05  # back on the arm from the re-fit on, and staying
        assert on[-1] < 0.25 * off[-1]  # the take ends far nearer the truth than without re-fits
    assert on[-2:].max() < 0.05  # with re-fits the take ends with the arm on the truth
    assert off_feed['reinitialisations'] == on_feed['reinitialisations'] == 0  # no whole-body reset involved
