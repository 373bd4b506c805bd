"""``constrained-mocap eval``: frame sets given to the tracker but absent from the result count as lost."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from constrained_mocap_ros.bag import (
    GROUND_TRUTH_JOINT_STATES_TOPIC,
    GROUND_TRUTH_TF_TOPIC,
    BagWriter,
    image_to_msg,
    joint_state_to_msg,
    string_to_msg,
    tf_message_from_transforms,
)
from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.loader import load_model
from constrained_mocap_ros.report.html import metric_rows
from constrained_mocap_ros.eval.errors import EvalError
from constrained_mocap_ros.tools.eval import evaluate, expected_stamps, match_stamps, stamp_tolerance_ns
from constrained_mocap_ros.tools.eval import run as run_eval
from constrained_mocap_ros.bag.topics import DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, TF_TOPIC

T0 = 1_000_000_000
PERIOD = 10_000_000
FRAMES = 12
#: Frame without any camera image in the truth bag: the tracker never saw it, so it is not missing.
NO_IMAGES = 11
#: Frame with only cam1's image (a partial set): the tracker was given it.
PARTIAL = 3


@pytest.fixture(scope='module')
def model():
    return load_model('cyclist')


def _poses(model, rng: np.random.Generator) -> list[Pose]:
    base = model.initial_pose or model.tree.zero_pose()
    out = []
    for k in range(FRAMES):
        m2w = np.array(base.model2world, dtype=np.float64)
        m2w[:3, 3] += [0.01 * k, 0.0, 0.0]
        out.append(Pose(m2w, np.asarray(base.theta) + rng.normal(0, 0.01, model.tree.n_joints)))
    return out


def _write_poses(writer: BagWriter, model, joint_topic: str, tf_topic: str, stamp: int, pose: Pose) -> None:
    frames = model.tree.segment_frames(pose)
    writer.write(joint_topic, joint_state_to_msg(model.joint_names, pose.theta, stamp), stamp)
    writer.write(tf_topic, tf_message_from_transforms(
        {name: frames[i] for i, name in enumerate(model.tree.segment_names)}, parent='world', stamp_ns=stamp), stamp)


def write_truth(path: Path, model, poses: list[Pose]) -> None:
    rng = np.random.default_rng(5)
    with BagWriter(path) as writer:
        writer.write_description(T0 - 1, model_yaml=model.yaml_text)
        for k, pose in enumerate(poses):
            stamp = T0 + k * PERIOD
            for cam in ('cam0', 'cam1'):
                if k == NO_IMAGES or (k == PARTIAL and cam == 'cam0'):
                    continue
                image = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)
                writer.write(f'/{cam}/image_raw', image_to_msg(image, stamp, f'{cam}_optical'), stamp)
            _write_poses(writer, model, GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, stamp, pose)


def write_result(path: Path, model, poses: list[Pose], *, drop: set[int], lost: set[int],
                 diagnostics: bool = True, offsets: dict[int, int] | None = None) -> None:
    """A result bag as ``track`` writes it: the truth poses shifted by 5 mm, frames in ``drop`` left out
    (``diagnostics=False``: without the per-frame JSON, as the ROS pipeline recorded before it had one;
    ``offsets``: frame -> ns added to its stamp, as a software-synchronised set is stamped)."""
    with BagWriter(path) as writer:
        writer.write_description(T0 - 1, model_yaml=model.yaml_text)
        for k, pose in enumerate(poses):
            if k in drop:
                continue
            stamp = T0 + k * PERIOD + (offsets or {}).get(k, 0)
            m2w = np.array(pose.model2world)
            m2w[:3, 3] += [0.0, 0.005, 0.0]
            _write_poses(writer, model, JOINT_STATES_TOPIC, TF_TOPIC, stamp, Pose(m2w, pose.theta))
            if diagnostics:
                writer.write(DIAGNOSTICS_TOPIC, string_to_msg(json.dumps({'stamp_ns': stamp, 'lost': k in lost})), stamp)


def _args(result: Path, truth: Path, **kw) -> argparse.Namespace:
    return argparse.Namespace(result=str(result), truth=str(truth), out=kw.get('out'),
                              compare=kw.get('compare'), model=None, stamp_tolerance=kw.get('stamp_tolerance'))


def test_frames_missing_from_the_result_bag_count_as_lost(tmp_path: Path, model, capsys):
    poses = _poses(model, np.random.default_rng(2))
    truth = tmp_path / 'truth'
    write_truth(truth, model, poses)
    full, dropped = tmp_path / 'full', tmp_path / 'dropped'
    write_result(full, model, poses, drop=set(), lost={7})
    # Frames 1, PARTIAL and 9 had images: the tracker should have produced them. NO_IMAGES had
    # none: no result expected there.
    write_result(dropped, model, poses, drop={1, PARTIAL, 9, NO_IMAGES}, lost={7})

    assert expected_stamps(str(truth), {T0 + k * PERIOD: None for k in range(FRAMES)}) == {
        T0 + k * PERIOD for k in range(FRAMES) if k != NO_IMAGES}

    m = evaluate(_args(full, truth))
    assert m['frames'] == FRAMES and m['frames_missing'] == 0 and m['frames_lost'] == 1
    m = evaluate(_args(dropped, truth, compare=str(full), out=str(tmp_path / 'eval')))
    assert m['frames'] == FRAMES - 4
    assert m['frames_missing'] == 3
    assert m['frames_lost'] == 3 + 1  # missing plus the one the tracker reported lost
    assert m['compare']['frames_missing'] == 0 and m['compare']['frames_lost'] == 1
    # The accuracy numbers still cover the matched frames: the 5 mm shift of the root.
    assert m['mpjpe_mm'] == pytest.approx(5.0, abs=1e-6)
    stored = json.loads((tmp_path / 'eval' / 'metrics.json').read_text(encoding='utf-8'))
    assert stored['frames_missing'] == 3 and stored['frames_lost'] == 4

    # The command prints the counts (JSON on stdout) and names the missing stamps on stderr.
    capsys.readouterr()
    assert run_eval(_args(dropped, truth)) == 0
    out, err = capsys.readouterr()
    printed = json.loads(out)
    assert printed['frames_missing'] == 3 and printed['frames_lost'] == 4
    assert '3 of 11 frame sets' in err and str(T0 + PERIOD) in err and str(T0 + NO_IMAGES * PERIOD) not in err

    # The HTML report's table shows both counts with the values eval computed.
    rows = {key: (with_v, without_v) for key, _, with_v, without_v in metric_rows(m, circle_fit=True)}
    assert rows['frames_missing'] == (3, 0)
    assert rows['frames_lost'] == (4, 1)


def test_a_result_bag_without_per_frame_diagnostics_is_named_on_stderr(tmp_path: Path, model, capsys):
    poses = _poses(model, np.random.default_rng(4))
    truth, bare = tmp_path / 'truth', tmp_path / 'bare'
    write_truth(truth, model, poses)
    write_result(bare, model, poses, drop={NO_IMAGES}, lost={7}, diagnostics=False)
    capsys.readouterr()
    m = evaluate(_args(bare, truth))
    err = capsys.readouterr().err
    # Nothing says frame 7 was lost: it cannot be counted, and eval says so.
    assert m['frames_lost'] == 0 and m['frames_missing'] == 0
    assert f'11 of 11 result frames have no per-frame diagnostics on {DIAGNOSTICS_TOPIC}' in err


def test_result_frames_stamped_off_the_ground_truth_clock_match_the_nearest_truth_stamp(tmp_path: Path, model,
                                                                                        capsys):
    """A software-synchronised set carries its newest image's stamp, a few ms after the truth stamp."""
    poses = _poses(model, np.random.default_rng(6))
    truth, jittered = tmp_path / 'truth', tmp_path / 'jittered'
    write_truth(truth, model, poses)
    offsets = {k: (k % 4) * 1_000_000 for k in range(FRAMES)}  # 0..3 ms
    write_result(jittered, model, poses, drop={NO_IMAGES}, lost={5}, offsets=offsets)
    m = evaluate(_args(jittered, truth))  # default: half the 10 ms period
    assert m['frames'] == FRAMES - 1 and m['frames_missing'] == 0 and m['frames_lost'] == 1
    assert m['mpjpe_mm'] == pytest.approx(5.0, abs=1e-6)  # each frame against its own ground truth
    m = evaluate(_args(jittered, truth, stamp_tolerance=2.5))
    assert m['frames'] == 9 and m['frames_missing'] == 2  # frames 3 and 7 (3 ms off) no longer match
    assert '2 result frames have no ground-truth stamp within 2.5 ms' in capsys.readouterr().err
    assert evaluate(_args(jittered, truth, stamp_tolerance=0.0))['frames'] == 3  # the 0 ms ones
    all_off = tmp_path / 'all_off'
    write_result(all_off, model, poses, drop=set(), lost=set(), offsets={k: 1_000_000 for k in range(FRAMES)})
    with pytest.raises(EvalError, match='no frame stamp equal to a ground-truth stamp'):
        evaluate(_args(all_off, truth, stamp_tolerance=0.0))
    # One-to-one, nearest first: two result stamps near one truth stamp give one pair.
    assert match_stamps([102, 104, 111], [100, 110], 5) == {100: 102, 110: 111}
    assert match_stamps([100, 110], [100, 110], 0) == {100: 100, 110: 110}
    assert stamp_tolerance_ns([T0, T0 + PERIOD, T0 + 2 * PERIOD]) == PERIOD // 2


