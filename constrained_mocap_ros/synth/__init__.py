"""Synthetic multi-camera data with exact ground truth: motions, renderer, environments, bags.

* :mod:`.motions`: the pedalling cyclist and the jumping, turning snowboarder, solved per frame
  by constrained IK so the model's constraint sets hold exactly.
* :mod:`.render`: numpy z-buffer rasteriser, Lambert shading, ground shadows, light changes, sensor.
* :mod:`.backgrounds`: procedural lab and outdoor environments (textured, cluttered).
* :mod:`.scene`: per-camera views and :func:`synthesize`, which writes the rosbag2.
* :mod:`.sheet`: contact sheets of one frame set.
"""
from __future__ import annotations

from .backgrounds import ENVIRONMENTS, BackgroundLayer, Environment, box_segment, make_environment
from .errors import SynthError
from .motions import MOTIONS, Motion, constrained_ik, cyclist_motion, make_motion
from .render import Illumination, Light, MeshSet, ModelLayer, Raster, apply_sensor, rasterize, render_meshes, shadow_mask
from .scene import SCENES, CameraView, SceneSpec, SynthResult, build_views, frame_schedule, synthesize
from .sheet import contact_sheet, write_contact_sheet

__all__ = [
    'ENVIRONMENTS',
    'MOTIONS',
    'SCENES',
    'BackgroundLayer',
    'CameraView',
    'Environment',
    'Illumination',
    'Light',
    'MeshSet',
    'ModelLayer',
    'Motion',
    'Raster',
    'SceneSpec',
    'SynthError',
    'SynthResult',
    'apply_sensor',
    'box_segment',
    'build_views',
    'constrained_ik',
    'contact_sheet',
    'cyclist_motion',
    'frame_schedule',
    'make_environment',
    'make_motion',
    'rasterize',
    'render_meshes',
    'shadow_mask',
    'synthesize',
    'write_contact_sheet',
]
