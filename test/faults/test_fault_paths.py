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
