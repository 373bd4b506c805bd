"""Keypoint inputs: sets, the detector registry, OpenPose JSON and the model maps."""
from __future__ import annotations

import json

import numpy as np
import pytest

from constrained_mocap_ros.keypoints import (
    KEYPOINT_SETS,
    KeypointDirectory,
    KeypointError,
    keypoint_set,
    load_keypoint_map,
    make_detector,
    parse_keypoint_map,
    read_openpose_json,
    set_for_count,
    write_keypoint_directory,
    write_openpose_json,
)
from constrained_mocap_ros.keypoints.detector import DETECTORS, KeypointDetector
from constrained_mocap_ros.model import load_model


def test_sets_have_their_detectors_sizes_and_mirror_pairs():
    assert {n: len(s) for n, s in KEYPOINT_SETS.items()} == {'coco17': 17, 'halpe26': 26, 'body25': 25, 'blazepose33': 33}
    coco = keypoint_set('coco17')
    assert coco.names[:3] == ('nose', 'left_eye', 'right_eye') and coco.names[-1] == 'right_ankle'
    assert len(coco.pairs) == 8
    assert keypoint_set('blazepose33').index('left_foot_index') == 31
    assert (keypoint_set('blazepose33').index('mouth_left'), keypoint_set('blazepose33').index('mouth_right')) in keypoint_set('blazepose33').pairs
    perm = coco.swap_permutation()
    assert coco.names[perm[coco.index('left_knee')]] == 'right_knee'
    assert perm[coco.index('nose')] == coco.index('nose')
    assert np.array_equal(perm[perm], np.arange(17))
    assert set_for_count(26).name == 'halpe26'
    with pytest.raises(KeypointError, match='18 keypoints'):
        set_for_count(18, where='f.json')
    with pytest.raises(KeypointError, match='unknown keypoint set'):
        keypoint_set('coco18')


class _FakeDetector:
    keypoint_set = 'coco17'

    def detect(self, rgb):
        return np.zeros((17, 3))


def test_detector_registry_loads_by_name_and_names_what_is_wrong(monkeypatch):
    assert isinstance(_FakeDetector(), KeypointDetector)
    monkeypatch.setitem(DETECTORS, 'fake', f'{__name__}:_FakeDetector')
    det = make_detector('fake')
    assert det.detect(np.zeros((4, 4, 3), np.uint8)).shape == (17, 3)
    with pytest.raises(KeypointError, match="unknown keypoint detector 'nope'"):
        make_detector('nope')
    monkeypatch.setitem(DETECTORS, 'broken', 'constrained_mocap_ros.keypoints.no_such_module:X')
    with pytest.raises(KeypointError, match="'broken'.*not available"):
        make_detector('broken')
    assert DETECTORS['blazepose'].endswith('blazepose:BlazePoseDetector')


def test_openpose_json_round_trip_and_missing_keypoints(tmp_path):
    rng = np.random.default_rng(0)
    people = np.concatenate([rng.uniform(0, 300, (2, 17, 2)), rng.uniform(0.1, 1, (2, 17, 1))], axis=2)
    people[0, 3] = np.nan
    path = tmp_path / 'cam0_json' / 'cam0_000004_keypoints.json'
    write_openpose_json(path, people)
    doc = json.loads(path.read_text())
    assert len(doc['people']) == 2 and len(doc['people'][0]['pose_keypoints_2d']) == 51
    assert doc['people'][0]['pose_keypoints_2d'][9:12] == [0.0, 0.0, 0.0]
    back = read_openpose_json(path)
    assert back.shape == (2, 17, 3)
    assert np.isnan(back[0, 3, :2]).all() and back[0, 3, 2] == 0
    ok = np.isfinite(people[..., 0])
    assert np.allclose(back[ok], people[ok], atol=1e-4)
    (tmp_path / 'empty.json').write_text('{"version": 1.3, "people": []}')
    assert read_openpose_json(tmp_path / 'empty.json').shape == (0, 0, 3)
    (tmp_path / 'bad.json').write_text('{"people": [{"pose_keypoints_2d": [1, 2]}]}')
    with pytest.raises(KeypointError, match=r'bad.json: people\[0\].pose_keypoints_2d: expected 3 K numbers'):
        read_openpose_json(tmp_path / 'bad.json')
    (tmp_path / 'nolist.json').write_text('{"persons": []}')
    with pytest.raises(KeypointError, match='nolist.json: people'):
        read_openpose_json(tmp_path / 'nolist.json')


def test_keypoint_directory_finds_camera_folders_and_frames(tmp_path):
    one = np.full((1, 26, 3), 5.0)
    write_keypoint_directory(tmp_path, {'cam0': {0: one, 2: one * 2}})
    # Pose2Sim style folder name and an OpenPose 12-digit frame number.
    write_openpose_json(tmp_path / 'cam1_json' / 'cam1_000000000001_keypoints.json', one * 3)
    kd = KeypointDirectory(tmp_path, ['cam0', 'cam1', 'cam2'])
    assert kd.keypoint_set.name == 'halpe26'
    assert sorted(kd.files['cam0']) == [0, 2]
    assert kd.people('cam0', 2)[0, 0, 0] == 10.0
    assert kd.people('cam1', 1)[0, 0, 0] == 15.0
    assert kd.people('cam0', 1).shape == (0, 26, 3)
    assert kd.people('cam2', 0).shape == (0, 26, 3)
    with pytest.raises(KeypointError, match='no JSON files'):
        KeypointDirectory(tmp_path, ['other'])


