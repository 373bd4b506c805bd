"""``constrained-mocap calib``: the verbs as a user runs them."""
from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np

from constrained_mocap_ros.camera import load_rig, read_calibration
from constrained_mocap_ros.camera.formats import import_calibration
from constrained_mocap_ros.cli import main

QCA = Path(__file__).parents[1] / 'camera' / 'data' / 'pose2sim_demo' / 'Calib.qca.txt'


def test_import_writes_the_rig_and_one_ros_file_per_camera(tmp_path: Path, capsys) -> None:
    out = tmp_path / 'lab' / 'rig.yaml'
    image = tmp_path / 'cam03.png'
    cv2.imwrite(str(image), np.zeros((960, 544, 3), np.uint8))  # half size of the calibration
    status = main(['calib', 'import', str(QCA), '--format', 'qca', '--out', str(out),
                   '--video', f'cam03={image}', '--video-size', 'cam01=1080x1920', '--size-rule', 'cam01=crop',
                   '--rate', '60'])
    assert status == 0
    text = capsys.readouterr().out
    assert 'uniform scale 0.5' in text and 'cropped at offset (4, 0)' in text
    rig = load_rig(out)
    reference = import_calibration(QCA, 'qca')
    assert rig.camera('cam03').size == (544, 960)
    assert rig.camera('cam01').cx == reference.camera('cam01').cx - 4.0
    assert rig.camera('cam02') == reference.camera('cam02').replace(rate_hz=60.0)
    calib = read_calibration(tmp_path / 'lab' / 'rig_cameras' / 'cam02.yaml')
    np.testing.assert_array_equal(calib.K, reference.camera('cam02').K)


def test_import_refuses_a_size_that_is_not_a_scale(tmp_path: Path, capsys) -> None:
    status = main(['calib', 'import', str(QCA), '--format', 'qca', '--out', str(tmp_path / 'rig.yaml'),
                   '--video-size', 'cam01=1080x1920'])
    assert status == 1
    err = capsys.readouterr().err
    assert 'Calib.qca.txt' in err and "camera 'cam01'" in err and '--size-rule cam01=' in err
    assert not (tmp_path / 'rig.yaml').exists()
    assert main(['calib', 'import', str(tmp_path / 'missing.qca.txt'), '--format', 'qca']) == 1
    assert 'missing.qca.txt: no such file' in capsys.readouterr().err


def test_export_then_import_gives_the_same_rig(tmp_path: Path, capsys) -> None:
    assert main(['calib', 'import', str(QCA), '--format', 'qca', '--out', str(tmp_path / 'rig.yaml')]) == 0
    assert main(['calib', 'export', str(tmp_path / 'rig.yaml'), '--format', 'pose2sim', '--out', str(tmp_path / 'Calib.toml')]) == 0
    assert main(['calib', 'import', str(tmp_path / 'Calib.toml'), '--format', 'pose2sim', '--out', str(tmp_path / 'back.yaml')]) == 0
    a, b = load_rig(tmp_path / 'rig.yaml'), load_rig(tmp_path / 'back.yaml')
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.K, y.K)
        np.testing.assert_array_equal(x.D, y.D)
        np.testing.assert_allclose(x.camera2world, y.camera2world, atol=1e-12)
    assert main(['calib', 'export', 'lab4', '--format', 'ros', '--out', str(tmp_path / 'lab4_ros')]) == 0
    assert load_rig(tmp_path / 'lab4_ros' / 'rig.yaml').names == load_rig('lab4').names


