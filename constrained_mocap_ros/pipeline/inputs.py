"""What a tracking run starts from: model, rig, tracked cameras and initial pose, resolved in one place.

The offline ``track`` and the tracker node both call :func:`resolve_tracking_inputs`, so both
take the same model, rig and starting pose from the same arguments:

* model and rig: a name or YAML file, an already loaded object (the node's from /mocap/model and
  /mocap/rig), or None = the description stored in ``bag`` (``/mocap/model``, ``/mocap/rig``);
* cameras: the named rig cameras in the given order, or every rig camera in rig order;
* initial pose, first match wins: ``initial_pose_file``; else, with ``truth_init`` and a bag
  carrying ground truth, its first ground-truth frame (the stand-in for the paper's manual
  initialisation on synthetic bags); else the model's ``initial_pose``.

A tracker node whose parameters leave the model or rig open waits for them on the latched
``/mocap/model`` and ``/mocap/rig`` topics; :class:`DescriptionInputs` keeps what it has and
what it was refused.
"""
from __future__ import annotations

import contextlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from constrained_mocap_ros.errors import MocapError

from .errors import PipelineError

__all__ = ['DescriptionInputs', 'TrackingInputs', 'load_model_for_bag', 'resolve_tracking_inputs']


class TrackingInputs(NamedTuple):
    """Everything the tracker core is built from, besides its TrackerConfig.

    Attributes:
        model: the model (:class:`~constrained_mocap_ros.model.types.Model`).
        rig: the rig (:class:`~constrained_mocap_ros.camera.Rig`).
        cameras: the tracked cameras (:class:`~constrained_mocap_ros.camera.Camera`).
        initial_pose: the starting pose, or None (the model has no ``initial_pose``: the core
            starts from the zero pose).
        initial_pose_source: where the starting pose came from, for summaries and logs.
    """

    model: Any
    rig: Any
    cameras: tuple[Any, ...]
    initial_pose: Any
    initial_pose_source: str


def load_model_for_bag(bag: Any, name_or_path: str | None) -> Any:
    """The model: ``name_or_path`` (model name or YAML file) or the YAML stored in the open ``bag``.

    Raises:
        PipelineError: no name given and no model stored on /mocap/model.
    """
    from constrained_mocap_ros.bag.topics import MODEL_TOPIC
    from constrained_mocap_ros.model.loader import load_model, load_model_text

    if name_or_path:
        return load_model(name_or_path)
    model_yaml, _ = bag.description()
    if model_yaml is None:
        msg = f'bag {bag.path}: no model stored on {MODEL_TOPIC}; give a model (track --model, tracker parameter model)'
        raise PipelineError(msg)
    return load_model_text(model_yaml, source=f'{bag.path}:{MODEL_TOPIC}')


