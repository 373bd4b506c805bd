"""Calibration formats: round trips through every writable format, reference numbers, clear errors."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from constrained_mocap_ros.camera import Camera, CameraError, Rig, look_at
from constrained_mocap_ros.camera.formats import FORMATS, export_calibration, import_calibration

DATA = Path(__file__).parent / 'data' / 'pose2sim_demo'


def mixed_rig() -> Rig:
    """Three cameras, one per distortion model, around the origin."""
    k = [[812.5, 0.0, 330.25], [0.0, 811.0, 241.75], [0.0, 0.0, 1.0]]
    return Rig(name='mixed', cameras=(
        Camera(name='cam_a', width=640, height=480, K=k, distortion_model='plumb_bob',
               D=[-0.12, 0.08, 0.001, -0.0005, -0.01], camera2world=look_at((3.0, 0.5, 1.5), (0, 0, 1))),
        Camera(name='cam_b', width=800, height=600, K=k, distortion_model='rational_polynomial',
               D=[0.3, -0.2, 0.0004, -0.0002, 0.03, 0.4, -0.15, 0.04], camera2world=look_at((-2.0, 2.5, 2.0), (0, 0, 1))),
        Camera(name='cam_c', width=1280, height=960, K=[[360.0, 0, 640.5], [0, 359.5, 480.25], [0, 0, 1]],
               distortion_model='equidistant', D=[0.05, -0.02, 0.01, -0.003],
               camera2world=look_at((0.5, -3.5, 2.5), (0, 0, 1))),
    ))


def assert_same_rig(a: Rig, b: Rig, *, pose_atol: float = 1e-12) -> None:
    assert a.names == b.names
    for x, y in zip(a, b):
        assert x.size == y.size, x.name
        assert x.distortion_model == y.distortion_model, x.name
        np.testing.assert_array_equal(x.K, y.K)
        np.testing.assert_array_equal(x.D, y.D)
        np.testing.assert_allclose(x.camera2world, y.camera2world, atol=pose_atol)


@pytest.mark.parametrize(('fmt', 'out'), [
    ('pose2sim', 'Calib.toml'), ('anipose', 'calibration.toml'), ('opencv', 'calib.yml'),
    ('opencv', 'calib.xml'), ('ros', 'rig_dir'),
])
def test_every_writable_format_round_trips(tmp_path: Path, fmt: str, out: str) -> None:
    rig = mixed_rig()
    written = export_calibration(rig, tmp_path / out, fmt)
    assert all(p.is_file() for p in written)
    back = import_calibration(tmp_path / out, fmt)
    assert_same_rig(rig, back)
    # import -> export -> import is stable too
    export_calibration(back, tmp_path / f'again_{out}', fmt)
    assert_same_rig(back, import_calibration(tmp_path / f'again_{out}', fmt))


def test_qca_export_through_every_format_keeps_the_reference_numbers(tmp_path: Path) -> None:
    qca = import_calibration(DATA / 'Calib.qca.txt', 'qca')
    for fmt in sorted(f for f, spec in FORMATS.items() if spec.can_write):
        out = tmp_path / (fmt if fmt == 'ros' else f'{fmt}.{"yml" if fmt == "opencv" else "toml"}')
        export_calibration(qca, out, fmt)
        assert_same_rig(qca, import_calibration(out, fmt))


def test_pose2sim_file_written_by_pose2sim_reads_with_the_qca_extrinsics() -> None:
    ref = import_calibration(DATA / 'Calib_pose2sim.toml', 'pose2sim')
    qca = import_calibration(DATA / 'Calib.qca.txt', 'qca')
    assert ref.names == qca.names
    cam = ref.camera('cam01')
    np.testing.assert_array_equal(cam.K, [[1681.244873046875, 0.0, 532.97369384375],
                                          [0.0, 1681.075439453125, 948.137390140625], [0.0, 0.0, 1.0]])
    # the file's numbers (Pose2Sim divides the QCA distortion by 64; k3 absent = 0)
    np.testing.assert_array_equal(cam.D, [-0.000721609375, 0.002187234375, 9.5e-06, 1.078125e-05, 0.0])
    rot = cv2.Rodrigues(np.array([1.6882754799999993, 1.0483220499999997, -0.41955852000000016]))[0]
    np.testing.assert_allclose(cam.world2camera[:3, :3], rot, atol=1e-15)
    np.testing.assert_allclose(cam.world2camera[:3, 3], [0.3211048899999996, 0.9563320600000009, 2.8907130499999996])
    for a, b in zip(ref, qca):
        np.testing.assert_allclose(a.camera2world, b.camera2world, atol=1e-9)
        np.testing.assert_allclose(a.K, b.K, rtol=1e-12)


def test_length_unit_scales_translations_and_a_wrong_unit_is_refused(tmp_path: Path) -> None:
    rig = mixed_rig()
    mm = Rig(name='mm', cameras=tuple(
        c.replace(camera2world=np.vstack([np.hstack([c.camera2world[:3, :3], 1000 * c.camera2world[:3, 3:]]), [0, 0, 0, 1]]))
        for c in rig))
    export_calibration(mm, tmp_path / 'calibration.toml', 'anipose')
    with pytest.raises(CameraError, match=r'calibration\.toml.*probably not in m .*--length-unit mm'):
        import_calibration(tmp_path / 'calibration.toml', 'anipose')
    back = import_calibration(tmp_path / 'calibration.toml', 'anipose', length_unit='mm')
    assert_same_rig(rig, back, pose_atol=1e-9)
    with pytest.raises(CameraError, match=r'in mm by definition'):
        import_calibration(DATA / 'Calib.qca.txt', 'qca', length_unit='mm')


def test_bad_files_name_the_file_and_field(tmp_path: Path) -> None:
    text = (DATA / 'Calib_pose2sim.toml').read_text()
    broken = tmp_path / 'Calib.toml'
    broken.write_text(text.replace('matrix = [ [ 1673.729614265625', 'matrix_typo = [ [ 1673.729614265625', 1))
    with pytest.raises(CameraError, match=r"Calib\.toml: \[cam02\]: missing field 'matrix'"):
        import_calibration(broken, 'pose2sim')
    broken.write_text(text.replace('size = [ 1088.0, 1920.0]', 'size = [ 1088.5, 1920.0]', 1))
    with pytest.raises(CameraError, match=r'\[cam01\]\.size must be two positive whole numbers'):
        import_calibration(broken, 'pose2sim')
    broken.write_text('[cam01\nname = 1')
    with pytest.raises(CameraError, match=r'Calib\.toml: invalid TOML'):
        import_calibration(broken, 'pose2sim')
    with pytest.raises(CameraError, match=r'nothere\.toml: no such file'):
        import_calibration(tmp_path / 'nothere.toml', 'anipose')

    export_calibration(mixed_rig(), tmp_path / 'c.yml', 'opencv')
    yml = (tmp_path / 'c.yml').read_text().replace('width_cam_b', 'wdth_cam_b')
    (tmp_path / 'c.yml').write_text(yml)
    with pytest.raises(CameraError, match=r"c\.yml: missing or non-integer node 'width_cam_b'"):
        import_calibration(tmp_path / 'c.yml', 'opencv')
    with pytest.raises(CameraError, match=r'intri\.yml: its extrinsics file .*extri\.yml: no such file'):
        (tmp_path / 'intri.yml').write_text(yml)
        import_calibration(tmp_path / 'intri.yml', 'opencv')

    with pytest.raises(CameraError, match=r"'qca' is import-only"):
        export_calibration(mixed_rig(), tmp_path / 'x.qca.txt', 'qca')
    with pytest.raises(CameraError, match=r'must be a directory'):
        export_calibration(mixed_rig(), tmp_path / 'x.yaml', 'ros')
    with pytest.raises(CameraError, match=r'must end in \.yml, \.yaml or \.xml'):
        export_calibration(mixed_rig(), tmp_path / 'x.json', 'opencv')


def test_opencv_single_camera_file_and_ros_camera_files(tmp_path: Path) -> None:
    single = tmp_path / 'out_camera_data.yml'
    fs = cv2.FileStorage(str(single), cv2.FILE_STORAGE_WRITE)
    fs.write('image_width', 640)
    fs.write('image_height', 480)
    fs.write('camera_matrix', np.array([[500.0, 0, 319.5], [0, 501.0, 239.5], [0, 0, 1]]))
    fs.write('distortion_coefficients', np.array([[-0.1, 0.02, 0.0, 0.0, 0.0]]))
    fs.release()
    rig = import_calibration(single, 'opencv')
    assert rig.names == ['out_camera_data']
    assert rig.cameras[0].fx == 500.0 and rig.cameras[0].D.tolist() == [-0.1, 0.02, 0.0, 0.0, 0.0]
    np.testing.assert_array_equal(rig.cameras[0].camera2world, np.eye(4))

    export_calibration(mixed_rig(), tmp_path / 'ros', 'ros')
    (tmp_path / 'ros' / 'rig.yaml').unlink()
    intrinsics_only = import_calibration(tmp_path / 'ros', 'ros')
    assert intrinsics_only.names == ['cam_a', 'cam_b', 'cam_c']
    np.testing.assert_array_equal(intrinsics_only.camera('cam_b').K, mixed_rig().camera('cam_b').K)
    one = import_calibration(tmp_path / 'ros' / 'cam_c.yaml', 'ros')
    assert one.names == ['cam_c'] and one.cameras[0].distortion_model == 'equidistant'
