"""The real-footage demo's pipeline (fetch, calibration import, ingest, init, track, report) on a
stand-in recording: the shipped Pose2Sim calibration with small generated videos of its sizes."""
from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import cv2
import pytest

from constrained_mocap_ros.tools.demo_real import DEMO_FOLDER, RealDemoError, fetch_demo_data, run_real_demo

from video_clips import write_video

CALIB = Path(__file__).resolve().parents[1] / 'camera' / 'data' / 'pose2sim_demo' / 'Calib.qca.txt'


@pytest.fixture
def recording(tmp_path) -> Path:
    """Pose2Sim's layout: the real calibration, 3-frame videos at the real sizes (two 1080 wide)."""
    data = tmp_path / 'Demo_SinglePerson'
    (data / 'calibration').mkdir(parents=True)
    (data / 'videos').mkdir()
    shutil.copy(CALIB, data / 'calibration' / 'Calib.qca.txt')
    for i, width in ((1, 1080), (2, 1080), (3, 1088), (4, 1088)):
        write_video(data / 'videos' / f'cam0{i}.mp4', 3, size=(width, 1920), fps=60.0)
    return data


def test_real_demo_writes_the_report(tmp_path, recording):
    out = tmp_path / 'out'
    report = run_real_demo(out, data_dir=recording, frames=3, init='manual', overrides=['workers=0', 'iterations=2'],
                           progress=lambda line: None)
    assert report == (out / 'report.html').resolve()
    summary = json.loads((out / 'report.json').read_text())
    assert summary['numbers']['frames'] == 3
    assert len(summary['numbers']['confidence']) == 3
    assert summary['settings'] == {'confidence_threshold': 0.1, 'pyramid_levels': 2, 'workers': 0, 'iterations': 2}
    assert set(summary['reprojection_px']) == {'cam01', 'cam02', 'cam03', 'cam04'}
    text = report.read_text()
    assert 'frames lost' in text and 'initial_pose.png' in text
    figures = summary['figures']
    assert len(figures['overlays']) == 3
    for name in [*figures['overlays'], figures['confidence'], figures['trajectories'], figures['initial']]:
        assert (out / name).is_file(), name
        assert name in text
    overlay = cv2.imread(str(out / figures['overlays'][0]))
    assert overlay.shape[1] >= 270 + 270 + 272 + 272  # every camera, tiles drawn 480 px high
    rig = (out / 'rig.yaml').read_text()
    assert 'width: 1080' in rig and 'width: 1088' in rig  # calibration fitted to the video sizes
    # The keypoint check ran BlazePose on the full-size videos; nobody is in these: said, not fatal.
    assert 'no file has a person' in summary['agreement']['error']
    assert 'Agreement with the keypoints' in text and 'Not computed' in text


def test_fetch_unzips_only_the_recording_once(tmp_path):
    calls = []

    def fake_download(requirement: str, dest: Path) -> None:
        calls.append(requirement)
        with zipfile.ZipFile(dest / 'pose2sim-0.10.49-py3-none-any.whl', 'w') as wheel:
            wheel.writestr(f'{DEMO_FOLDER}/videos/cam01.mp4', b'video')
            wheel.writestr('Pose2Sim/Demo_MultiPerson/videos/cam01.mp4', b'other')

    folder = fetch_demo_data(tmp_path / 'cache', download=fake_download, progress=lambda line: None)
    assert calls == ['pose2sim==0.10.49']
    assert (folder / 'videos' / 'cam01.mp4').read_bytes() == b'video'
    assert not (tmp_path / 'cache' / 'pose2sim' / 'Pose2Sim' / 'Demo_MultiPerson').exists()
    assert fetch_demo_data(tmp_path / 'cache', download=fake_download, progress=lambda line: None) == folder
    assert len(calls) == 1


def test_bad_data_folder_and_initialiser_are_named(tmp_path, recording):
    (recording / 'videos' / 'cam03.mp4').unlink()
    with pytest.raises(RealDemoError, match=r"missing \['videos/cam03.mp4'\]"):
        run_real_demo(tmp_path / 'o', data_dir=recording, progress=lambda line: None)
    with pytest.raises(RealDemoError, match="--init 'clicks': not available"):
        run_real_demo(tmp_path / 'o', data_dir=recording, init='clicks', progress=lambda line: None)


def test_auto_initialisation_without_a_person_says_so(tmp_path, recording):
    """The generated videos show no person: --init auto stops with the detector's finding, not a crash."""
    from constrained_mocap_ros.keypoints.errors import KeypointError

    # The default: BlazePose on the full-size videos first (a folder of JSON files), then the scaling.
    with pytest.raises(KeypointError, match='keypoint folder .*keypoints_video: no file has a person'):
        run_real_demo(tmp_path / 'o', data_dir=recording, init='auto', progress=lambda line: None)
    with pytest.raises(KeypointError, match='no usable keypoints'):
        run_real_demo(tmp_path / 'o2', data_dir=recording, init='auto', keypoints_from='bag', scale_subject=False,
                      progress=lambda line: None)
