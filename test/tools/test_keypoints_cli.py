"""``constrained-mocap keypoints detect``: OpenPose JSON per frame, arrays, overlays."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from constrained_mocap_ros import cli
from constrained_mocap_ros.keypoints.openpose import openpose_document

FRAME = Path(__file__).resolve().parents[1] / 'keypoints' / 'data' / 'demo_singleperson_cam01_frame000_544x960.jpg'


def _video(path: Path, frames: list[np.ndarray]) -> Path:
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), 60.0, (width, height))
    assert writer.isOpened()
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def test_detect_writes_openpose_json_per_frame_and_arrays(tmp_path: Path, capsys) -> None:
    person = cv2.imread(str(FRAME))
    video = _video(tmp_path / 'a.avi', [person, person, np.zeros_like(person)])
    out = tmp_path / 'out'
    status = cli.main(['keypoints', 'detect', '--video', f'cam07={video}', '--out', str(out),
                       '--npz', str(tmp_path / 'k.npz'), '--overlay-dir', str(tmp_path / 'png'),
                       '--overlay-frames', '1'])  # fmt: skip
    assert status == 0
    names = sorted(p.name for p in (out / 'cam07').iterdir())
    assert names == [f'cam07_{i:012d}_keypoints.json' for i in range(3)]
    first = json.loads((out / 'cam07' / names[0]).read_text(encoding='utf-8'))
    (person_json,) = first['people']
    values = np.array(person_json['pose_keypoints_2d']).reshape(33, 3)
    assert np.all((values[:, 0] > 0) & (values[:, 0] < person.shape[1]))
    assert np.all((values[:, 1] > 0) & (values[:, 1] < person.shape[0]))
    # The black frame has nobody in it.
    assert json.loads((out / 'cam07' / names[2]).read_text(encoding='utf-8'))['people'] == []
    arrays = np.load(tmp_path / 'k.npz')
    assert arrays['keypoints_cam07'].shape == (3, 33, 3)
    np.testing.assert_allclose(arrays['keypoints_cam07'][0], values, atol=1e-3)
    assert np.isnan(arrays['keypoints_cam07'][2, :, :2]).all()
    assert [p.name for p in (tmp_path / 'png').iterdir()] == ['cam07_000001.png']
    report = capsys.readouterr().out
    assert 'person detector runs 2' in report  # frame 0, then the lost black frame
    assert 'frames without a person 1' in report


def test_detect_names_a_malformed_video_argument(tmp_path: Path, capsys) -> None:
    assert cli.main(['keypoints', 'detect', '--video', 'cam01', '--out', str(tmp_path)]) == 1
    assert "--video 'cam01': expected CAM=PATH" in capsys.readouterr().err
    missing = tmp_path / 'nope.mp4'
    assert cli.main(['keypoints', 'detect', '--video', f'cam01={missing}', '--out', str(tmp_path)]) == 1
    assert f'file {missing} not found' in capsys.readouterr().err


def test_openpose_document_writes_zeros_for_keypoints_not_found() -> None:
    keypoints = np.array([[10.0, 20.0, 0.9], [np.nan, np.nan, 0.0]])
    frame = openpose_document(keypoints)
    assert frame['people'][0]['pose_keypoints_2d'] == [10.0, 20.0, 0.9, 0.0, 0.0, 0.0]
    assert openpose_document(np.full((2, 3), np.nan))['people'] == []
    json.dumps(frame, allow_nan=False)


def test_bench_writes_each_stage_per_scale(tmp_path: Path, capsys) -> None:
    person = cv2.imread(str(FRAME))
    video = _video(tmp_path / 'a.avi', [person, person])
    out = tmp_path / 'bench.json'
    assert cli.main(['keypoints', 'bench', '--video', f'c={video}', '--frames', '2',
                     '--scale', '1.0', '--scale', '0.5', '--json', str(out)]) == 0  # fmt: skip
    rows = json.loads(out.read_text(encoding='utf-8'))
    assert [row['image_wh'] for row in rows] == [[[544, 960]], [[272, 480]]]
    for row in rows:
        assert row['images'] == 2 and row['detector_runs_with_tracking'] == 1
        for stage in ('detector', 'landmarks', 'detect_tracking', 'detect_no_tracking'):
            assert row[f'{stage}_wall_ms'] > 0 and row[f'{stage}_cpu_ms'] > 0
    assert '544x960 (scale 1.0), 2 images' in capsys.readouterr().out


def test_detect_reads_the_frame_sets_of_a_bag(tmp_path: Path, capsys) -> None:
    from constrained_mocap_ros.bag.messages import image_to_msg
    from constrained_mocap_ros.bag.topics import image_topic
    from constrained_mocap_ros.bag.writer import BagWriter

    rgb = cv2.cvtColor(cv2.imread(str(FRAME)), cv2.COLOR_BGR2RGB)
    with BagWriter(tmp_path / 'bag') as bag:
        for index, stamp in enumerate((1_000_000_000, 1_010_000_000)):
            bag.write(image_topic('cam0'), image_to_msg(rgb, stamp, 'cam0_optical'), stamp)
            if index == 0:  # cam1 misses the second frame set
                bag.write(image_topic('cam1'), image_to_msg(rgb[:, ::-1].copy(), stamp, 'cam1_optical'), stamp)
    out = tmp_path / 'out'
    assert cli.main(['keypoints', 'detect', '--bag', str(tmp_path / 'bag'), '--out', str(out),
                     '--npz', str(tmp_path / 'k.npz')]) == 0  # fmt: skip
    assert sorted(p.name for p in (out / 'cam0').iterdir()) == [f'cam0_{i:012d}_keypoints.json' for i in range(2)]
    assert sorted(p.name for p in (out / 'cam1').iterdir()) == ['cam1_000000000000_keypoints.json']
    arrays = np.load(tmp_path / 'k.npz')
    cam0, cam1 = arrays['keypoints_cam0'], arrays['keypoints_cam1']
    assert cam0.shape == (2, 33, 3) and cam1.shape == (1, 33, 3)
    # cam1 sees the mirror image: the same person, mirrored u, but the subject's sides swap.
    width = rgb.shape[1]
    assert np.abs((width - 1 - cam1[0, 11, 0]) - cam0[0, 12, 0]) < 15
    assert 'cam1: 1 frames' in capsys.readouterr().out