def test_a_truth_bag_without_ground_truth_is_refused_before_any_work(tmp_path: Path, model, monkeypatch):
    poses = _poses(model, np.random.default_rng(4))
    result = tmp_path / 'result'
    write_result(result, model, poses, drop=set(), lost=set())
    bare = tmp_path / 'bare'  # neither ground truth nor a model: the first complaint is the ground truth
    with BagWriter(bare) as writer:
        writer.write('/cam0/image_raw', image_to_msg(np.zeros((6, 8, 3), np.uint8), T0, 'cam0_optical'), T0)
    import constrained_mocap_ros.bag.poses as poses_module

    monkeypatch.setattr(poses_module, 'read_pose_track', lambda *a, **k: pytest.fail('eval read poses first'))
    with pytest.raises(EvalError, match=rf'--truth {bare} has no ground truth: topics '
                       f'{GROUND_TRUTH_JOINT_STATES_TOPIC}, {GROUND_TRUTH_TF_TOPIC} missing'):
        evaluate(_args(result, bare))
    # The other way round: a truth bag given as the result.
    truth = tmp_path / 'truth'
    write_truth(truth, model, poses)
    with pytest.raises(EvalError, match=rf'result bag {truth} has no tracking results: topics '
                       f'{JOINT_STATES_TOPIC}, {TF_TOPIC} missing'):
        evaluate(_args(truth, truth))


def test_eval_shows_its_stages_as_progress(tmp_path: Path, model, capsys):
    poses = _poses(model, np.random.default_rng(6))
    truth, result = tmp_path / 'truth', tmp_path / 'result'
    write_truth(truth, model, poses)
    write_result(result, model, poses, drop=set(), lost=set())
    args = _args(result, truth, out=str(tmp_path / 'eval'))
    args.no_progress = False
    assert run_eval(args) == 0
    err = capsys.readouterr().err
    assert 'eval: 100%' in err and '4/4' in err, err  # model, ground truth, result, plots
    args.no_progress = True
    args.out = None
    run_eval(args)
    assert '%|' not in capsys.readouterr().err  # no bar
