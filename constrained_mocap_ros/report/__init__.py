"""The demo and its report: pipeline runs with and without constraints, metrics, the paper's figures."""
from __future__ import annotations

from .demo import DemoError, DemoScene, SceneResult, full_scenes, run_demo, run_pipeline, sample_scenes

__all__ = ['DemoError', 'DemoScene', 'SceneResult', 'full_scenes', 'run_demo', 'run_pipeline', 'sample_scenes']
