"""Model files: YAML description of an athlete + gear, loaded into a validated :class:`Model`.

A model file lives in ``config/models/<name>.yaml``. Metres, radians; the reference configuration
(all joint angles zero, identity root motion) is written in world-like axes: x forward (the athlete
faces +x), y left, z up, feet on z = 0. Keys (``?`` = optional, with its default)::

    name: cyclist                    # ? the file stem
    description: one line            # ? ''
    include: human.yaml              # ? base model: path relative to this file, or a shipped
    # extends: human                 #   model's name; give at most one of include / extends
    remove:                          # ? names to delete from the base: {segments, joints, constraints,
      joints: [wrist_l_dev]          #   world_objects}: lists of names
    segments:                        # any order; the loader sorts parents first
      - name: foot_l                 # unique; TF frame and URDF link name ([A-Za-z_][A-Za-z0-9_]*)
        parent: shank_l              # ? null = the root (exactly one root)
        origin: [0, 0.09, 0.08]      # ? segment frame origin (TF); default: its first joint's point,
                                     #   else the centre of its first shape, else the parent's origin
        color: [60, 60, 70]          # ? RGB 0-255, default [128, 128, 128]
        gear: false                  # ? true for sports gear
        shapes:                      # ? surface parts, each one of:
          - {type: capsule, p0: [x, y, z], p1: [x, y, z], radius: r}
          - {type: ellipsoid, center: [x, y, z], radii: [a, b, c], rpy: [r, p, y]}   # rpy ? [0, 0, 0]
          - {type: box, center: [x, y, z], size: [dx, dy, dz], rpy: [r, p, y]}        # rpy ? [0, 0, 0]
          - {type: mesh, file: part.obj, scale: 1.0, rpy: [0, 0, 0], offset: [0, 0, 0], convex: false}
            # file: .obj or .stl (ASCII or binary), relative to the YAML file; or inline
            # `vertices: [[x, y, z], ...]` and `faces: [[i, j, k], ...]` (0-based, CCW from outside)
    joints:                          # revolute; JointState order = this order
      - name: knee_l                 # unique; JointState and URDF joint name
        segment: shank_l             # the segment it moves (not the root); a segment's joints apply
                                     #   in the order listed, parent side first
        axis: [0, 1, 0]              # unit (|axis| - 1 within 1e-6), reference configuration
        point: [0, 0.09, 0.50]       # a point on the axis (m)
        limits: [-0.05, 2.5]         # [lo, hi] (rad), lo <= hi; .inf allowed (continuous joint)
    initial_pose:                    # ? a plausible start pose (same form as initial-pose files)
      root: {position: [x, y, z], rpy: [r, p, y]}   # model2world; or quaternion_xyzw: [x, y, z, w]
      joints: {knee_l: 0.3}          # rad by name; others 0; must lie within the limits
    constraints:                     # ? soft constraint sets (paper sec. 3.2)
      - name: right_foot_on_pedal    # unique
        type: point_point            # point_point | point_world; reserved (not yet supported):
                                     #   point_plane, point_circle, fixed_distance
        weight: 50.0                 # ? 1.0; > 0, relative to the image rows
        enabled: true                # ? true
        pairs:                       # point_point: points on two different segments, reference coords
          - {segment_a: foot_r, point_a: [x, y, z], segment_b: crank, point_b: [x, y, z]}
        # points:                    # point_world: a segment point held at a fixed world point
        #   - {segment: hand_l, point: [x, y, z], world: [x, y, z]}
    world_objects:                   # ? static gear in world coordinates (rendered, not tracked)
      - {name: bike_frame, color: [40, 40, 45], shapes: [...]}
    keypoints:                       # ? detector keypoints (names: keypoints/sets.py) on segments
      - {name: nose, segment: head, offset: [0.12, 0.0, 0.13]}   # offset ? 0: from the segment frame's origin (m)

Overrides with ``include``/``extends``: scalars replace the base's; list entries are matched by
``name``: an entry naming a base entry updates the fields it gives (e.g. only ``color``), a new name
is appended; ``initial_pose.root`` replaces the base's and ``initial_pose.joints`` adds to it.

Loading validates everything and raises :class:`ModelError` naming the file, the field path in that
file (e.g. ``joints[3].axis``) and the offending value. :attr:`Model.yaml_text` holds the fully
resolved document (includes merged, mesh files inlined), which :func:`load_model_text` turns back
into the same model without any other file: that is what goes into bags.

Loading runs three steps over the section registry :data:`.sections.SECTIONS` (where a new
section is added): :mod:`.resolve` reads the file and merges its ``include``/``extends`` chain,
:mod:`.schema` checks every list entry's keys and names, and the builders of :mod:`.build` (one
per section) check the values and build the records.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from constrained_mocap_ros.safe_yaml import parse_yaml

from . import sections
from .build import RESERVED_CONSTRAINT_KINDS, ModelParts
from .resolve import (
    MergedDocument,
    merge_document,
    model_path,
    models_dir,
    parse_model_yaml,
    read_model_file,
    shipped_models,
)
from .errors import ModelError
from .schema import check_entries
from .sections import Merge
from .shapes import MeshResolution
from .types import Model

__all__ = [
    'RESERVED_CONSTRAINT_KINDS',
    'build_model',
    'load_model',
    'load_model_text',
    'model_from_parts',
    'model_path',
    'models_dir',
    'resolve_model_document',
    'shipped_models',
]

_YAML_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def build_model(doc: MergedDocument, resolution: MeshResolution, source: str) -> Model:
    """Check and build a merged document, section by section (:data:`.sections.SECTIONS`).

    Args:
        doc: the merged document (:mod:`.resolve`).
        resolution: primitive meshing resolution.
        source: the model file (or text source's name), for messages and :attr:`Model.source`.

    Raises:
        ModelError: naming the file, field and value.
    """
    for section in sections.SECTIONS:
        if section.merge is Merge.BY_NAME and section.entry_keys:
            check_entries(doc.lists[section.key], section.label, section.entry_keys, section.required_keys)
    parts = ModelParts(source, resolution)
    resolved: dict[str, Any] = {}
    for section in sections.SECTIONS:
        value = section.build(doc, parts)
        if value is not None:
            resolved[section.key] = value
    header = (f'# Model {parts.name!r}, fully resolved (includes merged, mesh files inlined) from:\n'
              + ''.join(f'#   {f}\n' for f in doc.files))
    yaml_text = header + yaml.dump(resolved, Dumper=_YAML_DUMPER, sort_keys=False, default_flow_style=None, width=100)
    return model_from_parts(parts, yaml_text)


def model_from_parts(parts: ModelParts, yaml_text: str) -> Model:
    """The :class:`Model` of fully built parts (a new section's record is passed on here)."""
    assert parts.tree is not None  # the joints builder always builds it
    return Model(
        name=parts.name,
        description=parts.description,
        segments=parts.segments,
        tree=parts.tree,
        constraints=parts.constraints,
        initial_pose=parts.initial_pose,
        world_objects=parts.world_objects,
        source=parts.source,
        yaml_text=yaml_text,
    )


# ------------------------------------------------------------------------------ public API
def resolve_model_document(name_or_path: str | os.PathLike[str]) -> dict[str, Any]:
    """The fully resolved document of a model file (what :attr:`Model.yaml_text` holds), as a dict."""
    model = load_model(name_or_path)
    return parse_yaml(model.yaml_text, model.source, error=ModelError)


def load_model(name_or_path: str | os.PathLike[str], *, resolution: MeshResolution | None = None) -> Model:
    """Load and validate a model.

    Args:
        name_or_path: a shipped model's name (``human``, ``cyclist``, ...) or a YAML file path.
        resolution: primitive meshing resolution (default :class:`MeshResolution`).

    Returns:
        The model; ``source`` is the file's path, ``yaml_text`` the resolved document.

    Raises:
        ModelError: the file is missing or invalid (the message names file, field and value).
    """
    path = model_path(name_or_path)
    doc = read_model_file(path)
    return build_model(doc, resolution or MeshResolution(), str(path))


def load_model_text(
    yaml_text: str,
    *,
    source: str = '<text>',
    base_dir: str | os.PathLike[str] | None = None,
    resolution: MeshResolution | None = None,
) -> Model:
    """Load and validate a model from YAML text (e.g. :attr:`Model.yaml_text` stored in a bag).

    Args:
        yaml_text: the document.
        source: name used in error messages and as :attr:`Model.source`.
        base_dir: directory for relative ``include`` and mesh ``file`` paths (default: the
            working directory; ``include`` also finds shipped models by name).
        resolution: primitive meshing resolution.

    Raises:
        ModelError: the document is invalid.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    doc = merge_document(parse_model_yaml(yaml_text, source), source, base)
    return build_model(doc, resolution or MeshResolution(), source)
