"""Fault injection, bounded inputs (issue 17): hostile or absurd files are refused quickly and clearly.

Each case ran for tens of seconds to a MemoryError, or allocated gigabytes, before the fix; the time
bounds below are generous for a loaded machine but far below what the old code took.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from constrained_mocap_ros.bag.errors import BagError
from constrained_mocap_ros.bag.reader import BagReader
from constrained_mocap_ros.bag.writer import BagWriter
from constrained_mocap_ros.camera import Camera, look_at
from constrained_mocap_ros.camera.calibration import read_calibration
from constrained_mocap_ros.camera.errors import CameraError
from constrained_mocap_ros.camera.rig import load_rig
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.model import load_model, load_model_text
from constrained_mocap_ros.model.errors import ModelError
from constrained_mocap_ros.region import build_part_table, render_silhouette
from constrained_mocap_ros.region.config import TrackerConfig
from constrained_mocap_ros.region.errors import RegionError
from constrained_mocap_ros.region.silhouette import projected_bbox
from constrained_mocap_ros.safe_yaml import DEFAULT_LIMITS, parse_yaml

REFUSE_WITHIN_S = 3.0


def billion_laughs(key: str, levels: int = 9) -> str:
    """A < 1 kB YAML list under ``key`` whose aliases expand to 9**levels scalars."""
    items = ['lol'] * 9
    lines = [f'{key}:']
    for i in range(levels + 1):
        lines.append(f'  - &l{i} [' + ', '.join(items) + ']')
        items = [f'*l{i}'] * 9
    return '\n'.join(lines) + '\n'


def _refused_quickly(error: type[Exception], match: str, fn, *args, **kwargs) -> None:
    t0 = time.perf_counter()
    with pytest.raises(error, match=match):
        fn(*args, **kwargs)
    assert time.perf_counter() - t0 < REFUSE_WITHIN_S


def test_billion_laughs_in_a_model_description_is_refused(tmp_path: Path) -> None:
    path = tmp_path / 'laughs.yaml'
    path.write_text('include: human.yaml\n' + billion_laughs('description'))
    assert len(path.read_bytes()) < 1024
    _refused_quickly(ModelError, 'expands to more than', load_model, path)
    _refused_quickly(ModelError, 'expands to more than', load_model_text, path.read_text(), source='bag:/mocap/model')


def test_billion_laughs_in_a_bags_model_and_rig_is_refused(tmp_path: Path) -> None:
    from constrained_mocap_ros.pipeline.inputs import load_model_for_bag

    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.write_description(1, model_yaml=billion_laughs('description'),
                                 rig_yaml='name: x\n' + billion_laughs('cameras', 8))
    with BagReader(bag) as reader:
        _refused_quickly(BagError, 'expands to more than', reader.rig)
        _refused_quickly(MocapError, 'expands to more than', load_model_for_bag, reader, None)


def test_plain_anchors_and_aliases_still_load() -> None:
    assert parse_yaml('a: &x {b: 1}\nc: *x\n', 's') == {'a': {'b': 1}, 'c': {'b': 1}}


def test_oversized_model_file_is_refused_by_size(tmp_path: Path) -> None:
    path = tmp_path / 'huge.yaml'
    segment = '  - {name: s%d, parent: pelvis}\n'
    with path.open('w') as fh:
        fh.write('include: human.yaml\nsegments:\n')
        i = 0
        while fh.tell() <= DEFAULT_LIMITS.max_bytes:
            fh.write(''.join(segment % (i + k) for k in range(10_000)))
            i += 10_000
    _refused_quickly(ModelError, 'more than the limit', load_model, path)
    _refused_quickly(ModelError, 'more than the limit', load_model_text, 'x' * (DEFAULT_LIMITS.max_bytes + 1))


def test_a_model_with_too_many_segments_is_refused(tmp_path: Path) -> None:
    from constrained_mocap_ros.model.resolve import MAX_SECTION_ENTRIES

    path = tmp_path / 'many.yaml'
    path.write_text('include: human.yaml\nsegments:\n' + ''.join(
        f'  - {{name: s{i}, parent: pelvis}}\n' for i in range(MAX_SECTION_ENTRIES + 1)))
    _refused_quickly(ModelError, f'more than {MAX_SECTION_ENTRIES} entries', load_model, path)


@pytest.mark.parametrize('url', ['file:///dev/zero', '/dev/zero', 'file:///dev/urandom'])
def test_device_files_are_refused_without_reading(url: str) -> None:
    _refused_quickly(CameraError, 'not a regular file', read_calibration, url)
    _refused_quickly(CameraError, 'not a regular file', load_rig, url if '://' in url else Path(url))
    _refused_quickly(RegionError, 'not a regular file', TrackerConfig.from_yaml, '/dev/zero')


def test_a_fifo_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / 'cal.yaml'
    os.mkfifo(fifo)
    _refused_quickly(CameraError, 'not a regular file', read_calibration, f'file://{fifo}')
    _refused_quickly(ModelError, 'not found|not a regular file', load_model, fifo)


def test_a_model_including_a_device_or_directory_is_refused(tmp_path: Path) -> None:
    path = tmp_path / 'm.yaml'
    (tmp_path / 'dir.yaml').mkdir()
    path.write_text('include: dir.yaml\n')
    _refused_quickly(ModelError, 'not found|not a regular file', load_model, path)


@pytest.mark.parametrize('fx', [1e300, 1e12, 1e-300])
def test_absurd_focal_lengths_are_refused(fx: float) -> None:
    with pytest.raises(CameraError, match='focal length'):
        Camera('cam0', 640, 480, [[fx, 0, 319.5], [0, fx, 239.5], [0, 0, 1]])


def test_absurd_principal_point_is_refused() -> None:
    with pytest.raises(CameraError, match='principal point'):
        Camera('cam0', 640, 480, [[500, 0, 1e200], [0, 500, 239.5], [0, 0, 1]])


def test_absurd_intrinsics_in_a_calibration_file_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / 'cal.yaml'
    path.write_text(yaml.safe_dump({
        'image_width': 640, 'image_height': 480, 'camera_name': 'cam0',
        'camera_matrix': {'rows': 3, 'cols': 3, 'data': [1e300, 0, 319.5, 0, 1e300, 239.5, 0, 0, 1]},
        'distortion_model': 'plumb_bob',
        'distortion_coefficients': {'rows': 1, 'cols': 5, 'data': [0, 0, 0, 0, 0]},
    }))
    with pytest.raises(CameraError, match=f'{path}.*focal length'):
        read_calibration(path)


def test_a_camera_touching_the_subject_does_not_allocate_gigabytes() -> None:
    """A camera 2 µm from a part: its hull edges project millions of pixels long."""
    model = load_model('cyclist')
    table = build_part_table(model)
    pose = model.initial_pose or model.tree.zero_pose()
    wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
    lo, hi = int(table.offsets[0]), int(table.offsets[1])
    part = wv[lo:hi]
    centre = part.mean(axis=0)
    position = np.array([part[:, 0].min() - 2e-6, centre[1], centre[2]])
    camera = Camera('cam0', 640, 480, [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]],
                    camera2world=look_at(position, position + [1.0, 0.0, 0.0]))
    t0 = time.perf_counter()
    sil = render_silhouette(camera, table, wv)
    assert time.perf_counter() - t0 < REFUSE_WITHIN_S
    assert sil.points.shape[0] < 100_000
    assert 0 not in {int(p) for p in np.unique(sil.labels)}  # the touching part is not drawn
    bbox = projected_bbox(camera, table, wv)
    assert bbox is None or bbox[2] <= 640 and bbox[3] <= 480


def test_a_camera_inside_the_subject_is_named_in_the_reasons() -> None:
    from constrained_mocap_ros.region.camera_group import _not_in_view_reason

    model = load_model('cyclist')
    table = build_part_table(model)
    pose = model.initial_pose or model.tree.zero_pose()
    wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
    inside = wv.mean(axis=0)
    camera = Camera('cam0', 640, 480, [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]],
                    camera2world=look_at(inside, inside + [1.0, 0.0, 0.0]))
    assert 'camera inside or within' in _not_in_view_reason(camera, wv)
    far = Camera('cam1', 640, 480, [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]],
                 camera2world=look_at(inside + [0.0, 50.0, 0.0], inside + [0.0, 60.0, 0.0]))
    assert _not_in_view_reason(far, wv) == 'cam1: model not in view'


@pytest.mark.parametrize('size', ['1.0e+9', '1.0e+300'])
def test_a_huge_box_in_a_model_is_a_clear_error(tmp_path: Path, size: str) -> None:
    path = tmp_path / 'm.yaml'
    path.write_text(
        'include: human.yaml\n'
        'segments:\n'
        f'  - {{name: pelvis, shapes: [{{type: box, center: [0, 0, 0], size: [{size}, 0.2, 0.2]}}]}}\n')
    _refused_quickly(ModelError, 'size', load_model, path)


SAMPLE_BAG = Path(__file__).resolve().parents[2] / 'bags' / 'cyclist_lab4_sample'
#: Peak resident memory of `track` (the process and its camera workers) with a camera inside the
#: subject: ~0.25 GB measured; before the near plane the silhouette asked for 3-7 GiB per camera (and
#: the issue saw 127 GiB), and the camera was used with its broken silhouette.
INSIDE_RSS_BOUND_BYTES = 1.5 * 2**30


def _rig_with_a_camera_inside_the_subject(path: Path) -> None:
    """The sample bag's rig with cam0 at the centre of the cyclist's pelvis at the first ground-truth pose."""
    import dataclasses

    from constrained_mocap_ros.pipeline import resolve_tracking_inputs

    inputs = resolve_tracking_inputs(bag=SAMPLE_BAG, truth_init=True)
    table = build_part_table(inputs.model)
    wv = inputs.model.tree.transform_points(inputs.initial_pose, table.vertex_segment, table.vertices)
    inside = wv[int(table.offsets[0]):int(table.offsets[1])].mean(axis=0)
    cameras = list(inputs.rig.cameras)
    cameras[0] = cameras[0].replace(camera2world=look_at(inside, inside + [0.0, 1.0, 0.0]))
    path.write_text(dataclasses.replace(inputs.rig, cameras=tuple(cameras)).to_yaml())


def test_track_with_a_camera_inside_the_subject_names_it_in_bounded_memory(tmp_path: Path, run_python) -> None:
    import json

    from constrained_mocap_ros.bag.topics import DIAGNOSTICS_TOPIC
    from constrained_mocap_ros.eval import read_diagnostics

    rig = tmp_path / 'inside.yaml'
    _rig_with_a_camera_inside_the_subject(rig)
    out = tmp_path / 'out'
    # Peak RSS of the command and of its camera worker processes, printed by a wrapper.
    wrapper = ('import resource, runpy, sys\n'
               'sys.argv = ["constrained-mocap", *sys.argv[1:]]\n'
               'try:\n    runpy.run_module("constrained_mocap_ros", run_name="__main__")\n'
               'except SystemExit as e:\n    code = e.code\nelse:\n    code = 0\n'
               'kb = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n'
               'print("PEAK_RSS_KB", kb, file=sys.stderr)\nsys.exit(code)\n')
    done = run_python(['-c', wrapper, 'track', str(SAMPLE_BAG), '--rig', str(rig), '--out', str(out), '--max-frames', '3',
                       '--no-progress'], timeout=900)
    peak = int(done.stderr.split('PEAK_RSS_KB')[1].split()[0]) * 1024
    assert peak < INSIDE_RSS_BOUND_BYTES, f'peak RSS {peak / 2**30:.2f} GiB'
    assert json.loads(done.stdout)['frames'] == 3
    records = read_diagnostics(out, DIAGNOSTICS_TOPIC)
    assert len(records) == 3
    for record in records.values():
        assert 'cam0' not in record['cameras_used'] and record['cameras_used'] == ['cam1', 'cam2', 'cam3']
        assert any(r.startswith('cam0: camera inside or within 0.05 m of the model') for r in record['reasons'])


def test_a_camera_beside_the_subject_is_used() -> None:
    """A part passing beside the camera's image plane (not around the camera) does not drop the camera."""
    from constrained_mocap_ros.region.camera_group import _inside_reason

    model = load_model('cyclist')
    table = build_part_table(model)
    pose = model.initial_pose or model.tree.zero_pose()
    wv = model.tree.transform_points(pose, table.vertex_segment, table.vertices)
    centre = wv.mean(axis=0)
    # 1.5 m to the side of the subject, looking away from it along +x: the subject is beside/behind it.
    position = centre + [0.0, 1.5, 0.0]
    camera = Camera('cam0', 640, 480, [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]],
                    camera2world=look_at(position, position + [1.0, 0.0, 0.0]))
    assert _inside_reason(camera, table, wv) == ''
    lo, hi = int(table.offsets[0]), int(table.offsets[1])
    inside = wv[lo:hi].mean(axis=0)
    camera = Camera('cam0', 640, 480, [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]],
                    camera2world=look_at(inside, inside + [0.0, 1.0, 0.0]))
    assert 'camera inside or within' in _inside_reason(camera, table, wv)