def _truth_initial_pose(path: str | Path, model: Any) -> Any:
    """The first ground-truth pose of a (synthetic) bag, or None without ground truth."""
    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
    from constrained_mocap_ros.bag.poses import read_pose_track

    with BagReader(path) as bag:
        if GROUND_TRUTH_JOINT_STATES_TOPIC not in bag.topics or GROUND_TRUTH_TF_TOPIC not in bag.topics:
            return None
    truth = read_pose_track(path, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
    return truth[min(truth)] if truth else None


def _model(model: Any, reader: Any) -> Any:
    if isinstance(model, (str, Path)):
        from constrained_mocap_ros.model.loader import load_model

        return load_model(str(model))
    if model is not None:
        return model
    if reader is None:
        msg = 'tracking inputs: no model given and no bag to take it from'
        raise PipelineError(msg)
    return load_model_for_bag(reader, None)


def _rig(rig: Any, reader: Any) -> Any:
    from constrained_mocap_ros.bag.topics import RIG_TOPIC

    if isinstance(rig, (str, Path)):
        from constrained_mocap_ros.camera import load_rig

        return load_rig(str(rig))
    if rig is not None:
        return rig
    if reader is None:
        msg = 'tracking inputs: no rig given and no bag to take it from'
        raise PipelineError(msg)
    stored = reader.rig()
    if stored is None:
        msg = f'bag {reader.path}: no rig stored on {RIG_TOPIC}; give a rig (track --rig, tracker parameter rig)'
        raise PipelineError(msg)
    return stored


def resolve_tracking_inputs(
    *,
    model: Any = None,
    rig: Any = None,
    bag: str | Path | None = None,
    cameras: Sequence[str] = (),
    initial_pose_file: str | Path | None = None,
    truth_init: bool = True,
) -> TrackingInputs:
    """Model, rig, cameras and initial pose of a tracking run (see the module docstring).

    Args:
        model: model name or YAML file, a loaded Model, or None (from ``bag``).
        rig: rig name or YAML file, a loaded Rig, or None (from ``bag``).
        bag: a bag with the descriptions and possibly ground truth, or None.
        cameras: rig camera names to track; empty = every rig camera.
        initial_pose_file: an initial-pose YAML (region/initial_pose.py), or None.
        truth_init: start from the bag's first ground-truth frame when it has one.

    Raises:
        PipelineError: model or rig neither given nor stored in ``bag``, or a camera not in the rig.
        MocapError: a model, rig or initial-pose file the loaders reject (their own error classes).
    """
    with contextlib.ExitStack() as stack:
        reader = None
        if bag is not None:
            from constrained_mocap_ros.bag import BagReader

            reader = stack.enter_context(BagReader(bag))
        model = _model(model, reader)
        rig = _rig(rig, reader)
    by_name = {c.name: c for c in rig.cameras}
    wanted = list(cameras) or list(by_name)
    unknown = [c for c in wanted if c not in by_name]
    if unknown:
        msg = f'cameras {unknown} not in the rig (rig has {sorted(by_name)})'
        raise PipelineError(msg)
    initial, source = model.initial_pose, 'model initial_pose'
    if initial_pose_file:
        from constrained_mocap_ros.region import read_initial_pose

        initial, source = read_initial_pose(str(initial_pose_file), model), f'initial-pose file {initial_pose_file}'
    elif truth_init and bag is not None:
        truth = _truth_initial_pose(bag, model)
        if truth is not None:
            initial, source = truth, 'first ground-truth frame (manual initialisation stand-in)'
    return TrackingInputs(model, rig, tuple(by_name[c] for c in wanted), initial, source)


class DescriptionInputs:
    """The model and rig a tracker node waits for: from its parameters, else from the latched topics.

    Per kind (``'model'``, ``'rig'``): the loaded value (None while waiting), where it came from,
    the last text received on its topic and why the last rejected one was refused. The node
    builds its core once :attr:`complete`; :meth:`waiting_text` and :meth:`summary` are what it
    logs and reports on /diagnostics meanwhile.

    Args:
        model: the model the parameters loaded, or None (it comes from its topic).
        rig: likewise the rig.
        sources: where each came from (``'parameter model cyclist'``, a bag, or its topic).
    """

    KINDS = ('model', 'rig')

    def __init__(self, model: Any, rig: Any, sources: dict[str, str]) -> None:
        self.values: dict[str, Any] = {'model': model, 'rig': rig}
        self.sources = dict(sources)
        self._texts: dict[str, str | None] = {'model': None, 'rig': None}
        self.errors: dict[str, str] = {'model': '', 'rig': ''}
        #: Why the core could not be built from complete inputs (or the in-process source failed).
        self.build_error = ''

    @property
    def complete(self) -> bool:
        """Both the model and the rig are known."""
        return all(self.values[kind] is not None for kind in self.KINDS)

    @property
    def failed(self) -> bool:
        """A description was rejected or the core could not be built from them."""
        return any(self.errors.values()) or bool(self.build_error)

    def is_new(self, kind: str, text: str) -> bool:
        """Record ``text`` as the last one received for ``kind``; False when it repeats the previous one."""
        if text == self._texts[kind]:
            return False
        self._texts[kind] = text
        return True

    def receive(self, kind: str, text: str, topic: str) -> bool:
        """Load ``text`` as the ``kind`` received on ``topic``; False (and the reason kept) when it is rejected."""
        try:
            if kind == 'model':
                from constrained_mocap_ros.model.loader import load_model_text

                value = load_model_text(text, source=topic)
            else:
                from constrained_mocap_ros.camera import parse_rig

                value = parse_rig(text, source=topic)
        except Exception as err:  # noqa: BLE001 - any bad message is reported, never fatal
            detail = str(err) if isinstance(err, MocapError) else repr(err)
            self.errors[kind] = f'{kind} on {topic} rejected: {detail}'
            return False
        self.values[kind], self.sources[kind], self.errors[kind] = value, topic, ''
        return True

    def waiting_text(self) -> str:
        """``waiting for /mocap/model and /mocap/rig`` (the inputs still missing), with the rejections."""
        from constrained_mocap_ros.bag.topics import MODEL_TOPIC, RIG_TOPIC

        missing = [t for k, t in zip(self.KINDS, (MODEL_TOPIC, RIG_TOPIC)) if self.values[k] is None]
        text = f'waiting for {" and ".join(missing)}' if missing else 'model and rig received'
        return '; '.join([text, *(e for e in (*self.errors.values(), self.build_error) if e)])

    def summary(self) -> dict[str, str]:
        """Per kind, what /diagnostics says: the rejection, ``waiting (<source>)`` or ``<name> (<source>)``."""
        out = {}
        for kind in self.KINDS:
            if self.errors[kind]:
                out[kind] = self.errors[kind]
            elif self.values[kind] is None:
                out[kind] = f'waiting ({self.sources[kind]})'
            else:
                out[kind] = f'{getattr(self.values[kind], "name", "")} ({self.sources[kind]})'
        return out
