"""Kinematic trees: a free 6-DOF root motion and revolute joint twists (paper eq. 3).

Coordinates: every joint axis, joint point and surface point is given in the *reference
configuration* (the model frame at zero joint angles). A point ``X`` on segment ``s`` moves to

    X' = model2world * prod_{j in J(s)} exp(theta_j xi_j^) * X,

where ``J(s)`` is the ordered list of joints from the root to ``s`` and ``xi_j = (omega_j, -omega_j x q_j)``.
The pose is ``chi = (model2world, theta)``; its increments are ``6 + n`` numbers: a world-frame twist
``[omega, v]`` that left-multiplies ``model2world``, then one angle increment per joint.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kernels import loaded_kernels

from .errors import KinematicsError
from .se3 import exp_se3, hat3, joint_twist

__all__ = ['Joint', 'KinematicTree', 'Pose']

FloatArray = npt.NDArray[np.float64]

# Tolerance on |axis| - 1 for a joint axis to count as unit length.
UNIT_AXIS_TOLERANCE = 1e-6
#: Forward-kinematics results kept per tree (see ``KinematicTree._forward``).
FK_CACHE_SIZE = 16


@dataclass(frozen=True)
class Joint:
    """A revolute (zero-pitch) joint.

    Attributes:
        name: unique joint name; also its JointState and URDF name.
        segment: index of the segment this joint moves (with its whole subtree).
        axis: unit axis, shape (3,), reference configuration.
        point: a point on the axis, shape (3,), in metres, reference configuration.
        lower: lower limit (rad).
        upper: upper limit (rad).
    """

    name: str
    segment: int
    axis: tuple[float, float, float]
    point: tuple[float, float, float]
    lower: float = -np.pi
    upper: float = np.pi


@dataclass(frozen=True)
class Pose:
    """A pose of a kinematic tree.

    Attributes:
        model2world: shape (4, 4), the free root motion ``exp(theta xi^)`` as a matrix.
        theta: shape (n,), joint angles (rad), in the tree's joint order.
    """

    model2world: FloatArray
    theta: FloatArray = field(default_factory=lambda: np.zeros(0))

    def copy(self) -> Pose:
        """Deep copy (the arrays of a frozen Pose are still mutable numpy arrays)."""
        return Pose(self.model2world.copy(), self.theta.copy())


class KinematicTree:
    """An open kinematic tree of rigid segments joined by revolute joints.

    Args:
        segment_names: names of the S segments, parents before children.
        parents: parent index of each segment, -1 for the root (exactly one root, index 0).
        joints: the n joints; a segment's joints apply in the order listed, parent side first.
        origins: shape (S, 3), the origin of each segment's frame in the reference configuration
            (for TF output); defaults to the first joint point of the segment, or zero for the root.
    """

    def __init__(
        self,
        segment_names: Sequence[str],
        parents: Sequence[int],
        joints: Sequence[Joint],
        *,
        origins: npt.ArrayLike | None = None,
    ) -> None:
        self.segment_names = tuple(segment_names)
        self.parents = tuple(int(p) for p in parents)
        self.joints = tuple(joints)
        nseg = len(self.segment_names)
        if nseg == 0:
            raise KinematicsError('a kinematic tree needs at least one segment')
        if len(self.parents) != nseg:
            msg = f'{len(self.parents)} parents given for {nseg} segments'
            raise KinematicsError(msg)
        if self.parents[0] != -1 or any(p == -1 for p in self.parents[1:]):
            raise KinematicsError('segment 0 must be the only root (parent -1)')
        for i, p in enumerate(self.parents[1:], start=1):
            if not 0 <= p < i:
                msg = f'segment {self.segment_names[i]!r}: parent index {p} must come before it'
                raise KinematicsError(msg)
        for j in self.joints:
            if not 0 < j.segment < nseg:
                msg = f'joint {j.name!r}: segment index {j.segment} is not a non-root segment'
                raise KinematicsError(msg)
            if abs(np.linalg.norm(j.axis) - 1.0) > UNIT_AXIS_TOLERANCE:
                msg = f'joint {j.name!r}: axis {j.axis} is not unit length'
                raise KinematicsError(msg)

        self.n_joints = len(self.joints)
        #: ``'numpy'``: the forward kinematics in numpy only; otherwise compiled where the
        #: kernels are loaded (:meth:`_forward_uncached`).
        self.kernels = 'auto'
        self._fk_cache: dict[bytes, tuple[FloatArray, FloatArray]] = {}
        self._twist_cache: dict[bytes, FloatArray] = {}
        self._step_args: tuple[FloatArray, ...] | None = None
        self.n_dof = 6 + self.n_joints
        self.joint_names = tuple(j.name for j in self.joints)
        self.axes = np.array([j.axis for j in self.joints], dtype=np.float64).reshape(-1, 3)
        self.points = np.array([j.point for j in self.joints], dtype=np.float64).reshape(-1, 3)
        self.twists = joint_twist(self.axes, self.points)
        self.lower = np.array([j.lower for j in self.joints], dtype=np.float64)
        self.upper = np.array([j.upper for j in self.joints], dtype=np.float64)
        # Joints of each segment, in application order.
        self.segment_joints: tuple[tuple[int, ...], ...] = tuple(
            tuple(k for k, j in enumerate(self.joints) if j.segment == s) for s in range(nseg)
        )
        # affects[s, j]: joint j lies on the path from the root to segment s.
        affects = np.zeros((nseg, self.n_joints), dtype=bool)
        for s in range(1, nseg):
            affects[s] = affects[self.parents[s]]
            affects[s, list(self.segment_joints[s])] = True
        self.affects = affects
        self._prepare_forward()
        if origins is None:
            org = np.zeros((nseg, 3))
            for s in range(1, nseg):
                if self.segment_joints[s]:
                    org[s] = self.points[self.segment_joints[s][0]]
            self.origins = org
        else:
            self.origins = np.asarray(origins, dtype=np.float64).reshape(nseg, 3)

    # ------------------------------------------------------------------ poses
    def zero_pose(self) -> Pose:
        """The reference configuration: identity root motion, all joint angles zero."""
        return Pose(np.eye(4), np.zeros(self.n_joints))

    def segment_index(self, name: str) -> int:
        """Index of a segment by name."""
        try:
            return self.segment_names.index(name)
        except ValueError:
            msg = f'no segment named {name!r}'
            raise KinematicsError(msg) from None

    def _key(self, pose: Pose) -> bytes:
        """Cache key of a pose (its bytes), after checking its joint count."""
        theta = np.asarray(pose.theta, dtype=np.float64)
        if theta.shape != (self.n_joints,):
            msg = f'pose has {theta.shape} joint angles, the tree has {self.n_joints} joints'
            raise KinematicsError(msg)
        return np.asarray(pose.model2world, dtype=np.float64).tobytes() + theta.tobytes()

    def _forward(self, pose: Pose) -> tuple[FloatArray, FloatArray]:
        """Reference-to-world transform of every segment and of every joint (after that joint).

        The last few results are kept, keyed by the pose's bytes (a tracker frame asks for the
        same pose's transforms several times: silhouettes, Jacobians, step bounds); the cached
        arrays are read-only and the public methods return copies or new arrays.
        """
        key = self._key(pose)
        cache = self._fk_cache
        hit = cache.get(key)
        if hit is not None:
            return hit
        m2w = np.asarray(pose.model2world, dtype=np.float64)
        theta = np.asarray(pose.theta, dtype=np.float64)
        out = self._forward_uncached(m2w, theta)
        for a in out:
            a.flags.writeable = False
        if len(cache) >= FK_CACHE_SIZE:
            cache.clear()
        cache[key] = out
        return out

    def _prepare_forward(self) -> None:
        """What forward kinematics needs besides the pose, computed once per tree.

        Revolute joints: ``exp(theta xi^)`` turns by ``theta |omega|`` about the line through ``q``:
        rotation ``R = I + sin K + (1 - cos) K^2`` (``K`` the unit axis' skew matrix), translation
        ``(I - R) q``; only ``sin`` and ``cos`` depend on the pose. The chain products are grouped
        by depth: the motion after joint j is ``M[pred(j)] @ exp_j`` with ``pred(j)`` the joint
        before it on its path (or the root motion), and all joints of one depth are one batched
        product. ``M`` keeps the joints in depth order (``_fk_order``), the root motion last.
        """
        n, nseg = self.n_joints, len(self.segment_names)
        norms = np.linalg.norm(self.axes, axis=1)
        self._axis_scale = norms
        self._axis_hat = hat3(self.axes / np.where(norms > 0, norms, 1.0)[:, None])
        self._axis_hat2 = self._axis_hat @ self._axis_hat
        pred = np.full(n, -1, dtype=np.intp)  # -1: the root motion
        depth = np.zeros(n, dtype=np.intp)
        source = np.full(nseg, -1, dtype=np.intp)  # joint whose motion a segment has; -1: the root's
        for s in range(1, nseg):
            prev = source[self.parents[s]]
            for j in self.segment_joints[s]:
                pred[j] = prev
                depth[j] = depth[prev] + 1 if prev >= 0 else 1
                prev = j
            source[s] = prev
        order = np.argsort(depth, kind='stable')  # joints in depth order
        position = np.empty(n + 1, dtype=np.intp)
        position[order] = np.arange(n)
        position[-1] = n  # the root motion
        bounds = np.searchsorted(depth[order], np.arange(1, int(depth.max(initial=0)) + 2))
        self._fk_order = order
        self._fk_levels = tuple((int(lo), int(hi), position[pred[order[lo:hi]]]) for lo, hi in zip(bounds[:-1], bounds[1:]))
        self._fk_joint_position = position[:n]
        self._fk_segment_position = position[source]
        # The compiled kernel's inputs (joints in depth order, C-contiguous).
        self._fk_kernel_args = (
            np.ascontiguousarray(self._axis_hat[order]), np.ascontiguousarray(self._axis_hat2[order]),
            np.ascontiguousarray(self.points[order]), np.ascontiguousarray(position[pred[order]], np.int64),
            np.ascontiguousarray(self._fk_segment_position, np.int64), np.ascontiguousarray(self._fk_joint_position, np.int64),
        )

    def step_kernel_args(self) -> tuple[FloatArray, ...]:
        """The tree's arrays as the compiled solver step takes them
        (:func:`constrained_mocap_ros.kernels.numba_impl.lm_step`, made once): the axis norms, the
        depth order, the forward kinematics' arrays (:meth:`_prepare_forward`), the unit axes, the
        joint twists' linear parts and ``affects`` as 0 / 1."""
        if self._step_args is None:
            self._step_args = (
                np.ascontiguousarray(self._axis_scale, np.float64), np.ascontiguousarray(self._fk_order, np.int64),
                *self._fk_kernel_args, np.ascontiguousarray(self.axes, np.float64),
                np.ascontiguousarray(self.twists[:, 3:], np.float64), np.ascontiguousarray(self.affects, np.float64))
        return self._step_args

    def _forward_uncached(self, model2world: FloatArray, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The motions of :meth:`_forward`: numpy, or where the compiled kernels are loaded
        (:func:`~constrained_mocap_ros.kernels.loaded_kernels`) and :attr:`kernels` is not
        ``'numpy'``, :func:`~constrained_mocap_ros.kernels.numba_impl.forward_kinematics` (the same
        roundings: bit-equal where numpy's BLAS fuses its products; ~15 us instead of 160-360 us)."""
        n = self.n_joints
        angle = (theta * self._axis_scale)[self._fk_order]
        kern = loaded_kernels() if self.kernels != 'numpy' and n else None
        if kern is not None and np.shape(model2world) == (4, 4):  # (the kernel does not check shapes)
            hat, hat2, q, pred, seg_pos, joint_pos = self._fk_kernel_args
            return kern.forward_kinematics(np.sin(angle), np.cos(angle), hat, hat2, q,
                                           np.ascontiguousarray(model2world, np.float64), pred, seg_pos, joint_pos)
        stack = np.empty((n + 1, 4, 4))  # joints in depth order, then the root motion
        stack[n] = model2world
        exp = np.zeros((n, 4, 4))
        rot = exp[:, :3, :3]
        np.multiply(np.sin(angle)[:, None, None], self._axis_hat[self._fk_order], out=rot)
        rot += (1.0 - np.cos(angle))[:, None, None] * self._axis_hat2[self._fk_order]
        rot[:, [0, 1, 2], [0, 1, 2]] += 1.0
        q = self.points[self._fk_order]
        exp[:, :3, 3] = q - (rot @ q[:, :, None])[:, :, 0]
        exp[:, 3, 3] = 1.0
        for lo, hi, pred in self._fk_levels:
            np.matmul(stack[pred], exp[lo:hi], out=stack[lo:hi])
        return stack[self._fk_segment_position], stack[self._fk_joint_position]

    def segment_transforms(self, pose: Pose) -> FloatArray:
        """Reference-to-world motion of each segment, shape (S, 4, 4) (eq. 3 without the point)."""
        return self._forward(pose)[0].copy()

    def segment_frames(self, pose: Pose) -> FloatArray:
        """Each segment's own frame (origin at ``origins[s]``) to world, shape (S, 4, 4), for TF."""
        seg = self._forward(pose)[0]
        frames = seg.copy()
        frames[:, :3, 3] = np.einsum('sij,sj->si', seg[:, :3, :3], self.origins) + seg[:, :3, 3]
        return frames

    def world_joint_axes(self, pose: Pose) -> tuple[FloatArray, FloatArray]:
        """Current world axis and point of every joint: two arrays of shape (n, 3)."""
        _, after = self._forward(pose)
        rot = after[:, :3, :3]
        axes = (rot @ self.axes[:, :, None])[:, :, 0]
        points = (rot @ self.points[:, :, None])[:, :, 0] + after[:, :3, 3]
        return axes, points

    def world_joint_twists(self, pose: Pose) -> FloatArray:
        """Current world twist ``(omega', -omega' x q')`` of every joint, shape (n, 6).

        The joint twist moved by the motion before it: ``omega' = R omega``, ``-omega' x q' = R v
        + t x omega'`` with ``v = -omega x q``; kept with the pose's forward kinematics (the
        Jacobians of one pose ask for it several times); the returned array is read-only.
        """
        key = self._key(pose)
        hit = self._twist_cache.get(key)
        if hit is not None:
            return hit
        _, after = self._forward(pose)
        rot, t = after[:, :3, :3], after[:, :3, 3]
        out = np.empty((self.n_joints, 6))
        w = out[:, :3]
        w[...] = (rot @ self.axes[:, :, None])[:, :, 0]
        out[:, 3:] = (rot @ self.twists[:, 3:, None])[:, :, 0]
        out[:, 3] += t[:, 1] * w[:, 2] - t[:, 2] * w[:, 1]
        out[:, 4] += t[:, 2] * w[:, 0] - t[:, 0] * w[:, 2]
        out[:, 5] += t[:, 0] * w[:, 1] - t[:, 1] * w[:, 0]
        out.flags.writeable = False
        if len(self._twist_cache) >= FK_CACHE_SIZE:
            self._twist_cache.clear()
        self._twist_cache[key] = out
        return out

    def transform_points(self, pose: Pose, segments: npt.ArrayLike, points: npt.ArrayLike) -> FloatArray:
        """Move reference-configuration points to the world.

        Args:
            pose: the pose.
            segments: shape (P,), segment index of each point.
            points: shape (P, 3), reference-configuration coordinates (m).

        Returns:
            shape (P, 3), world coordinates (m).
        """
        seg = self._forward(pose)[0]
        s = np.asarray(segments, dtype=np.intp)
        p = np.asarray(points, dtype=np.float64)
        return np.einsum('pij,pj->pi', seg[s, :3, :3], p) + seg[s, :3, 3]

    # --------------------------------------------------------------- derivatives
    def point_jacobian(
        self, pose: Pose, segments: npt.ArrayLike, world_points: npt.ArrayLike
    ) -> FloatArray:
        """Derivative of moved points with respect to the 6 + n pose increments.

        For the root twist ``[omega, v]``: ``dX = omega x X + v``; for joint j on the point's chain:
        ``dX = omega_j' x (X - q_j')`` with the joint's current world axis and point (the joint twist
        moved to its place by the adjoint of the motion before it).

        Args:
            pose: the pose the points are at.
            segments: shape (P,), segment index of each point.
            world_points: shape (P, 3), the points' current world positions (m).

        Returns:
            shape (P, 3, 6 + n).
        """
        x = np.asarray(world_points, dtype=np.float64)
        s = np.asarray(segments, dtype=np.intp)
        jac = np.empty((x.shape[0], 3, self.n_dof))
        # Point velocity under a world twist [omega, v]: omega x X + v = -[X]x omega + v.
        neg_hat = jac[:, :, :3]
        neg_hat[...] = -hat3(x)
        jac[:, :, 3:6] = np.eye(3)
        if self.n_joints:
            twists = self.world_joint_twists(pose)
            cols = jac[:, :, 6:]
            np.matmul(neg_hat, twists[:, :3].T, out=cols)
            cols += twists[:, 3:].T
            cols *= self.affects[s][:, None, :]
        return jac

    def apply_increment(self, pose: Pose, chi: npt.ArrayLike, *, clamp_limits: bool = False) -> Pose:
        """New pose after the increments ``chi`` (shape (6 + n,)): Rodrigues for the root twist."""
        c = np.asarray(chi, dtype=np.float64)
        model2world = exp_se3(c[:6]) @ pose.model2world
        theta = pose.theta + c[6:]
        if clamp_limits:
            theta = np.clip(theta, self.lower, self.upper)
        return Pose(model2world, theta)