def test_intrinsics_from_a_folder_of_rendered_images(tmp_path: Path, capsys) -> None:
    from calib_boards import BoardRenderer, random_board_poses

    from constrained_mocap_ros.camera import Camera
    from constrained_mocap_ros.camera.board import Board

    board = Board(8, 6, 0.03)
    truth = Camera(name='t', width=480, height=360, K=[[450.0, 0, 242.5], [0, 449.0, 176.0], [0, 0, 1]],
                   distortion_model='plumb_bob', D=[-0.2, 0.08, 0.001, -0.0008, 0.0])
    rng = np.random.default_rng(5)
    renderer = BoardRenderer(truth, board)
    folder = tmp_path / 'imgs'
    folder.mkdir()
    for i, pose in enumerate(random_board_poses(board, rng, 10, distance=(0.45, 0.8))):
        cv2.imwrite(str(folder / f'{i:02d}.png'), renderer.render(pose, rng=rng))
    cv2.imwrite(str(folder / 'zz_empty.png'), np.full((360, 480), 128, np.uint8))
    out = tmp_path / 'side_cam.yaml'
    assert main(['calib', 'intrinsics', str(folder), '--board', 'checkerboard:8x6:0.03', '--fix-k3', '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'found in 10 image(s), not found in 1 (zz_empty.png)' in text and 'reprojection RMS' in text
    calib = read_calibration(out)
    assert calib.camera_name == 'side_cam'
    assert abs(calib.K[0, 0] - 450.0) < 2.5 and abs(calib.K[0, 2] - 242.5) < 5.0  # accuracy: test_board_calibration
    cv2.imwrite(str(folder / 'big.png'), np.zeros((100, 100), np.uint8))
    assert main(['calib', 'intrinsics', str(folder), '--board', 'checkerboard:8x6:0.03', '--out', str(out)]) == 1
    assert 'big.png: image is 100x100, the first was 480x360' in capsys.readouterr().err


def test_extrinsics_from_rendered_board_images_of_a_synthetic_rig(tmp_path: Path, capsys) -> None:
    from calib_boards import BoardRenderer

    from constrained_mocap_ros.camera.board import Board

    truth = load_rig('lab4')
    board = Board(8, 5, 0.08)
    facing = [(1.0, 0.3), (0.3, 1.0), (-1.0, 0.3), (-0.3, -1.0), (0.6, -1.0)]  # horizontal directions the board faces
    renderers = {cam.name: BoardRenderer(cam, board) for cam in truth}
    items = {cam.name: [] for cam in truth}
    board2world = []
    rng = np.random.default_rng(9)
    for s, (fx, fy) in enumerate(facing):
        normal = np.array([fx, fy, 0.35]) / np.linalg.norm([fx, fy, 0.35])  # towards the cameras, a little up
        z = -normal
        x = np.cross([0.0, 0.0, 1.0], normal)
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        pose[:3, 3] = [0.0, 0.0, 1.0] - pose[:3, :3] @ np.array([3.5 * 0.08, 2 * 0.08, 0.0])
        board2world.append(pose)
        for cam in truth:
            path = tmp_path / f'{cam.name}_{s}.png'
            cv2.imwrite(str(path), renderers[cam.name].render(cam.world2camera @ pose, rng=rng))
            items[cam.name].append(str(path))
    start = tmp_path / 'start.yaml'
    start.write_text(load_rig('lab4').to_yaml())
    out = tmp_path / 'calibrated.yaml'
    args = ['calib', 'extrinsics', str(start), '--board', 'checkerboard:8x5:0.08', '--out', str(out), '--images']
    args += [f'{name}={",".join(paths)}' for name, paths in items.items()]
    assert main(args) == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert 'after bundle adjustment' in text and 'world frame: the board in snapshot' in text
    result = load_rig(out)
    for a in truth:
        for b in truth:
            est = np.linalg.norm(result.camera(a.name).center - result.camera(b.name).center)
            assert abs(est - np.linalg.norm(a.center - b.center)) < 0.02, (a.name, b.name)
    # the world is the anchor board, z pointing from it towards the cameras that see it
    anchor = int(re.search(r'the board in snapshot (\d+)', text).group(1))
    seeing = [c for c in truth if (c.world2camera @ board2world[anchor])[2, 2] > 0]
    assert len(seeing) >= 2
    assert all(result.camera(c.name).center[2] > 0 for c in seeing)
    capsys.readouterr()
    assert main(['calib', 'extrinsics', str(start), '--out', str(out)]) == 1
    assert 'give either --board with --images, or --points' in capsys.readouterr().err
    assert main(['calib', 'extrinsics', str(start), '--out', str(out), '--board', 'checkerboard:7x5:0.08',
                 '--images', f'cam0={items["cam0"][0]}']) == 1
    assert 'looks the same after a half turn' in capsys.readouterr().err


def test_check_writes_the_png_and_prints_per_view_errors(tmp_path: Path, capsys) -> None:
    rig = load_rig('lab4')
    items = []
    for cam in rig:
        path = tmp_path / f'{cam.name}.png'
        cv2.imwrite(str(path), np.full((cam.height, cam.width, 3), 90, np.uint8))
        items.append(f'{cam.name}={path}')
    point = np.array([0.1, 0.2, 1.2])
    pick = [f'{c.name}={u:.3f},{v:.3f}' for c in rig.cameras[:3] for u, v in [c.project(point[None])[0]]]
    out = tmp_path / 'check.png'
    assert main(['calib', 'check', 'lab4', '--images', *items, '--point', *pick, '--out', str(out), '--height', '240']) == 0
    text = capsys.readouterr().out
    assert 'P1: world [0.1, 0.2, 1.2] m' in text and 'cam0 0.0' in text and 'all points: RMS 0.00 px' in text
    sheet = cv2.imread(str(out))
    assert sheet.shape[1] == 4 * 320
    assert main(['calib', 'check', 'lab4', '--images', items[0], '--point', 'cam0=1,2', 'cam1=x', '--out', str(out)]) == 1
    assert 'expected CAM=U,V' in capsys.readouterr().err


def test_intrinsics_from_a_video_uses_every_step_th_frame(tmp_path: Path, capsys) -> None:
    from calib_boards import BoardRenderer, random_board_poses

    from constrained_mocap_ros.camera import Camera
    from constrained_mocap_ros.camera.board import Board

    board = Board(8, 5, 0.03)
    truth = Camera(name='t', width=320, height=240, K=[[300.0, 0, 161.5], [0, 300.0, 119.5], [0, 0, 1]],
                   distortion_model='plumb_bob', D=[-0.1, 0.02, 0.0, 0.0, 0.0])
    rng = np.random.default_rng(11)
    renderer = BoardRenderer(truth, board)
    video = tmp_path / 'board.avi'
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*'MJPG'), 30.0, truth.size)
    for pose in random_board_poses(board, rng, 16, distance=(0.4, 0.7)):
        writer.write(cv2.cvtColor(renderer.render(pose, rng=rng), cv2.COLOR_GRAY2BGR))
    writer.release()
    out = tmp_path / 'cam.yaml'
    assert main(['calib', 'intrinsics', str(video), '--board', 'checkerboard:8x5:0.03', '--step', '2',
                 '--fix-k3', '--out', str(out)]) == 0
    text = capsys.readouterr().out
    found = int(re.search(r'found in (\d+) image', text).group(1))
    missed = int(re.search(r'not found in (\d+)', text).group(1))
    assert found + missed == 8 and found >= 6, text  # frames 0, 2, ..., 14 of 16
    assert abs(read_calibration(out).K[0, 0] - 300.0) < 3.0
    assert main(['calib', 'intrinsics', str(tmp_path / 'nope.mp4'), '--board', 'checkerboard:8x5:0.03', '--out', str(out)]) == 1
    assert 'nope.mp4: no such file or directory' in capsys.readouterr().err


