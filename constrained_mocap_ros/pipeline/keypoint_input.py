"""The tracker node's keypoint input: ``/<camera>/keypoints`` messages of a frame set -> keypoint rows (no rclpy).

The node adds each camera's keypoint messages to its :class:`~constrained_mocap_ros.sync.FrameGrouper`
as *companions* of that camera's images (matched by stamp; a frame set waits at most
``keypoint_timeout`` for them). :class:`TopicKeypoints` turns a released frame set's companions
into the keypoint rows of :meth:`region.Tracker.process`, through the same
:class:`~constrained_mocap_ros.keypoints.feed.KeypointFeed` as the offline ``track --keypoints``
(person selection, left/right against the tracked model, re-initialisation from the keypoints
when they and the silhouettes keep disagreeing), and counts what it got:

* ``keypoint_sets_with``: frame sets with at least one camera's usable keypoints;
* ``keypoint_sets_without``: frame sets tracked without keypoint rows (none came in time, all
  messages were empty or unusable);
* ``keypoint_cameras_missing``: camera images of tracked sets whose keypoint message did not
  come in time (the grouper's timeouts);
* ``keypoint_messages_empty``: messages with nobody (or from a frame the detector skipped);
* ``keypoint_messages_bad``: messages refused (wrong point count for the set, confidence
  outside 0..1, a found keypoint without position, undecodable bytes), each logged by the node;
* ``keypoint_reinitialisations``: whole-body resets from the keypoints;
* ``keypoint_limb_reinitialisations``: limbs re-fitted to the keypoints (keypoints/limbs.py).
"""
from __future__ import annotations

import collections
import time
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.keypoints.errors import KeypointError
from constrained_mocap_ros.keypoints.feed import KeypointFeed
from constrained_mocap_ros.keypoints.mapping import load_keypoint_map
from constrained_mocap_ros.keypoints.message import keypoints_from_cdr
from constrained_mocap_ros.keypoints.sets import KeypointSet, keypoint_set

from .errors import PipelineError

__all__ = ['FrameSetKeypoints', 'KeypointPublishersWait', 'TopicKeypoints', 'keypoint_values']

FloatArray = npt.NDArray[np.float64]


class FrameSetKeypoints:
    """A keypoint source (:class:`~constrained_mocap_ros.keypoints.source.KeypointSource`) of one frame set at a time.

    Args:
        kset: the set the messages carry.
    """

    def __init__(self, kset: KeypointSet) -> None:
        self._set = kset
        self.current: dict[str, FloatArray] = {}

    @property
    def keypoint_set(self) -> KeypointSet:
        return self._set

    def people(self, camera: str, frame: int, stamp_ns: int = 0, image: object = None) -> FloatArray:
        """The current frame set's people of ``camera``, (P, K, 3); none without a message."""
        return self.current.get(camera, np.zeros((0, len(self._set), 3)))


class TopicKeypoints:
    """Keypoint rows of the tracker node's frame sets from their keypoint messages.

    Args:
        model: the tracked model (its ``keypoints:`` section maps the set).
        cameras: the tracked cameras.
        set_name: the keypoint set of the messages (:data:`~constrained_mocap_ros.keypoints.sets.KEYPOINT_SETS`).
        topic_of: camera name -> its keypoint topic (for messages).
        keypoint_map_path: a separate keypoint map file ('' = the model's section).
        reinit_frames: lost frames in a row with disagreeing keypoints before the whole body is
            re-initialised from them (:class:`~constrained_mocap_ros.keypoints.feed.KeypointFeed`); 0 = never.

    Raises:
        PipelineError: unknown set, or the model maps none of its keypoints.
    """

    def __init__(self, model: Any, cameras: Sequence[Any], set_name: str, *, topic_of: Any = None,
                 keypoint_map_path: str = '', reinit_frames: int = 2) -> None:
        try:
            kset = keypoint_set(set_name)
            kmap = load_keypoint_map(model, kset.name, path=keypoint_map_path or None)
        except KeypointError as err:
            msg = f'parameter keypoint_set {set_name!r}: {err}'
            raise PipelineError(msg) from err
        self.keypoint_set = kset
        self.source = FrameSetKeypoints(kset)
        self.feed = KeypointFeed(self.source, kmap, model, cameras, reinit_frames=max(1, int(reinit_frames)))
        self.reinit = int(reinit_frames) > 0
        self._topic_of = topic_of or (lambda name: f'/{name}/keypoints')
        self.counters: collections.Counter[str] = collections.Counter()
        self._frames = 0

    def decode(self, companions: Mapping[str, Any], missing: Sequence[str] = ()) -> tuple[dict[str, FloatArray], list[str]]:
        """People per camera of a frame set's keypoint messages (CDR bytes) and why any were refused.

        Returns:
            ``(people, problems)``: camera -> (P, K, 3) for the usable messages; one line per
            refused message, naming its topic.
        """
        people: dict[str, FloatArray] = {}
        problems: list[str] = []
        self.counters['keypoint_cameras_missing'] += len(missing)
        for camera, raw in companions.items():
            try:
                found = keypoints_from_cdr(raw, self.keypoint_set, topic=self._topic_of(camera))
            except KeypointError as err:
                self.counters['keypoint_messages_bad'] += 1
                problems.append(str(err))
                continue
            if not found.shape[0]:
                self.counters['keypoint_messages_empty'] += 1
                continue
            people[camera] = found
        return people, problems

    def rows(self, people: Mapping[str, FloatArray], stamp_ns: int, pose: Any) -> Any:
        """The keypoint rows (solver Correspondences) of one frame set for the model at ``pose``, or None."""
        frame, self._frames = self._frames, self._frames + 1
        self.source.current = dict(people)
        rows = self.feed.rows(frame, stamp_ns, None, pose) if people else None
        self.counters['keypoint_sets_with' if rows is not None else 'keypoint_sets_without'] += 1
        return rows

    def after(self, result: Any, core: Any) -> str | None:
        """After the core tracked the set: re-initialise it from the keypoints if they keep disagreeing."""
        # Also without keypoints or re-initialisation: whether the next set's labels may follow the model.
        self.feed.tracked(result)
        if not self.source.current or not self.reinit:
            return None
        before = dict(self.feed.counters)
        note = self.feed.after(result, core)
        for key in ('reinitialisations', 'limb_reinitialisations'):
            if self.feed.counters[key] > before[key]:
                self.counters[f'keypoint_{key}'] += self.feed.counters[key] - before[key]
        return note

    def frame(self, companions: Mapping[str, Any], missing: Sequence[str], stamp_ns: int, pose: Any) -> tuple[Any, list[str]]:
        """:meth:`decode` then :meth:`rows`: ``(rows or None, problems)``."""
        people, problems = self.decode(companions, missing)
        return self.rows(people, stamp_ns, pose), problems


