"""Live tracking that keeps up: named effort steps taken when behind, left when caught up.

A live tracker that falls behind must not queue frame sets (the tracker node keeps only the newest
one); it must also spend less per set until it keeps up again. :class:`EffortLadder` decides the
step from what the node measures per tracked set (its processing time against the input's frame
period, and whether sets were dropped meanwhile), with hysteresis so it does not flicker: a step
down after two late sets or one with sets dropped, a step up after thirty sets without drops of
which nine in ten took at most 80 % of the period:

====================  =======================================================================
step                  tracker settings (overrides of the node's TrackerConfig)
====================  =======================================================================
``full``              as configured
``render_once``       silhouettes rendered once per pyramid level (``silhouette_every``)
``camera_subset``     and at most :data:`LIVE_CAMERAS` cameras a set, spread around the rig
                      (``camera_subset``; region/camera_choice.py)
``fewer_iterations``  and two thirds of the ``iterations`` (at least ``min_iterations``, at least 2)
``no_limb_search``    and no limb hypothesis search
``fewest_iterations`` and half the ``iterations`` (at least ``min_iterations``, at least 2)
====================  =======================================================================

The order is by what each step costs in accuracy for what it saves, measured on the 30 Hz
7 x VGA snowboarder (100 sets, each setting interleaved frame by frame with the defaults in one
process: ``bench tracker --bag B --cameras 7 --frames 100 --compare KEY=VALUE``, 2026-12-24; the
defaults 6.03 mm, 76-94 ms a set): ``silhouette_every`` 6 5.71 mm at 0.97x the time; 4 of the 7
cameras 8.18 mm at 0.82x; 3 iterations 9.58 mm at 0.67x; the steps together down to
``fewer_iterations`` 42 mm, ``no_limb_search`` 99 mm (separate runs: at 30 Hz motion the cheap
steps do not keep this track). Tracking one pyramid level coarser (the former last step,
``finest_level`` + 1) was slower *and* worse there (21.6 mm at 1.41x: more iterations on
half-size images), so it is no step any more.

Iterations are cut in two steps, two thirds first and half last, because one cut to half cost the
4-camera 30 Hz cyclist, which the ladder takes to its bottom live, more than its time was worth
(2026-12-25, 200 sets, no limb search, interleaved: ``bench tracker --bag B --cameras 4 --frames 200
--set limb_search=false --set iterations=3 --set silhouette_every=3 --compare iterations=4 --compare
silhouette_every=4``): 3 iterations 7.0 mm, 4 iterations rendered once per level 5.7 mm at 0.96x the
speed (median 31.8 -> 33.0 ms a set). The limb search there cost 0.90x (p95 43 -> 81 ms) for 5.7 ->
5.6 mm.

A step that changes nothing for the tracker at hand (:func:`idle_steps`: ``camera_subset`` on a
rig of at most :data:`LIVE_CAMERAS` cameras, ``render_once`` where the silhouettes are rendered
once per level already) is gone past without stopping, down and up.

Every override is a field the tracker reads per frame, so a step change needs no rebuild (the
colour densities, the velocity and the worker processes are kept): :func:`apply_effort` replaces
the tracker's ``config`` by the configured one with the step's overrides.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

__all__ = ['EFFORT_STEPS', 'LIVE_CAMERAS', 'EffortChange', 'EffortLadder', 'KeepUp', 'apply_effort', 'effort_overrides',
           'idle_steps']

#: The cameras a set is tracked with from the ``camera_subset`` step on (fewer if so configured).
LIVE_CAMERAS = 4

#: The steps, least degraded first.
EFFORT_STEPS = ('full', 'render_once', 'camera_subset', 'fewer_iterations', 'no_limb_search', 'fewest_iterations')


def effort_overrides(config: Any, step: str) -> dict[str, Any]:
    """The TrackerConfig fields that ``step`` changes, from the configured ``config``.

    Raises:
        ValueError: ``step`` is not one of :data:`EFFORT_STEPS`.
    """
    if step not in EFFORT_STEPS:
        msg = f'effort step {step!r} is not one of {EFFORT_STEPS}'
        raise ValueError(msg)
    level = EFFORT_STEPS.index(step)
    out: dict[str, Any] = {}
    iterations = config.iterations
    if level >= 3:
        kept = config.iterations // 2 if level >= 5 else -(-2 * config.iterations // 3)  # half, else two thirds up
        iterations = min(max(2, config.min_iterations, kept), config.iterations)
        out['iterations'] = iterations
        out['min_iterations'] = min(config.min_iterations, iterations)
    if level >= 1:
        out['silhouette_every'] = max(config.silhouette_every, iterations)
    if level >= 2:
        out['camera_subset'] = LIVE_CAMERAS if config.camera_subset == 0 else min(config.camera_subset, LIVE_CAMERAS)
    if level >= 4:
        out['limb_search'] = False
    return out


def apply_effort(tracker: Any, config: Any, step: str) -> None:
    """Set ``tracker.config`` to the configured ``config`` with ``step``'s overrides."""
    tracker.config = replace(config, **effort_overrides(config, step))


