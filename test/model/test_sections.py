"""The section registry: a section added there is accepted, merged through includes, checked with
located errors and written to the resolved document (how ``keypoints:`` will be added)."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from constrained_mocap_ros.model import ModelError, load_model, load_model_text, resolve_model_document
from constrained_mocap_ros.model import sections
from constrained_mocap_ros.model.schema import check_vec3, located_error
from constrained_mocap_ros.model.sections import SECTIONS, Merge, Section, named_list_sections, section_keys


def test_registry_lists_the_file_format_in_resolved_order() -> None:
    assert section_keys() == ('name', 'description', 'segments', 'joints', 'initial_pose', 'constraints',
                              'world_objects', 'keypoints')
    assert named_list_sections() == ('segments', 'joints', 'constraints', 'world_objects', 'keypoints')
    resolved = resolve_model_document('cyclist')
    assert tuple(resolved) == section_keys()


def _build_markers(doc, parts):
    """A toy section: named points on segments (the shape a keypoints section will have)."""
    out = []
    for it in doc.lists['markers']:
        segment = it.data['segment']
        if segment not in parts.segment_index:
            raise located_error(it.at('segment'), 'unknown segment', segment)
        out.append({'name': it.data['name'], 'segment': segment, 'point': list(check_vec3(it.data['point'],
                                                                                            it.at('point')))})
    return out


@pytest.fixture
def with_markers(monkeypatch):
    markers = Section('markers', Merge.BY_NAME, _build_markers, 'marker', frozenset({'name', 'segment', 'point'}),
                      frozenset({'name', 'segment', 'point'}))
    monkeypatch.setattr(sections, 'SECTIONS', (*SECTIONS, markers))


def _write(path: Path, doc: dict) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
    return path


def test_an_unregistered_section_is_an_unknown_key(tmp_path: Path) -> None:
    path = _write(tmp_path / 'm.yaml', {'include': 'human', 'markers': []})
    with pytest.raises(ModelError, match=r'm\.yaml: markers: unknown key'):
        load_model(path)


def test_a_registered_section_is_merged_checked_and_resolved(tmp_path: Path, with_markers) -> None:
    _write(tmp_path / 'base.yaml', {'include': 'human', 'markers': [
        {'name': 'nose', 'segment': 'head', 'point': [0.1, 0.0, 1.6]},
        {'name': 'heel_l', 'segment': 'foot_l', 'point': [-0.05, 0.09, 0.0]},
    ]})
    top = _write(tmp_path / 'top.yaml', {'include': 'base.yaml', 'remove': {'markers': ['heel_l']},
                                         'markers': [{'name': 'nose', 'point': [0.11, 0.0, 1.6]}]})
    model = load_model(top)
    resolved = yaml.safe_load(model.yaml_text)
    assert resolved['markers'] == [{'name': 'nose', 'segment': 'head', 'point': [0.11, 0.0, 1.6]}]
    assert list(resolved)[-1] == 'markers'
    assert yaml.safe_load(load_model_text(model.yaml_text).yaml_text) == resolved

    bad_key = _write(tmp_path / 'bad_key.yaml', {'include': 'base.yaml', 'markers': [{'name': 'x', 'segmnt': 'head'}]})
    with pytest.raises(ModelError, match=r'bad_key\.yaml: markers\[0\]\.segmnt: unknown key'):
        load_model(bad_key)
    # An override's value is reported in the file that wrote it, not the base.
    bad_point = _write(tmp_path / 'bad_point.yaml', {'include': 'base.yaml', 'markers': [
        {'name': 'nose', 'point': [0.1, 'up', 1.6]}]})
    with pytest.raises(ModelError, match=r"bad_point\.yaml: markers\[0\]\.point\[1\]: expected a number \(got 'up'\)"):
        load_model(bad_point)
