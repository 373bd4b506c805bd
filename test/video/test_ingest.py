"""Video / image-folder ingest: video-time stamps, resized calibration, clear errors, track reads it."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from constrained_mocap_ros.bag import BagReader
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.cli import main as cli_main
from constrained_mocap_ros.video import DEFAULT_START_NS, VideoError, ingest_videos, open_frames

from video_clips import FPS, SIZE, frame_index, write_folder, write_video


@pytest.fixture
def rig():
    return load_rig('lab4').scaled_to(*SIZE).subset(['cam0', 'cam1'])


@pytest.fixture
def rig_file(tmp_path, rig):
    path = tmp_path / 'rig.yaml'
    path.write_text(rig.to_yaml(), encoding='utf-8')
    return path


def image_stamps(bag_path: Path, cam: str) -> list[int]:
    with BagReader(bag_path) as bag:
        return [m.stamp_ns for m in bag.messages([f'/{cam}/image_raw'])]


def test_reader_gives_container_times_of_a_video(tmp_path):
    video = write_video(tmp_path / 'a.avi', 5)
    with open_frames(video) as reader:
        assert reader.info.kind == 'video'
        assert (reader.info.width, reader.info.height, reader.info.fps) == (*SIZE, FPS)
        frames = list(reader)
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    assert [f.time_ns for f in frames] == [0, 40_000_000, 80_000_000, 120_000_000, 160_000_000]
    assert reader.stamp_fallbacks == 0


def test_ingest_stamps_are_video_time_with_offsets(tmp_path, rig):
    videos = {'cam0': write_video(tmp_path / 'c0.avi', 6), 'cam1': write_video(tmp_path / 'c1.avi', 8)}
    out = tmp_path / 'bag'
    result = ingest_videos(videos, rig, out, offsets={'cam1': 2})
    assert result.frames == 6 and result.ended_by == 'cam0'
    expected = [DEFAULT_START_NS + k * 40_000_000 for k in range(6)]
    assert image_stamps(out, 'cam0') == expected
    assert image_stamps(out, 'cam1') == expected
    with BagReader(out) as bag:
        sets = list(bag.iter_frame_sets(['cam0', 'cam1']))
    assert [fs.stamp_ns for fs in sets] == expected
    # cam1's first ingested frame is frame 2 of its video: the offset aligned the sources.
    assert [frame_index(fs.messages['cam0']) for fs in sets] == [0, 1, 2, 3, 4, 5]
    assert [frame_index(fs.messages['cam1']) for fs in sets] == [2, 3, 4, 5, 6, 7]


def test_image_folder_is_stamped_index_over_fps(tmp_path, rig):
    folders = {'cam0': write_folder(tmp_path / 'f0', 4), 'cam1': write_folder(tmp_path / 'f1', 4)}
    out = tmp_path / 'bag'
    ingest_videos(folders, rig, out, fps=50.0, start_ns=0, frames=3)
    assert image_stamps(out, 'cam1') == [0, 20_000_000, 40_000_000]
    with BagReader(out) as bag:
        assert bag.rig().camera('cam1').rate_hz == 50.0


def test_camera_info_and_rig_follow_the_resize(tmp_path, rig):
    videos = {n: write_video(tmp_path / f'{n}.avi', 3) for n in rig.names}
    out = tmp_path / 'bag'
    ingest_videos(videos, rig, out, scale=0.5, compressed=True)
    with BagReader(out) as bag:
        stored = bag.rig()
        infos = {m.topic: m.msg for m in bag.messages(['/cam0/camera_info'])}
        sets = list(bag.iter_frame_sets())
    expected = rig.camera('cam0').resized(40, 30)
    info = infos['/cam0/camera_info']
    assert (info.width, info.height) == (40, 30)
    np.testing.assert_allclose(np.asarray(info.k).reshape(3, 3), expected.K)
    np.testing.assert_allclose(stored.camera('cam0').K, expected.K)
    assert stored.camera('cam0').rate_hz == FPS
    assert sets[0].messages['cam0'].shape == (30, 40, 3)


def test_wrong_size_names_camera_file_and_both_sizes(tmp_path, rig):
    videos = {'cam0': write_video(tmp_path / 'c0.avi', 3),
              'cam1': write_video(tmp_path / 'c1.avi', 3, size=(64, 48))}
    with pytest.raises(VideoError) as err:
        ingest_videos(videos, rig, tmp_path / 'bag')
    text = str(err.value)
    assert 'camera cam1' in text and str(videos['cam1']) in text and '64x48' in text and '80x60' in text
    assert not (tmp_path / 'bag').exists()


def test_missing_file_and_unknown_camera_are_clear_errors(tmp_path, rig, rig_file, capsys):
    video = write_video(tmp_path / 'c0.avi', 3)
    with pytest.raises(VideoError, match=r'camera cam1: video .*nope\.mp4.* does not exist'):
        ingest_videos({'cam0': video, 'cam1': tmp_path / 'nope.mp4'}, rig, tmp_path / 'bag')
    with pytest.raises(VideoError, match=r"camera\(s\) \['cam7'\] not in rig"):
        ingest_videos({'cam7': video}, rig, tmp_path / 'bag')
    with pytest.raises(VideoError, match='image folder .* needs a frame rate'):
        open_frames(write_folder(tmp_path / 'f', 2))
    code = cli_main(['ingest', '--video', f'cam0={tmp_path / "missing.avi"}', '--rig', str(rig_file),
                     '--out', str(tmp_path / 'bag2')])
    assert code == 1
    assert 'missing.avi' in capsys.readouterr().err


def test_cli_ingest_then_track_reads_the_bag(tmp_path, rig_file, capsys):
    videos = [f'cam{i}={write_video(tmp_path / f"c{i}.avi", 4)}' for i in range(2)]
    bag = tmp_path / 'bag'
    args = ['ingest', '--rig', str(rig_file), '--out', str(bag), '--json']
    for v in videos:
        args += ['--video', v]
    assert cli_main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['frames'] == 4 and summary['cameras']['cam0']['size'] == '80x60'
    from constrained_mocap_ros.tools.track import track_bag

    res = track_bag(argparse.Namespace(
        bag=str(bag), out=str(tmp_path / 'res'), model=None, rig=None, config=None, no_constraints=False,
        initial_pose=None, no_truth_init=False, save_initial_pose=None, max_frames=0, slop=5.0,
        set=['workers=0'], no_progress=True))
    assert res['frames'] == 4
    with BagReader(tmp_path / 'res') as result:
        stamps = [m.stamp_ns for m in result.messages(['/joint_states'])]
        assert result.rig().names == ['cam0', 'cam1']
    assert stamps == [DEFAULT_START_NS + k * 40_000_000 for k in range(4)]
