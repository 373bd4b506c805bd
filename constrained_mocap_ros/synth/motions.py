"""Motions with exact ground truth: a pedalling cyclist and a jumping, turning snowboarder.

Each motion is a script giving a *desired* pose at time ``t`` (root motion and joint angles as
smooth functions of time, with seeded variation). The ground-truth pose of every frame is the
closest pose, in the least-squares sense over a few marker points per segment, that satisfies the
model's constraint sets *exactly*: the explicit (hard) solver
:func:`constrained_mocap_ros.solver.explicit.solve_explicit` used as inverse kinematics, warm-started
from the previous frame. So feet stay on the pedals, the pedals on the crank circle, the hands on
the bar, the right boot in its binding (violations ~1e-9 m), while the script decides how the
athlete moves.

Stamps are integer nanoseconds at the rig rate; :meth:`Motion.pose_at` interpolates between frames
(for jittered cameras and motion-blur sub-frames).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose, exp_se3, log_se3, matrix_from_rpy

from .errors import SynthError
from .render import MeshSet

if TYPE_CHECKING:
    from constrained_mocap_ros.model.types import Model

__all__ = [
    'MOTIONS',
    'Motion',
    'constrained_ik',
    'cyclist_motion',
    'make_motion',
    'snowboard_motion',
]

FloatArray = npt.NDArray[np.float64]

#: Marker offsets (m, reference frame) added to each segment's origin to make IK targets: the
#: origin plus three points along the axes fix the segment's position and orientation.
MARKER_OFFSETS = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]])

#: Constraint tolerance of the IK (m): far below the requirement, above the numerical floor
#: (~1e-8 m) of the projection onto redundant point sets.
IK_CONSTRAINT_TOLERANCE = 1e-7

#: Ground-truth requirement (m): every constraint pair of every frame closer than this.
GROUND_TRUTH_TOLERANCE = 1e-4


def _model2world(position: FloatArray, rpy: FloatArray) -> FloatArray:
    g = np.eye(4)
    g[:3, :3] = matrix_from_rpy(rpy)
    g[:3, 3] = position
    return g


@dataclass(frozen=True)
class Motion:
    """A sampled motion with exact ground truth.

    Attributes:
        name: 'cyclist' or 'snowboard'.
        model: the model moved.
        stamps_ns: shape (N,), int64 frame stamps (ns).
        poses: the N ground-truth poses.
        phases: one label per frame (e.g. 'sitting', 'standing', 'hop', 'turn').
        meshes: the model's meshes, concatenated (for rendering).
    """

    name: str
    model: Model
    stamps_ns: npt.NDArray[np.int64]
    poses: tuple[Pose, ...]
    phases: tuple[str, ...]
    meshes: MeshSet = field(repr=False)

    def pose_at(self, stamp_ns: int) -> Pose:
        """The pose at any stamp: joint angles linear, root motion geodesic between frames (clamped)."""
        st = self.stamps_ns
        if len(st) == 1 or stamp_ns <= st[0]:
            return self.poses[0]
        if stamp_ns >= st[-1]:
            return self.poses[-1]
        k = int(np.searchsorted(st, stamp_ns, side='right') - 1)
        a = (stamp_ns - st[k]) / float(st[k + 1] - st[k])
        p0, p1 = self.poses[k], self.poses[k + 1]
        rel = p1.model2world @ np.linalg.inv(p0.model2world)
        root = exp_se3(a * log_se3(rel)) @ p0.model2world
        return Pose(root, (1 - a) * p0.theta + a * p1.theta)

    def constraint_violations(self) -> FloatArray:
        """Max constraint pair distance of each frame (m), shape (N,)."""
        out = np.zeros(len(self.poses))
        for k, pose in enumerate(self.poses):
            d = self.model.constraint_distances(pose)
            out[k] = max((float(v.max()) for v in d.values() if v.size), default=0.0)
        return out

    def max_constraint_violation(self) -> float:
        """Max over frames and pairs of the constraint distance (m)."""
        v = self.constraint_violations()
        return float(v.max()) if v.size else 0.0


def _markers(model: Model, weights: Mapping[str, float]) -> tuple[npt.NDArray[np.intp], FloatArray, FloatArray]:
    """Marker points on every segment (origin + offsets) and their IK weights."""
    tree = model.tree
    segs, pts, wts = [], [], []
    for s, name in enumerate(tree.segment_names):
        w = float(weights.get(name, 1.0))
        if w <= 0:
            continue
        for off in MARKER_OFFSETS:
            segs.append(s)
            pts.append(tree.origins[s] + off)
            wts.append(w)
    return np.asarray(segs, dtype=np.intp), np.asarray(pts), np.asarray(wts)


def constrained_ik(
    model: Model,
    desired: FloatArray,
    start: Pose,
    weights: Mapping[str, float],
    *,
    max_iterations: int = 12,
) -> Pose:
    """The pose closest to the desired segment placements with every constraint exact.

    Args:
        model: the model (its enabled constraint sets are enforced as equalities).
        desired: shape (S, 4, 4), desired reference-to-world motion of every segment (usually the
            forward kinematics of a scripted pose, with some segments overridden, e.g. a flat board).
        start: warm start (the previous frame's solution).
        weights: per-segment marker weights by name (default 1; 0 leaves a segment to the chain).
        max_iterations: solver steps (a warm start needs few; the first frame more).

    Returns:
        The ground-truth pose.

    Raises:
        SynthError: the solver did not reach the constraints to :data:`GROUND_TRUTH_TOLERANCE`.
    """
    from constrained_mocap_ros.solver import PointTargets, SolverConfig
    from constrained_mocap_ros.solver.explicit import solve_explicit

    segs, pts, wts = _markers(model, weights)
    g = np.asarray(desired, dtype=np.float64)[segs]
    world = np.einsum('pij,pj->pi', g[:, :3, :3], pts) + g[:, :3, 3]
    targets = PointTargets(segs, pts, world, wts)
    # Warm-started from the previous frame, a dozen steps reach the scripted pose to < 1e-6 (it only
    # guides the motion); the constraints are met exactly after every step regardless.
    config = SolverConfig(max_iterations=max_iterations, robust_loss='none', pose_change_tolerance=1e-6,
                          hard_constraint_tolerance=IK_CONSTRAINT_TOLERANCE)
    res = solve_explicit(model, start, targets=targets, config=config)
    worst = max((float(v.max()) for v in res.constraint_distances_mm.values() if v.size), default=0.0) * 1e-3
    if not worst < GROUND_TRUTH_TOLERANCE:
        msg = (f'motion of {model.name!r}: inverse kinematics left a constraint violation of {worst * 1e3:.3f} mm '
               f'({res.status})')
        raise SynthError(msg)
    return res.pose


def _scripted(
    name: str,
    model: Model,
    script: Callable[[float], tuple[Pose, FloatArray, str]],
    weights: Mapping[str, float],
    frames: int,
    rate_hz: float,
    start_ns: int,
) -> Motion:
    """Sample ``script(t) -> (desired pose, desired segment motions, phase)`` and solve each frame."""
    if frames < 1:
        msg = f'motion {name!r}: frames must be >= 1, got {frames}'
        raise SynthError(msg)
    period_ns = 1e9 / rate_hz
    stamps = start_ns + np.round(np.arange(frames) * period_ns).astype(np.int64)
    poses, phases = [], []
    for k in range(frames):
        desired, segment2world, phase = script(k / rate_hz)
        if k == 0:
            # The model's initial pose nearly satisfies the constraints: a good branch of the chain
            # (knees forward); the first frame then converges fully onto the script.
            current = model.initial_pose.copy() if model.initial_pose is not None else desired
            current = constrained_ik(model, segment2world, current, weights, max_iterations=200)
        else:
            current = constrained_ik(model, segment2world, current, weights)
        poses.append(current)
        phases.append(phase)
    return Motion(name, model, stamps, tuple(poses), tuple(phases), MeshSet.from_segments(model.segments))


def _smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


class _JointSetter:
    """Builds theta vectors by joint name from a base pose, ignoring names the model lacks."""

    def __init__(self, model: Model, base: Pose) -> None:
        self.index = {n: i for i, n in enumerate(model.joint_names)}
        self.base = np.asarray(base.theta, dtype=np.float64).copy()
        self.lower = model.tree.lower
        self.upper = model.tree.upper

    def theta(self, values: Mapping[str, float]) -> FloatArray:
        th = self.base.copy()
        for name, v in values.items():
            i = self.index.get(name)
            if i is not None:
                th[i] = v
        return np.clip(th, self.lower, self.upper)


def _root(position: npt.ArrayLike, rpy: npt.ArrayLike, pivot: npt.ArrayLike) -> FloatArray:
    """model2world placing the reference point ``pivot`` at ``position``, turned by ``rpy`` about it."""
    g = np.eye(4)
    g[:3, :3] = matrix_from_rpy(rpy)
    g[:3, 3] = np.asarray(position, dtype=np.float64) - g[:3, :3] @ np.asarray(pivot, dtype=np.float64)
    return g


def _about_axis(axis: str, angle: float, point: npt.ArrayLike) -> FloatArray:
    """Rigid rotation by ``angle`` about the world axis 'x', 'y' or 'z' through ``point``."""
    rpy = {'x': (angle, 0.0, 0.0), 'y': (0.0, angle, 0.0), 'z': (0.0, 0.0, angle)}[axis]
    return _root(point, rpy, point)


# ----------------------------------------------------------------------------- cyclist
#: Bike geometry of config/models/cyclist.yaml (world frame): bottom bracket and the shift
#: between the crank's reference coordinates and bike coordinates (reference = bike + shift).
BOTTOM_BRACKET = np.array([0.0, 0.0, 0.30])
CRANK_REFERENCE_SHIFT = np.array([-0.05, -0.02, -0.3125])


@dataclass(frozen=True)
class CyclistScript:
    """Parameters of the pedalling motion (seeded variation is applied by :func:`cyclist_motion`).

    Attributes:
        cadence_rpm: crank revolutions per minute.
        crank_phase: crank angle at t = 0 relative to the model's initial pose (rad; positive =
            pedalling forward; without an initial pose: absolute, 0 = left crank arm forward).
        seat: pelvis-origin position when sitting (m, world).
        seated_pitch: pelvis pitch when sitting (rad, forward tilt positive).
        stand_raise: pelvis raise when standing (m).
        stand_forward: pelvis shift forward when standing (m).
        stand_pitch: extra forward pelvis pitch when standing (rad).
        sit_s: duration of a sitting phase (s).
        stand_s: duration of a standing phase (s).
        transition_s: duration of each sit <-> stand transition (s).
        start_standing_after_s: time the first transition starts (s).
        sway: trunk sway amplitude (rad) sitting; standing multiplies it by 3.
        lean: lumbar flexion (rad) towards the bar.
    """

    cadence_rpm: float = 70.0
    crank_phase: float = 0.0
    seat: tuple[float, float, float] = (-0.17, 0.0, 1.02)
    seated_pitch: float = 0.25
    stand_raise: float = 0.07
    stand_forward: float = 0.14
    stand_pitch: float = 0.2
    sit_s: float = 1.2
    stand_s: float = 1.2
    transition_s: float = 0.4
    start_standing_after_s: float = 0.6
    sway: float = 0.04
    lean: float = 0.55

    def standing(self, t: float) -> float:
        """Standing fraction in [0, 1] at time ``t`` (s), smooth transitions."""
        cycle = self.sit_s + self.stand_s + 2 * self.transition_s
        u = (t - self.start_standing_after_s) % cycle if t >= self.start_standing_after_s else -1.0
        if u < 0:
            return 0.0
        if u < self.transition_s:
            return _smoothstep(u / self.transition_s)
        u -= self.transition_s
        if u < self.stand_s:
            return 1.0
        u -= self.stand_s
        if u < self.transition_s:
            return 1.0 - _smoothstep(u / self.transition_s)
        return 0.0


def cyclist_motion(
    model: Model,
    frames: int,
    *,
    rate_hz: float = 100.0,
    seed: int = 0,
    cadence_rpm: float = 70.0,
    start_ns: int = 0,
    script: CyclistScript | None = None,
) -> Motion:
    """A cyclist pedalling on the static bike, alternating sitting and standing phases.

    Driven: the crank angle (constant cadence with a small seeded variation), the pelvis height,
    forward shift and pitch (standing = raised and forward), trunk sway in step with the pedals, a
    nodding head. Solved per frame by constrained IK: legs and arms follow so that the right foot
    is on its pedal, the axle stays in the bottom bracket and the hands on the grips, exactly.

    Args:
        model: the cyclist model (config/models/cyclist.yaml: joint pedal_l_spindle, segment crank).
        frames: number of frames.
        rate_hz: frame rate (Hz).
        seed: seeds the variation (crank phase, sway, cadence +-3 %, phase timing).
        cadence_rpm: crank revolutions per minute.
        start_ns: stamp of frame 0 (ns).
        script: explicit parameters (seed variation is still applied to crank phase and sway).

    Returns:
        The Motion; phases are 'sitting', 'standing' or 'transition'.
    """
    if cadence_rpm <= 0:
        msg = f'cyclist: cadence_rpm must be positive, got {cadence_rpm!r}'
        raise SynthError(msg)
    tree = model.tree
    for needed in ('crank', 'pelvis', 'torso'):
        tree.segment_index(needed)
    rng = np.random.default_rng([seed, 11])
    base = script or CyclistScript(cadence_rpm=cadence_rpm)
    cadence = base.cadence_rpm * (1.0 + 0.03 * rng.uniform(-1, 1))
    crank_idx = tree.segment_index('crank')
    if model.initial_pose is not None:
        # Start where the model's initial pose has the crank, so the first IK solve is local.
        rot = tree.segment_transforms(model.initial_pose)[crank_idx][:3, :3]
        phase0 = float(np.arctan2(rot[0, 2], rot[0, 0])) + base.crank_phase + rng.uniform(-0.2, 0.2)
    else:
        phase0 = base.crank_phase + rng.uniform(0, 2 * np.pi)
    sway = base.sway * rng.uniform(0.8, 1.2)
    sway_phase = rng.uniform(-0.3, 0.3)
    pivot = tree.origins[tree.segment_index('pelvis')]
    zero = Pose(np.eye(4), np.zeros(tree.n_joints))
    setter = _JointSetter(model, zero)
    omega = 2 * np.pi * cadence / 60.0
    seat = np.asarray(base.seat, dtype=np.float64)
    # The crank's reference coordinates are bike coordinates shifted: undo the shift, then turn.
    unshift = np.eye(4)
    unshift[:3, 3] = -CRANK_REFERENCE_SHIFT

    def crank_angle(t: float) -> float:
        return phase0 + omega * t

    def desired(t: float) -> tuple[Pose, FloatArray, str]:
        s = base.standing(t)
        phi = crank_angle(t)
        # Weight shifts onto the pedal going down: lateral sway at the crank frequency.
        bend = sway * (1 + 2 * s) * np.sin(phi + sway_phase)
        position = seat + np.array([base.stand_forward * s, 0.0,
                                    base.stand_raise * s + 0.012 * s * np.cos(2 * phi)])
        rpy = (0.5 * bend, base.seated_pitch + base.stand_pitch * s, 0.3 * bend)
        root = _root(position, rpy, pivot)
        theta = setter.theta({
            'lumbar_flex': base.lean - 0.15 * s,
            'lumbar_bend': -bend,
            'lumbar_rot': 0.5 * bend,
            'neck_flex': -0.45 + 0.05 * np.sin(2 * phi),
            'hip_l_flex': 1.2, 'hip_r_flex': 1.2,
            'knee_l': 1.3, 'knee_r': 1.3,
            'shoulder_l_flex': 0.9, 'shoulder_r_flex': 0.9,
            'elbow_l': 0.4, 'elbow_r': 0.4,
        })
        pose = Pose(root, theta)
        seg = tree.segment_transforms(pose)
        seg[crank_idx] = _about_axis('y', phi, BOTTOM_BRACKET) @ unshift
        label = 'sitting' if s <= 0.0 else 'standing' if s >= 1.0 else 'transition'
        return pose, seg, label

    weights = {'pelvis': 30.0, 'crank': 300.0, 'torso': 5.0, 'head': 1.0, 'pedal_l': 0.0}
    for name in tree.segment_names:
        if name not in weights:
            weights[name] = 0.05
    return _scripted('cyclist', model, desired, weights, frames, rate_hz, start_ns)



# ----------------------------------------------------------------------------- snowboarder
GRAVITY = 9.81


@dataclass(frozen=True)
class SnowboardScript:
    """Parameters of the jumping and turning motion.

    One hop cycle: crouch (pelvis down), flight (board on a ballistic arc, a jump turn about the
    vertical axis), landing (absorbing crouch), then standing with a slow carving sway.

    Attributes:
        cycle_s: duration of a hop cycle (s).
        crouch_s: crouch before take-off (s).
        flight_s: time in the air (s); the apex is ``g flight^2 / 8`` above the ground.
        landing_s: absorbing crouch after landing (s).
        crouch_depth: pelvis drop in the deepest crouch (m).
        tuck: pelvis drop relative to the board during flight (knees pulled up) (m).
        jump_turn: board yaw change per hop (rad); the direction alternates.
        sway_yaw: yaw amplitude of the carving sway between hops (rad).
        arm_swing: shoulder flexion amplitude (rad).
    """

    cycle_s: float = 1.0
    crouch_s: float = 0.15
    flight_s: float = 0.38
    landing_s: float = 0.17
    crouch_depth: float = 0.12
    tuck: float = 0.07
    jump_turn: float = np.pi / 2
    sway_yaw: float = 0.18
    arm_swing: float = 0.6


def snowboard_motion(
    model: Model,
    frames: int,
    *,
    rate_hz: float = 100.0,
    seed: int = 0,
    start_ns: int = 0,
    script: SnowboardScript | None = None,
) -> Motion:
    """A snowboarder hopping and turning on the spot (paper sec. 4.2: jumping around on a table cloth).

    Driven: the board's height (ballistic hops) and yaw (jump turns and sway), the pelvis height
    (crouch, tuck), trunk and arm motion. The legs are solved by constrained IK: the board stays
    rigid to the left foot (tree) and the right boot in its binding (three point pairs, exact).

    Args:
        model: the snowboarder model (segment board rigid to foot_l, constraint right_boot_binding).
        frames: number of frames.
        rate_hz: frame rate (Hz).
        seed: seeds the variation (hop heights, turn directions, arm phases).
        start_ns: stamp of frame 0 (ns).
        script: explicit parameters.

    Returns:
        The Motion; phases are 'crouch', 'flight', 'landing' or 'stand'.
    """
    tree = model.tree
    for needed in ('board', 'pelvis'):
        tree.segment_index(needed)
    if model.initial_pose is None:
        msg = f'snowboarder model {model.name!r} needs an initial_pose (standing on the board)'
        raise SynthError(msg)
    sc = script or SnowboardScript()
    rng = np.random.default_rng([seed, 23])
    n_hops = int(np.ceil(frames / rate_hz / sc.cycle_s)) + 1
    hop_scale = rng.uniform(0.8, 1.15, n_hops)
    turn_sign = np.where(rng.random(n_hops) < 0.5, -1.0, 1.0)
    arm_phase = rng.uniform(0, 2 * np.pi, 2)
    base = model.initial_pose
    board_idx = tree.segment_index('board')
    seg0 = tree.segment_transforms(base)
    centre = seg0[board_idx][:3, :3] @ tree.origins[board_idx] + seg0[board_idx][:3, 3]
    setter = _JointSetter(model, base)
    # Yaw after k completed hops.
    yaw_after = np.concatenate([[0.0], np.cumsum(turn_sign * sc.jump_turn)])

    def hop_state(t: float) -> tuple[float, float, float, str]:
        """(board height, pelvis drop, yaw, phase) at time t."""
        k = int(t // sc.cycle_s)
        u = t - k * sc.cycle_s
        flight = sc.flight_s * np.sqrt(hop_scale[k])
        yaw0 = yaw_after[k]
        sway = sc.sway_yaw * np.sin(2 * np.pi * t / (2 * sc.cycle_s) + arm_phase[0])
        if u < sc.crouch_s:
            return 0.0, sc.crouch_depth * _smoothstep(u / sc.crouch_s), yaw0 + sway, 'crouch'
        u -= sc.crouch_s
        if u < flight:
            v0 = GRAVITY * flight / 2
            z = v0 * u - GRAVITY * u * u / 2
            a = u / flight
            drop = sc.crouch_depth * (1 - _smoothstep(min(a * 4, 1.0))) + sc.tuck * np.sin(np.pi * a)
            return z, drop, yaw0 + turn_sign[k] * sc.jump_turn * _smoothstep(a) + sway, 'flight'
        u -= flight
        yaw1 = yaw_after[k + 1] + sway
        if u < sc.landing_s:
            return 0.0, sc.crouch_depth * np.sin(np.pi * u / sc.landing_s), yaw1, 'landing'
        return 0.0, 0.0, yaw1, 'stand'

    def desired(t: float) -> tuple[Pose, FloatArray, str]:
        z, drop, yaw, label = hop_state(t)
        turn = _about_axis('z', yaw, centre)
        lift = np.eye(4)
        lift[2, 3] = z
        board = lift @ turn
        pelvis_motion = board.copy()
        pelvis_motion[2, 3] -= drop
        # Crouching: lean the pelvis forward a little (about its own y axis).
        pelvis_world = pelvis_motion @ seg0[0]
        root = pelvis_world @ _about_axis('y', 1.2 * drop, tree.origins[0])
        swing = sc.arm_swing * np.sin(2 * np.pi * t / 0.8 + arm_phase[1])
        # Arms open with the height of the hop (0 on the ground, 1 at the apex of a full hop): a
        # step at take-off would move the hands ~0.3 m in one 10 ms frame, faster than any athlete.
        air = float(np.clip(z / (GRAVITY * sc.flight_s**2 / 8.0), 0.0, 1.0))
        theta = setter.theta({
            'lumbar_flex': 0.15 + 1.5 * drop,
            'lumbar_rot': -0.3 * np.sin(2 * np.pi * t / 1.6 + arm_phase[0]),
            'neck_rot': 0.2 * np.sin(2 * np.pi * t / 1.3),
            'shoulder_l_flex': 0.2 + swing, 'shoulder_r_flex': 0.2 - swing,
            'shoulder_l_abd': 0.3 + 0.6 * air, 'shoulder_r_abd': 0.3 + 0.6 * air,
            'elbow_l': 0.5 + 0.3 * np.cos(2 * np.pi * t / 0.8), 'elbow_r': 0.5 - 0.3 * np.cos(2 * np.pi * t / 0.8),
            'knee_l': 0.45 + 3 * drop, 'knee_r': 0.45 + 3 * drop,
            'hip_l_flex': 0.3 + 2 * drop, 'hip_r_flex': 0.3 + 2 * drop,
        })
        pose = Pose(root, theta)
        seg = tree.segment_transforms(pose)
        seg[board_idx] = board @ seg0[board_idx]
        return pose, seg, label

    weights = {'board': 30.0, 'pelvis': 30.0, 'torso': 5.0, 'head': 1.0}
    for name in tree.segment_names:
        if name not in weights:
            weights[name] = 2.0 if any(p in name for p in ('arm', 'hand')) else 0.05
    return _scripted('snowboard', model, desired, weights, frames, rate_hz, start_ns)


#: Motion generators by scene name.
MOTIONS: dict[str, tuple[str, Callable[..., Motion]]] = {}


def make_motion(scene: str, *, frames: int, rate_hz: float = 100.0, seed: int = 0, start_ns: int = 0,
                **options: float) -> Motion:
    """Load the scene's model and generate its motion.

    Args:
        scene: 'cyclist' or 'snowboard'.
        frames: number of frames.
        rate_hz: frame rate (Hz).
        seed: seeds the variation.
        start_ns: stamp of frame 0 (ns).
        **options: passed to the generator (e.g. ``cadence_rpm`` for the cyclist).

    Returns:
        The Motion.

    Raises:
        SynthError: unknown scene.
    """
    from constrained_mocap_ros.model import load_model

    if scene not in MOTIONS:
        msg = f'motion for scene {scene!r} unknown, expected one of {sorted(MOTIONS)}'
        raise SynthError(msg)
    model_name, generator = MOTIONS[scene]
    return generator(load_model(model_name), frames, rate_hz=rate_hz, seed=seed, start_ns=start_ns, **options)


MOTIONS['cyclist'] = ('cyclist', cyclist_motion)
MOTIONS['snowboard'] = ('snowboarder', snowboard_motion)
