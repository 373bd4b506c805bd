"""The sections of a model file, in one registry: how each is merged, checked and built.

A model file's top-level keys are ``include``/``extends``/``remove`` (handled by :mod:`.resolve`)
and the sections listed in :data:`SECTIONS`. Loading runs three steps over this registry:

1. **resolve** (:mod:`.resolve`): read the file and its ``include``/``extends`` chain and merge
   each section by its :class:`Merge` rule; a top-level key that is not a section is an error;
2. **check the schema** (:func:`.schema.check_entries`): for a :attr:`Merge.BY_NAME` section with
   ``entry_keys``, every entry's keys and the uniqueness of its names;
3. **build** (:mod:`.build`): each section's builder, in registry order, reads its values through
   the :mod:`.schema` checkers, fills its part of :class:`.build.ModelParts` and returns the
   section's fully resolved value (what :attr:`Model.yaml_text` holds; None leaves it out).

Adding a section (e.g. ``keypoints:``, a list of named keypoint sets mapped to model points):

* write ``build_keypoints(doc, parts)`` in :mod:`.build` (or its own module): read
  ``doc.lists['keypoints']`` with the :mod:`.schema` checkers, resolve segment names with
  ``parts.segment_index``, store the records in a new field of :class:`.build.ModelParts`, return
  the resolved list;
* add one :class:`Section` line below, after the sections it refers to (``segments``), with
  ``entry_keys``/``required_keys`` for the schema check;
* give :class:`.types.Model` the new field and pass it in :func:`.loader.model_from_parts`;
* document the keys in the format description of :mod:`.loader`.
"""
from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from . import build
from .schema import CONSTRAINT_KEYS, JOINT_KEYS, KEYPOINT_KEYS, SEGMENT_KEYS, WORLD_OBJECT_KEYS

if TYPE_CHECKING:
    from .build import ModelParts
    from .resolve import MergedDocument

__all__ = ['SECTIONS', 'Merge', 'Section', 'named_list_sections', 'section_keys']


class Merge(enum.Enum):
    """How a section of a file combines with the same section of its ``include``/``extends`` base."""

    #: The value replaces the base's (``name``, ``description``).
    REPLACE = 'replace'
    #: A list of entries matched by ``name``: an entry naming a base entry updates the fields it
    #: gives, a new name is appended; ``remove: {<section>: [names]}`` deletes base entries.
    BY_NAME = 'by_name'
    #: ``initial_pose``: ``root`` replaces the base's, ``joints`` adds to (and overrides) the base's.
    POSE = 'pose'


@dataclass(frozen=True)
class Section:
    """One top-level section of the model file format.

    Attributes:
        key: the top-level YAML key.
        merge: how include/extends combine it.
        build: ``build(doc, parts) -> resolved value or None``; validates and builds the section.
        label: what one entry is, in messages (``BY_NAME`` sections).
        entry_keys: allowed keys of one entry (``BY_NAME`` sections; empty: the builder checks).
        required_keys: keys every entry must have (``name`` always is).
    """

    key: str
    merge: Merge
    build: Callable[[MergedDocument, ModelParts], Any]
    label: str = ''
    entry_keys: frozenset[str] = frozenset()
    required_keys: frozenset[str] = frozenset({'name'})


#: Every section, in build order (a builder may use what the ones before it built) and in the
#: order the resolved document (:attr:`Model.yaml_text`) lists them.
SECTIONS: tuple[Section, ...] = (
    Section('name', Merge.REPLACE, build.build_name),
    Section('description', Merge.REPLACE, build.build_description),
    Section('segments', Merge.BY_NAME, build.build_segments, 'segment', SEGMENT_KEYS),
    Section('joints', Merge.BY_NAME, build.build_joints, 'joint', JOINT_KEYS, JOINT_KEYS),
    Section('initial_pose', Merge.POSE, build.build_initial_pose),
    Section('constraints', Merge.BY_NAME, build.build_constraints, 'constraint set', CONSTRAINT_KEYS,
            frozenset({'name', 'type'})),
    Section('world_objects', Merge.BY_NAME, build.build_world_objects, 'world object', WORLD_OBJECT_KEYS),
    Section('keypoints', Merge.BY_NAME, build.build_keypoints, 'keypoint', KEYPOINT_KEYS, frozenset({'name', 'segment'})),
)


def section_keys() -> tuple[str, ...]:
    """The top-level keys of all sections, in registry order."""
    return tuple(s.key for s in SECTIONS)


def named_list_sections() -> tuple[str, ...]:
    """Keys of the :attr:`Merge.BY_NAME` sections (those ``remove:`` can delete entries from)."""
    return tuple(s.key for s in SECTIONS if s.merge is Merge.BY_NAME)