class KeypointPublishersWait:
    """Whether the tracker's ``ready`` still waits for its keypoint topics to have publishers.

    A flow-controlled replay starts when the tracker says ``ready``. Its keypoint subscriptions
    are made with its image subscriptions, but they match the detector's publishers later, and
    keypoints published before that are lost to the tracker (volatile topics): a CI run of
    ``run --keypoints simulated`` had 16 of the detector's 24 messages, none for the first two
    frame sets. So ``ready`` waits until every keypoint subscription has a matched publisher, at
    most ``timeout_s`` from the first subscription (then it is sent anyway and the ones without
    are named).

    Args:
        timeout_s: the longest wait (s; the node's ``keypoint_timeout``).
        clock: monotonic seconds (tests pass their own).
    """

    def __init__(self, timeout_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.timeout_s = float(timeout_s)
        self._clock = clock
        self._subs: list[tuple[str, Any]] = []
        self._since: float | None = None

    def add(self, topic: str, subscription: Any) -> Any:
        """Watch ``subscription`` (of ``topic``); returns it."""
        if self._since is None:
            self._since = self._clock()
        self._subs.append((topic, subscription))
        return subscription

    def without_publisher(self) -> list[str]:
        """The watched topics with no matched publisher yet."""
        return [topic for topic, sub in self._subs if sub.get_publisher_count() < 1]

    def pending(self) -> bool:
        """True while some watched topic has no publisher and the wait has not timed out."""
        if self._since is None or not self.without_publisher():
            return False
        return self._clock() - self._since < self.timeout_s


def keypoint_values(set_name: str, keypoints: TopicKeypoints | None, grouper: Any, last_problem: str, *,
                    unreadable: int = 0) -> dict[str, str] | None:
    """The keypoint input's /diagnostics values (None without keypoint input).

    Args:
        set_name: the node's ``keypoint_set`` ('' = no keypoint input).
        keypoints: the node's :class:`TopicKeypoints` (None until the core is built).
        grouper: its :class:`~constrained_mocap_ros.sync.FrameGrouper` (None before the cameras are subscribed).
        last_problem: the last refused message's error ('' = none).
        unreadable: messages whose header could not be read (counted by the node).
    """
    if not set_name:
        return None
    counts = collections.Counter(keypoints.counters if keypoints is not None else {})
    counts['keypoint_messages_bad'] += unreadable
    if grouper is not None:
        stats = grouper.companion_stats
        counts['keypoint_messages_received'] = sum(stats.received.values())
        counts['keypoint_messages_late'] = sum(stats.late.values()) + sum(stats.out_of_order.values())
        counts['keypoint_messages_unmatched'] = sum(stats.dropped.values())
        counts['keypoint_sets_held'] = grouper.held
    values = {'keypoint_set': set_name, **{k: str(v) for k, v in sorted(counts.items())}}
    values['keypoint_last_problem'] = last_problem or 'none'
    return values