def idle_steps(config: Any, cameras: int) -> frozenset[str]:
    """The steps that would change nothing for the configured ``config`` on a rig of ``cameras``.

    A step is idle when the tracker it leaves behaves as the one of the step before it: e.g.
    ``camera_subset`` on a rig of at most :data:`LIVE_CAMERAS` cameras (the 4-camera cyclist), or
    ``render_once`` when ``silhouette_every`` already renders once per level. A ladder passing
    through one would spend its late sets on it for nothing (:attr:`EffortLadder.idle`).
    """
    def behaviour(step: str) -> Any:
        cfg = replace(config, **effort_overrides(config, step))
        # A subset of at least the rig's cameras tracks with all of them, as 0 does.
        return replace(cfg, camera_subset=0) if cfg.camera_subset >= cameras else cfg

    seen = [behaviour(step) for step in EFFORT_STEPS]
    return frozenset(step for i, step in enumerate(EFFORT_STEPS) if i and seen[i] == seen[i - 1])


@dataclass
class EffortLadder:
    """Which effort step a live tracker runs at.

    Attributes:
        headroom: a set counts as "in time" when it took at most this fraction of the frame period.
        behind_after: consecutive late sets (or one with dropped sets) before one step down.
        recover_after: sets tracked at a step, none with dropped sets, before one step back up,
            when at least ``recover_share`` of them were in time.
        recover_share: the share of the last ``recover_after`` sets that must be in time to step
            up (before 2026-12-25: all of them, in a row). One set in thirty above 80 % of the
            period then restarted the count. In six live runs of the 4-camera 30 Hz cyclist
            (``bench-nodes --cameras 4 --modes in_process --resolution 640x480 --fps 30 --bag B``)
            that ladder stepped up 0-2 times a run; the sets at the start, slow while the
            velocity is not known yet, had taken it to its lowest step (338-381 of 391 sets
            there). With 0.9, in three runs, it went up once and came back down: live on that
            machine, the step above was too slow for the rig.
        step: index into :data:`EFFORT_STEPS` (0: full).
        floor: the lowest step it goes down to (index; default the last).
        idle: names of steps that change nothing for this tracker (:func:`idle_steps`): gone past
            without stopping, down and up; an idle floor stops at the step above it.
    """

    headroom: float = 0.8
    behind_after: int = 2
    recover_after: int = 30
    recover_share: float = 0.9
    step: int = 0
    floor: int = len(EFFORT_STEPS) - 1
    idle: frozenset[str] = frozenset()
    _late: int = 0
    #: In time or not, of the sets tracked since the last change or dropped set (the last ``recover_after``).
    _recent: deque = field(default_factory=deque)

    @property
    def name(self) -> str:
        """The current step's name."""
        return EFFORT_STEPS[self.step]

    def update(self, process_s: float, period_s: float | None, dropped: int) -> str | None:
        """Account for one tracked set; returns the new step's name when the step changed.

        Args:
            process_s: time the set took from its arrival to the published result (s).
            period_s: the input's frame period (s); None: unknown yet (no change).
            dropped: frame sets dropped since the previous tracked one.
        """
        if period_s is None or period_s <= 0:
            return None
        late = dropped > 0 or process_s > period_s
        self._late = self._late + 1 if late else 0
        if dropped > 0:
            self._recent.clear()
        else:
            self._recent.append(process_s <= self.headroom * period_s)
            while len(self._recent) > self.recover_after:
                self._recent.popleft()
        down = self._next(+1)
        if (dropped > 0 or self._late >= self.behind_after) and down is not None:
            self.step = down
            self._late = 0
            self._recent.clear()
            return self.name
        up = self._next(-1)
        if (len(self._recent) >= self.recover_after and sum(self._recent) >= self.recover_share * self.recover_after
                and up is not None):
            self.step = up
            self._late = 0
            self._recent.clear()
            return self.name
        return None

    def _next(self, direction: int) -> int | None:
        """The next step that is not idle, down (+1, no lower than the floor) or up (-1); None: none."""
        step = self.step + direction
        while 0 < step <= self.floor and EFFORT_STEPS[step] in self.idle:
            step += direction
        return step if 0 <= step <= self.floor and step != self.step else None


