"""Body + gear models: records, YAML loading with validation, primitive meshing, DOF analysis, URDF.

``load_model('cyclist')`` loads ``config/models/cyclist.yaml`` (format: :mod:`.loader`; its sections
are registered in :mod:`.sections`);
``analyse_dof(model)`` gives Grübler's and the numerical degree-of-freedom counts;
``write_urdf(model, path)`` exports a URDF whose joint names are the JointState names.
"""
from __future__ import annotations

from .analysis import DofAnalysis, GrueblerJoint, analyse_dof, random_pose
from .errors import ModelError
from .loader import (
    RESERVED_CONSTRAINT_KINDS,
    load_model,
    load_model_text,
    model_path,
    models_dir,
    resolve_model_document,
    shipped_models,
)
from .shapes import (
    Box,
    Capsule,
    Ellipsoid,
    MeshResolution,
    Shape,
    TriangleMesh,
    merge_meshes,
    mesh_shape,
    read_mesh_file,
    write_stl,
)
from .types import CONSTRAINT_KINDS, ConstraintSet, Mesh, Model, PointPair, Segment
from .urdf import urdf_text, write_urdf

__all__ = [
    'CONSTRAINT_KINDS',
    'RESERVED_CONSTRAINT_KINDS',
    'Box',
    'Capsule',
    'ConstraintSet',
    'DofAnalysis',
    'Ellipsoid',
    'GrueblerJoint',
    'Mesh',
    'MeshResolution',
    'Model',
    'ModelError',
    'PointPair',
    'Segment',
    'Shape',
    'TriangleMesh',
    'analyse_dof',
    'load_model',
    'load_model_text',
    'merge_meshes',
    'mesh_shape',
    'model_path',
    'models_dir',
    'random_pose',
    'read_mesh_file',
    'resolve_model_document',
    'shipped_models',
    'urdf_text',
    'write_stl',
    'write_urdf',
]
