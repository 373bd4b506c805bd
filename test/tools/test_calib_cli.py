"""``constrained-mocap calib``: the verbs as a user runs them."""
from __future__ import annotations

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