@pytest.mark.parametrize('name', ['human', 'cyclist', 'snowboarder'])
def test_shipped_models_map_every_keypoint_of_every_set(name):
    model = load_model(name)
    for set_name, kset in KEYPOINT_SETS.items():
        kmap = load_keypoint_map(model, set_name)
        assert kmap.names == kset.names, set_name
        world = kmap.world_points(model, model.tree.zero_pose())
        # In the reference pose: left keypoints on the left (y > 0), right ones mirrored.
        for a, b in kset.pairs:
            ra, rb = list(kmap.indices).index(a), list(kmap.indices).index(b)
            assert world[ra, 1] > 0 > world[rb, 1]
            assert np.allclose(world[ra] * [1, -1, 1], world[rb], atol=1e-3), kset.names[a]
    human = load_keypoint_map(load_model('human'), 'coco17')
    here = load_keypoint_map(model, 'coco17')
    assert np.allclose(human.points, here.points)
    knee = load_keypoint_map(model, 'coco17').names.index('left_knee')
    assert np.allclose(here.points[knee], model.tree.points[model.joint_names.index('knee_l')])


def test_keypoint_map_from_bag_model_text_and_separate_file(tmp_path):
    from constrained_mocap_ros.model import load_model_text

    model = load_model('cyclist')
    from_text = load_model_text(model.yaml_text, source='bag:/mocap/model')
    assert len(load_keypoint_map(from_text, 'coco17')) == 17  # the section travels in the resolved document
    path = tmp_path / 'map.yaml'
    path.write_text('keypoints:\n  - {name: left_knee, segment: shank_l, offset: [0.0, 0.0, 0.01]}\n'
                    '  - {name: left_heel, segment: foot_l}\n')
    kmap = load_keypoint_map(model, 'coco17', path=path)
    assert kmap.names == ('left_knee',)
    assert load_keypoint_map(model, 'halpe26', path=path).names == ('left_knee', 'left_heel')


@pytest.mark.parametrize(('section', 'message'), [
    ([{'name': 'left_knees', 'segment': 'shank_l'}], r"keypoints\[0\].name: unknown keypoint name 'left_knees'"),
    ([{'name': 'left_knee', 'segment': 'shin'}], r"keypoints\[0\].segment: model 'human' has no segment 'shin'"),
    ([{'name': 'left_knee', 'segment': 'shank_l', 'offset': [0, 1]}], r'keypoints\[0\].offset: expected 3 finite'),
    ([{'name': 'left_knee', 'segment': 'shank_l', 'point': [0, 0, 0]}], r'keypoints\[0\].point: unknown key'),
    ([{'name': 'left_knee', 'segment': 'shank_l'}, {'name': 'left_knee', 'segment': 'thigh_l'}], r'keypoints\[1\].name: .* twice'),
    ([{'name': 'left_heel', 'segment': 'foot_l'}], r'no keypoint of set coco17 is mapped'),
])
def test_bad_keypoint_sections_name_the_field(section, message):
    with pytest.raises(KeypointError, match=message):
        parse_keypoint_map(section, load_model('human'), 'coco17', source='m.yaml')


def test_model_loader_merges_and_checks_the_section(tmp_path):
    from constrained_mocap_ros.model import ModelError

    path = tmp_path / 'rower.yaml'
    path.write_text('include: human.yaml\nname: rower\nremove: {keypoints: [left_ear]}\n'
                    'keypoints:\n  - {name: nose, offset: [0.2, 0, 0.1]}\n')
    model = load_model(path)
    kmap = load_keypoint_map(model, 'coco17')
    assert len(kmap) == 16  # human's entries inherited, nose's offset replaced, left ear removed
    nose = kmap.names.index('nose')
    assert np.allclose(kmap.points[nose] - model.tree.origins[model.tree.segment_index('head')], [0.2, 0, 0.1])
    path.write_text('include: human.yaml\nname: rower\nkeypoints:\n  - {name: chin, segment: jaw}\n')
    with pytest.raises(ModelError, match=r'rower.yaml: keypoints\[0\].segment: unknown segment'):
        load_model(path)


def test_a_model_stored_without_keypoints_falls_back_to_the_shipped_one():
    import yaml

    from constrained_mocap_ros.model import load_model_text

    doc = yaml.safe_load(load_model('snowboarder').yaml_text)
    del doc['keypoints']
    old = load_model_text(yaml.safe_dump(doc), source='old bag:/mocap/model')
    assert len(load_keypoint_map(old, 'coco17')) == 17
    doc['name'] = 'unknown_model'
    with pytest.raises(KeypointError, match='no keypoints: section'):
        load_keypoint_map(load_model_text(yaml.safe_dump(doc), source='x'), 'coco17')


def test_detector_source_runs_one_detector_per_camera():
    from constrained_mocap_ros.keypoints.source import DetectorSource

    made = []

    class Counting(_FakeDetector):
        def __init__(self):
            made.append(self)
            self.images = 0

        def detect(self, rgb):
            self.images += 1
            return np.full((17, 3), 1.0)

    source = DetectorSource(Counting)
    image = np.zeros((4, 4, 3), np.uint8)
    for frame in range(3):
        for cam in ('a', 'b'):
            assert source.people(cam, frame, 0, image).shape == (1, 17, 3)
    assert source.people('a', 3, 0, None).shape == (0, 17, 3)
    assert [d.images for d in made] == [3, 3] and source.keypoint_set.name == 'coco17'
