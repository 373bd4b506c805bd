"""Fault injection, reading outside where a URL points (issue 17): package:// and include stay inside."""
from __future__ import annotations

from pathlib import Path

import pytest

from constrained_mocap_ros.bag.reader import BagReader
from constrained_mocap_ros.bag.writer import BagWriter
from constrained_mocap_ros.camera.calibration import read_calibration
from constrained_mocap_ros.camera.errors import CameraError
from constrained_mocap_ros.camera.resources import resolve_url
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.model import load_model, load_model_text
from constrained_mocap_ros.model.errors import ModelError
from constrained_mocap_ros.pipeline.inputs import load_model_for_bag

SECRET = 'SECRET-LINE-do-not-echo: root:x:0:0:root:/root:/bin/bash\n'


@pytest.mark.parametrize('url', [
    'package://constrained_mocap_ros/../../../../../../../../etc/passwd',
    'package://constrained_mocap_ros/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd',
    'package://constrained_mocap_ros/config/../../../../../../../../etc/passwd',
    'package://constrained_mocap_ros//etc/passwd',
])
def test_package_url_cannot_climb_out_of_the_package(url: str) -> None:
    with pytest.raises(CameraError, match='outside the package directory|not found'):
        resolve_url(url)
    with pytest.raises(CameraError) as info:
        read_calibration(url)
    assert 'root:' not in str(info.value)


def test_package_url_inside_the_package_still_resolves() -> None:
    path = resolve_url('package://constrained_mocap_ros/config/cameras/lab4_cam0.yaml')
    assert path.is_file()
    assert resolve_url('package://constrained_mocap_ros/config/rigs/../cameras/lab4_cam0.yaml').is_file()


def _foreign_file(tmp_path: Path) -> Path:
    outside = tmp_path / 'outside'
    outside.mkdir()
    secret = outside / 'passwd'
    secret.write_text(SECRET * 3)
    return secret


@pytest.mark.parametrize('form', ['absolute', 'relative'])
def test_model_include_outside_its_directory_is_refused_without_echo(tmp_path: Path, form: str) -> None:
    secret = _foreign_file(tmp_path)
    models = tmp_path / 'models'
    models.mkdir()
    ref = str(secret) if form == 'absolute' else '../outside/passwd'
    path = models / 'm.yaml'
    path.write_text(f'include: {ref}\n')
    with pytest.raises(ModelError, match='outside') as info:
        load_model(path)
    assert 'SECRET' not in str(info.value)
    with pytest.raises(ModelError, match='outside') as info:
        load_model_text(f'include: {secret}\n', source='bag:/mocap/model', base_dir=models)
    assert 'SECRET' not in str(info.value)


def test_include_etc_passwd_from_a_bag_is_refused_without_echo(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.write_description(1, model_yaml='include: /etc/passwd\n')
    with BagReader(bag) as reader, pytest.raises(MocapError, match='outside') as info:
        load_model_for_bag(reader, None)
    assert 'root:' not in str(info.value)


def test_a_non_yaml_file_inside_is_not_quoted(tmp_path: Path) -> None:
    (tmp_path / 'notes.yaml').write_text(SECRET)
    (tmp_path / 'm.yaml').write_text('include: notes.yaml\n')
    with pytest.raises(ModelError, match='not a model file') as info:
        load_model(tmp_path / 'm.yaml')
    assert 'SECRET' not in str(info.value)
    (tmp_path / 'bad.yaml').write_text(SECRET + 'x: [unclosed\n')
    with pytest.raises(ModelError, match='not valid YAML') as info:
        load_model(tmp_path / 'bad.yaml')
    assert 'SECRET' not in str(info.value)


def test_shipped_models_still_include_their_base() -> None:
    assert load_model('cyclist').name == 'cyclist'


TETRAHEDRON = 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n'


def _mesh_model(mesh_file: str) -> str:
    return ('name: meshy\n'
            'segments:\n'
            '  - {name: body, parent: null, shapes: [{type: box, center: [0, 0, 1], size: [0.3, 0.3, 0.6]}]}\n'
            f'  - {{name: part, parent: body, shapes: [{{type: mesh, file: {mesh_file!r}, scale: 0.1}}]}}\n'
            'joints:\n'
            '  - {name: j, segment: part, axis: [0, 0, 1], point: [0, 0, 1], limits: [-1, 1]}\n')


@pytest.mark.parametrize('form', ['absolute', 'relative', 'symlink'])
def test_a_mesh_file_outside_the_model_directory_is_refused_without_echo(tmp_path: Path, form: str) -> None:
    outside = tmp_path / 'outside'
    outside.mkdir()
    secret = outside / 'secret.obj'
    secret.write_text(TETRAHEDRON + '# ' + SECRET)
    models = tmp_path / 'models'
    models.mkdir()
    if form == 'symlink':
        (models / 'link.obj').symlink_to(secret)
    ref = {'absolute': str(secret), 'relative': '../outside/secret.obj', 'symlink': 'link.obj'}[form]
    (models / 'm.yaml').write_text(_mesh_model(ref))
    with pytest.raises(ModelError, match='mesh file lies outside') as info:
        load_model(models / 'm.yaml')
    message = str(info.value)
    assert 'SECRET' not in message and "segments[1].shapes[0].file" in message
    # From a bag too: the model text's base directory confines it.
    with pytest.raises(ModelError, match='mesh file lies outside'):
        load_model_text(_mesh_model(ref), source='bag:/mocap/model', base_dir=models)


def test_a_mesh_file_beside_the_model_loads_and_a_non_mesh_one_is_not_quoted(tmp_path: Path) -> None:
    (tmp_path / 'meshes').mkdir()
    (tmp_path / 'meshes' / 'tet.obj').write_text(TETRAHEDRON)
    (tmp_path / 'm.yaml').write_text(_mesh_model('meshes/tet.obj'))
    assert len(load_model(tmp_path / 'm.yaml').segments[1].parts[0].vertices) == 4
    # Not a mesh: the error names the line, not its text (nor float()'s message, which quotes it).
    (tmp_path / 'notes.obj').write_text(f'v {SECRET}')
    (tmp_path / 'n.yaml').write_text(_mesh_model('notes.obj'))
    with pytest.raises(ModelError, match='malformed OBJ line') as info:
        load_model(tmp_path / 'n.yaml')
    assert 'SECRET' not in str(info.value) and 'root:x' not in str(info.value)
