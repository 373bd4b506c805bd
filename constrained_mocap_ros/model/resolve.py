"""Finding model files and resolving ``include``/``extends`` into one merged document.

A file may name one base model (``include: human.yaml`` or ``extends: human``); the base is read
first (recursively, cycles are an error), ``remove:`` deletes named entries from it, then each
section of the file is merged into it by the section's :class:`.sections.Merge` rule. Every merged
value keeps the :class:`.schema.FieldLocation` of the file that wrote it.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from constrained_mocap_ros import paths
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.safe_yaml import parse_yaml, read_text_file

from . import sections
from .errors import ModelError
from .schema import POSE_KEYS, FieldLocation, LocatedEntry, check_list, check_mapping, check_string, located_error
from .sections import Merge, named_list_sections, section_keys

__all__ = [
    'MAX_SECTION_ENTRIES',
    'MergedDocument',
    'merge_document',
    'model_path',
    'models_dir',
    'parse_model_yaml',
    'read_model_file',
    'shipped_models',
]

_REFERENCE_KEYS = ('include', 'extends')

#: Most entries of one list section (segments, joints, constraints, ...) of a merged model; an
#: athlete with gear has a few dozen.
MAX_SECTION_ENTRIES = 2000


@dataclass
class MergedDocument:
    """A model document after includes are merged, every value with its location.

    Attributes:
        scalars: per :attr:`Merge.REPLACE` section given, ``(value, location)``.
        lists: per :attr:`Merge.BY_NAME` section (all of them, empty if not given), the entries.
        pose_root: ``initial_pose.root`` and its location, None if not given.
        pose_joints: ``initial_pose.joints``: per joint name, ``(angle, location)``.
        files: the files merged, base first.
    """

    scalars: dict[str, tuple[Any, FieldLocation]] = field(default_factory=dict)
    lists: dict[str, list[LocatedEntry]] = field(default_factory=lambda: {k: [] for k in named_list_sections()})
    pose_root: tuple[Any, FieldLocation] | None = None
    pose_joints: dict[str, tuple[Any, FieldLocation]] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------- model location
def models_dir() -> Path:
    """Directory of the shipped model files, ``config/models`` of the package's share data.

    The package's own lookup (:func:`constrained_mocap_ros.paths.share_dir`: source tree, colcon
    install, wheel, ``AMENT_PREFIX_PATH``) comes first, so a source checkout uses its own files;
    ``ament_index_python`` is the fallback when it is importable.

    Raises:
        ModelError: no such directory.
    """
    try:
        candidate = paths.share_dir() / 'config' / 'models'
        if candidate.is_dir():
            return candidate
    except MocapError:
        pass
    try:
        from ament_index_python.packages import get_package_share_directory

        candidate = Path(get_package_share_directory(paths.PACKAGE_NAME)) / 'config' / 'models'
        if candidate.is_dir():
            return candidate
    except Exception:  # noqa: BLE001 - ament_index missing or package not in the index
        pass
    msg = f'directory config/models of {paths.PACKAGE_NAME} not found'
    raise ModelError(msg)


def shipped_models() -> tuple[str, ...]:
    """Names of the shipped models (file stems in :func:`models_dir`), sorted."""
    return tuple(sorted(p.stem for p in models_dir().glob('*.yaml')))


def _looks_like_path(text: str) -> bool:
    return text.endswith(('.yaml', '.yml')) or '/' in text or os.sep in text


def model_path(name_or_path: str | os.PathLike[str], *, relative_to: Path | None = None) -> Path:
    """File of a model given by name (``cyclist``) or path (``my/rower.yaml``).

    Args:
        name_or_path: a shipped model's name or a file path.
        relative_to: directory for relative paths (default: the working directory); a file name
            not found there is also looked up among the shipped models.

    Raises:
        ModelError: no such model file.
    """
    text = os.fspath(name_or_path)
    if _looks_like_path(text) or isinstance(name_or_path, os.PathLike):
        p = Path(text)
        candidates = [p if p.is_absolute() or relative_to is None else relative_to / p]
        if not p.is_absolute() and len(p.parts) == 1:
            try:
                candidates.append(models_dir() / p)
            except ModelError:
                pass
        for c in candidates:
            if c.is_file():
                return c.resolve()
        msg = f'model file {text!r} not found (tried: {", ".join(str(c) for c in candidates)})'
        raise ModelError(msg)
    directory = models_dir()
    p = directory / f'{text}.yaml'
    if not p.is_file():
        known = ', '.join(shipped_models()) or 'none'
        msg = f'no model named {text!r} in {directory} (shipped models: {known})'
        raise ModelError(msg)
    return p.resolve()


# ------------------------------------------------------------------------------ documents
def parse_model_yaml(text: str, source: str) -> dict[str, Any]:
    """The top-level mapping of a model document; its keys must be sections or include keys.

    Raises:
        ModelError: not YAML, empty, or an unknown top-level key.
    """
    data = parse_yaml(text, source, error=ModelError)
    loc = FieldLocation(source, '', None)
    if data is None:
        raise located_error(loc, 'empty model file')
    if not isinstance(data, Mapping):
        # Not quoted: a file named by mistake (or by a hostile include) must not be echoed.
        msg = f'{source}: not a model file (the top level is a {type(data).__name__}, not a mapping)'
        raise ModelError(msg)
    allowed = {*_REFERENCE_KEYS, 'remove', *section_keys()}
    if not allowed.intersection(data):
        msg = f'{source}: not a model file (none of its top-level keys is a model section)'
        raise ModelError(msg)
    return check_mapping(data, loc, allowed)


def read_model_file(path: Path, chain: tuple[Path, ...] = ()) -> MergedDocument:
    """Read a model file and its include chain into one merged document.

    Args:
        path: the file.
        chain: the files that include this one (to report include cycles).

    Raises:
        ModelError: unreadable file, include cycle, or a malformed include/remove/section.
    """
    if path in chain:
        cycle = ' -> '.join(str(p) for p in (*chain, path))
        msg = f'{path}: include cycle: {cycle}'
        raise ModelError(msg)
    text = read_text_file(path, what='model file', error=ModelError)
    return merge_document(parse_model_yaml(text, str(path)), str(path), path.parent, (*chain, path))


def merge_document(
    data: dict[str, Any], source: str, base_dir: Path | None, chain: tuple[Path, ...] = ()
) -> MergedDocument:
    """Merge a parsed document onto its base (``include``/``extends``), section by section.

    Args:
        data: the document's top-level mapping (:func:`parse_model_yaml`).
        source: its file name (or text source's name), for locations.
        base_dir: directory of relative ``include`` and mesh ``file`` paths.
        chain: the files that include this one.
    """
    top = FieldLocation(source, '', base_dir)
    if 'include' in data and 'extends' in data:
        raise located_error(top.sub('extends'), 'give either include or extends, not both', data['extends'])
    doc = MergedDocument()
    for key in _REFERENCE_KEYS:
        if key in data:
            ref = check_string(data[key], top.sub(key))
            try:
                path = model_path(ref, relative_to=base_dir)
            except ModelError as err:
                raise located_error(top.sub(key), str(err), ref) from err
            _check_include_inside(path, base_dir, top.sub(key), ref)
            doc = read_model_file(path, chain)
    doc.files.append(source)
    if 'remove' in data:
        _remove_entries(doc, data['remove'], top.sub('remove'))
    for section in sections.SECTIONS:
        if section.key not in data:
            continue
        loc = top.sub(section.key)
        if section.merge is Merge.REPLACE:
            doc.scalars[section.key] = (data[section.key], loc)
        elif section.merge is Merge.BY_NAME:
            _merge_entries(doc.lists[section.key], data[section.key], loc, source)
        else:
            _merge_pose(doc, data[section.key], loc)
    return doc


def _check_include_inside(path: Path, base_dir: Path | None, loc: FieldLocation, ref: str) -> None:
    """An included model must lie under the including file's directory or the shipped models.

    Without this, ``include: /etc/passwd`` (or ``../../..``) in a model from a bag would read any
    file the user can read.
    """
    roots = [base_dir.resolve()] if base_dir is not None else []
    try:
        roots.append(models_dir().resolve())
    except ModelError:
        pass
    if not any(path.is_relative_to(root) for root in roots):
        where = ' or '.join(str(r) for r in roots)
        raise located_error(loc, f'included model lies outside {where}; copy it next to the including file', ref)


def _remove_entries(doc: MergedDocument, raw: Any, loc: FieldLocation) -> None:
    """``remove: {<section>: [names]}``: delete named entries of the base."""
    rm = check_mapping(raw, loc, set(named_list_sections()))
    for kind, names in rm.items():
        kloc = loc.sub(kind)
        for i, n in enumerate(check_list(names, kloc)):
            if not any(it.data.get('name') == n for it in doc.lists[kind]):
                raise located_error(kloc.sub(i), f'no {kind[:-1].replace("_", " ")} of that name in the base model', n)
            doc.lists[kind] = [it for it in doc.lists[kind] if it.data.get('name') != n]


def _merge_entries(entries: list[LocatedEntry], raw: Any, loc: FieldLocation, source: str) -> None:
    """:attr:`Merge.BY_NAME`: update the base entry of the same name, append a new one."""
    items = check_list(raw, loc)
    if len(entries) + len(items) > MAX_SECTION_ENTRIES:
        # A 50 MB model of 430k segments was still loading after 300 s at 5 GB.
        raise located_error(loc, f'more than {MAX_SECTION_ENTRIES} entries', f'{len(items)} entries')
    for i, entry in enumerate(items):
        eloc = loc.sub(i)
        if not isinstance(entry, Mapping):
            raise located_error(eloc, 'expected a mapping', entry)
        entry = dict(entry)
        name = entry.get('name')
        base = next((it for it in entries if name is not None and it.data.get('name') == name), None)
        if base is not None and base.loc.file != source:
            # Override of an included entry: the fields given here replace the base's.
            base.data.update(entry)
            base.locs.update({k: eloc for k in entry})
        else:
            entries.append(LocatedEntry(entry, {k: eloc for k in entry}, eloc))


def _merge_pose(doc: MergedDocument, raw: Any, loc: FieldLocation) -> None:
    """:attr:`Merge.POSE`: ``root`` replaces the base's, ``joints`` adds to the base's."""
    pose = check_mapping(raw or {}, loc, POSE_KEYS)
    if 'root' in pose:
        doc.pose_root = (pose['root'], loc.sub('root'))
    if 'joints' in pose:
        joints = pose['joints'] or {}
        jloc = loc.sub('joints')
        if not isinstance(joints, Mapping):
            raise located_error(jloc, 'expected a mapping joint name -> angle (rad)', joints)
        for n, v in joints.items():
            doc.pose_joints[str(n)] = (v, jloc.sub(str(n)))
