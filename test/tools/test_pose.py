"""pose init / pose preview on an ingested bag: the clicked landmark places the model, the preview
draws it with left and right told apart."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.cli import main as cli_main
from constrained_mocap_ros.model.loader import load_model
from constrained_mocap_ros.region import read_initial_pose
from constrained_mocap_ros.region.silhouette import build_part_table
from constrained_mocap_ros.video import ingest_videos

from video_clips import write_video

SIZE = (160, 120)
FLOOR_POINT = np.array([0.1, -0.2, 0.0])


@pytest.fixture
def rig():
    return load_rig('lab4').scaled_to(*SIZE).subset(['cam0', 'cam1', 'cam2'])


@pytest.fixture
def bag(tmp_path, rig):
    videos = {n: write_video(tmp_path / f'{n}.avi', 2, size=SIZE) for n in rig.names}
    out = tmp_path / 'bag'
    ingest_videos(videos, rig, out, model=load_model('human'))
    return out


def clicks(rig, point, cams=('cam0', 'cam1')) -> list[str]:
    out = []
    for name in cams:
        u, v = rig.camera(name).project(point.reshape(1, 3))[0]
        out += ['--point', f'{name}={u:.4f},{v:.4f}']
    return out


def test_pose_init_puts_the_floor_landmark_on_the_clicked_point(tmp_path, rig, bag, capsys):
    out = tmp_path / 'init.yaml'
    code = cli_main(['pose', 'init', str(bag), *clicks(rig, FLOOR_POINT), '--heading', '90',
                     '--joint', 'elbow_r=30', '--out', str(out)])
    assert code == 0
    assert 'reprojection' in capsys.readouterr().out
    model = load_model('human')
    pose = read_initial_pose(out, model)
    pelvis = model.tree.segment_frames(pose)[0][:3, 3]
    soles = build_part_table(model, include_gear=False).posed_vertices(model.tree.segment_transforms(pose))
    np.testing.assert_allclose(pelvis[:2], FLOOR_POINT[:2], atol=1e-4)
    assert soles[:, 2].min() == pytest.approx(FLOOR_POINT[2], abs=1e-4)
    forward = pose.model2world[:3, 0]
    np.testing.assert_allclose(forward, [0.0, 1.0, 0.0], atol=1e-9)  # 90 deg: facing world +y
    assert pose.theta[model.joint_names.index('elbow_r')] == pytest.approx(math.radians(30))


def test_pose_init_facing_a_camera(tmp_path, rig, bag):
    out = tmp_path / 'init.yaml'
    assert cli_main(['pose', 'init', str(bag), *clicks(rig, FLOOR_POINT), '--facing', 'cam2',
                     '--out', str(out)]) == 0
    pose = read_initial_pose(out, load_model('human'))
    towards = rig.camera('cam2').center[:2] - FLOOR_POINT[:2]
    forward = pose.model2world[:2, 0]
    assert np.dot(forward, towards) / np.linalg.norm(towards) == pytest.approx(1.0, abs=1e-9)


def _sides(png) -> tuple[int, int]:
    """Pixels tinted blue (left) and red (right) in a preview PNG."""
    bgr = cv2.imread(str(png)).astype(int)
    b, g, r = bgr[..., 0], bgr[..., 1], bgr[..., 2]
    return int(((b - r > 60) & (b - g > 30)).sum()), int(((r - b > 60) & (r - g > 60)).sum())


def test_preview_draws_the_model_with_left_and_right_colours(tmp_path, rig, bag):
    init = tmp_path / 'init.yaml'
    assert cli_main(['pose', 'init', str(bag), *clicks(rig, FLOOR_POINT), '--facing', 'cam0',
                     '--out', str(init)]) == 0
    bare, posed = tmp_path / 'bare.png', tmp_path / 'posed.png'
    assert cli_main(['pose', 'preview', str(bag), '--frame', '1', '--grid', '-1', '--out', str(bare)]) == 0
    assert cli_main(['pose', 'preview', str(bag), '--frame', '1', '--grid', '-1', '--initial-pose', str(init),
                     '--out', str(posed)]) == 0
    left, right = _sides(posed)
    bare_left, bare_right = _sides(bare)
    assert left > 200 and right > 200
    # The bare images (grey, no legend) have no such pixels.
    assert bare_left < 0.2 * left and bare_right < 0.2 * right


def test_pose_errors_name_the_problem(tmp_path, rig, bag, capsys):
    one = clicks(rig, FLOOR_POINT, cams=('cam0',))
    assert cli_main(['pose', 'init', str(bag), *one, '--heading', '0', '--out', str(tmp_path / 'i.yaml')]) == 1
    assert 'at least 2 views' in capsys.readouterr().err
    assert cli_main(['pose', 'init', str(bag), '--point', 'cam9=1,2', '--point', 'cam0=3,4', '--heading', '0',
                     '--out', str(tmp_path / 'i.yaml')]) == 1
    assert "['cam9'] not in the rig" in capsys.readouterr().err
    assert cli_main(['pose', 'preview', str(bag), '--frame', '5', '--out', str(tmp_path / 'p.png')]) == 1
    assert 'no frame set 5 (it has 2)' in capsys.readouterr().err