def test_extrinsics_from_surveyed_points(tmp_path: Path, capsys) -> None:
    import yaml

    from constrained_mocap_ros.camera import Rig

    truth = load_rig('lab4')
    rng = np.random.default_rng(12)
    world = {f'p{i}': [float(rng.uniform(-0.8, 0.8)), float(rng.uniform(-0.4, 0.4)), float(rng.uniform(0, 1.8))]
             for i in range(10)}
    pixels = {c.name: {n: [float(v) for v in c.project(np.array([p]))[0]] for n, p in world.items()} for c in truth}
    points = tmp_path / 'survey.yaml'
    points.write_text(yaml.safe_dump({'world': world, 'pixels': pixels}))
    start = tmp_path / 'start.yaml'
    start.write_text(Rig(name='lab4', cameras=tuple(c.replace(camera2world=np.eye(4)) for c in truth)).to_yaml())
    out = tmp_path / 'posed.yaml'
    assert main(['calib', 'extrinsics', str(start), '--points', str(points), '--out', str(out)]) == 0
    for cam in load_rig(out):
        np.testing.assert_allclose(cam.center, truth.camera(cam.name).center, atol=1e-4)
    pixels['cam1']['ghost'] = [1.0, 2.0]
    points.write_text(yaml.safe_dump({'world': world, 'pixels': pixels}))
    capsys.readouterr()
    assert main(['calib', 'extrinsics', str(start), '--points', str(points), '--out', str(out)]) == 1
    assert "survey.yaml: pixels.cam1 names point(s) ['ghost'] missing from world" in capsys.readouterr().err