@dataclass(frozen=True)
class EffortChange:
    """One step change of a live tracker (what the node logs and counts).

    Attributes:
        before: the step's name before the change.
        after: the new step's name.
        down: True when the effort went down (behind), False when it went back up.
        process_s: the set's processing time that decided it (s).
        period_s: the input's frame period at the time (s; 0 unknown).
        dropped: sets dropped since the previous tracked one.
    """

    before: str
    after: str
    down: bool
    process_s: float
    period_s: float
    dropped: int

    def message(self) -> str:
        """The log line of the change."""
        return (f'effort {self.before} -> {self.after}: {self.process_s * 1e3:.0f} ms per set, input period '
                f'{self.period_s * 1e3:.0f} ms, {self.dropped} set(s) dropped')


@dataclass
class KeepUp:
    """The live tracker's bookkeeping around an :class:`EffortLadder`, one call per tracked set.

    It estimates the input's frame period from the stamps of consecutive tracked sets over the
    sets dropped between them (exponential average), counts the sets tracked at each step
    (``sets_at_<step>``) and the changes (``effort_step_down`` / ``effort_step_up``).
    """

    ladder: EffortLadder = field(default_factory=EffortLadder)
    period_s: float | None = None
    #: The input's frame period when the node knows it (an in-process file source's rate; s):
    #: used instead of the estimate, which the wait for the first result would inflate.
    known_period_s: float | None = None
    _last_stamp_ns: int | None = None
    _dropped_seen: int = 0

    @property
    def step(self) -> str:
        """The current step's name."""
        return self.ladder.name

    def apply(self, core: Any, config: Any, cameras: int) -> None:
        """Run ``core`` (built from the configured ``config``, on ``cameras`` cameras) at the
        current step; the steps that change nothing for it (:func:`idle_steps`) are gone past."""
        self.ladder.idle = idle_steps(config, cameras)
        apply_effort(core, config, self.step)

    def tracked(self, stamp_ns: int, process_s: float, counters: Any) -> EffortChange | None:
        """Account for one tracked set; returns the change when the step changed.

        Args:
            stamp_ns: the set's stamp (ns).
            process_s: time from its arrival to the published result (s).
            counters: the node's counters (reads ``sets_dropped`` and ``source_sets_skipped``; counts the steps).
        """
        # Sets dropped waiting and sets an in-process source went past unread: both are frames of the input.
        dropped_total = counters['sets_dropped'] + counters.get('source_sets_skipped', 0)
        dropped = dropped_total - self._dropped_seen
        if self.known_period_s is not None:
            self.period_s = self.known_period_s
        elif self._last_stamp_ns is not None and stamp_ns > self._last_stamp_ns:
            gap = (stamp_ns - self._last_stamp_ns) / 1e9 / (1 + dropped)
            self.period_s = gap if self.period_s is None else 0.9 * self.period_s + 0.1 * gap
        self._dropped_seen = dropped_total
        self._last_stamp_ns = stamp_ns
        before = self.ladder.name
        counters[f'sets_at_{before}'] += 1
        after = self.ladder.update(process_s, self.period_s, dropped)
        if after is None:
            return None
        down = EFFORT_STEPS.index(after) > EFFORT_STEPS.index(before)
        counters['effort_step_down' if down else 'effort_step_up'] += 1
        return EffortChange(before, after, down, process_s, self.period_s or 0.0, dropped)
