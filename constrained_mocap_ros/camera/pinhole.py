"""Pinhole camera with OpenCV / ROS distortion models.

Conventions:
    * Pixel coordinates follow OpenCV and sensor_msgs/CameraInfo: ``(u, v)`` with ``u`` to the
      right and ``v`` down, the centre of the top-left pixel at ``(0, 0)``.
    * The camera frame is the ROS optical frame ``<name>_optical``: z forward, x right, y down.
    * ``camera2world`` (4x4) maps points in the optical frame to the world frame (REP 103, z up);
      ``world2camera`` is its inverse. The camera centre is the translation of ``camera2world``.
    * Distortion models (sensor_msgs/distortion_models): ``plumb_bob`` with
      ``D = (k1, k2, p1, p2, k3)``, ``rational_polynomial`` with
      ``D = (k1, k2, p1, p2, k3, k4, k5, k6)`` (the same coefficient order as OpenCV),
      ``equidistant`` (fisheye, OpenCV's ``cv2.fisheye``) with ``D = (k1, k2, k3, k4)``, or
      ``none`` with an empty ``D``.
    * The intrinsic matrix ``K`` has no skew (``K[0, 1] == 0``), as OpenCV's projection assumes.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
import re
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from .errors import CameraError

__all__ = [
    'DISTORTION_MODELS',
    'Camera',
    'Projection',
    'check_intrinsics_plausible',
    'check_rotation',
    'look_at',
]

FloatArray = npt.NDArray[np.float64]

#: Number of coefficients of each supported distortion model.
DISTORTION_MODELS: dict[str, int] = {'none': 0, 'plumb_bob': 5, 'rational_polynomial': 8, 'equidistant': 4}

#: Largest ratio of focal length to image size (and of |cx|, |cy| to width, height) accepted.
MAX_FOCAL_RATIO = 1000.0

#: Points closer than this to the image plane (z in the optical frame, m) count as not in front.
MIN_DEPTH = 1e-6

#: Tolerance of the orthonormality check of a rotation matrix (max abs of R^T R - I).
ORTHONORMAL_TOL = 1e-6

#: Undistortion: iteration count and tolerance of cv2.undistortPoints (its default is 5 iterations,
#: too few for sub-micro-pixel ray round trips with rational_polynomial).
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)

_NAME_RE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')


class Projection(NamedTuple):
    """Result of :meth:`Camera.project_with_depth`.

    Attributes:
        pixels: shape (N, 2), distorted pixel coordinates (px); NaN where not in front.
        depth: shape (N,), z of each point in the optical frame (m).
        in_front: shape (N,), bool, ``depth > MIN_DEPTH``.
    """

    pixels: FloatArray
    depth: FloatArray
    in_front: npt.NDArray[np.bool_]


def undistort_points(pixels: npt.ArrayLike, K: npt.ArrayLike, D: npt.ArrayLike, criteria: tuple, *,
                     fisheye: bool = False) -> FloatArray:
    """Undistorted normalised coordinates of distorted pixels, iterated to ``criteria``.

    OpenCV 4.x takes the termination criteria through ``cv2.undistortPointsIter``, OpenCV 5 through
    ``cv2.undistortPoints(..., criteria=)``; both run the same iteration.

    Args:
        pixels: shape (N, 2), distorted pixel coordinates (px).
        K: shape (3, 3), camera matrix.
        D: distortion coefficients (OpenCV order).
        criteria: ``(type, max_count, epsilon)``.
        fisheye: the equidistant model (``cv2.fisheye``; OpenCV before 4.7 has no criteria there
            and runs its fixed iteration).

    Returns:
        shape (N, 2), ``(x/z, y/z)`` in the optical frame.
    """
    px = np.ascontiguousarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    K = np.asarray(K, dtype=np.float64)
    D = np.asarray(D, dtype=np.float64)
    if fisheye:
        try:
            out = cv2.fisheye.undistortPoints(px, K, D, criteria=criteria)
        except cv2.error:  # OpenCV 4.6: no criteria argument
            out = cv2.fisheye.undistortPoints(px, K, D)
    elif hasattr(cv2, 'undistortPointsIter'):
        out = cv2.undistortPointsIter(px, K, D, None, None, criteria)
    else:
        out = cv2.undistortPoints(px, K, D, R=None, P=None, criteria=criteria)
    return out.reshape(-1, 2).astype(np.float64)


def check_intrinsics_plausible(k: FloatArray, width: int, height: int, *, where: str) -> None:
    """Refuse focal lengths and principal points no real camera has (fx = 1e300 px).

    Bounds: ``max(width, height) / MAX_FOCAL_RATIO <= fx, fy <= max(width, height) * MAX_FOCAL_RATIO``
    (1000 x the image size is a 0.06 deg field of view) and ``|cx| <= MAX_FOCAL_RATIO * width``,
    ``|cy| <= MAX_FOCAL_RATIO * height``; they keep every projected coordinate finite and moderate.

    Args:
        k: shape (3, 3), intrinsic matrix (px), finite with positive fx, fy.
        width, height: image size (px).
        where: the camera or file, for the message.

    Raises:
        CameraError: a value outside the bounds.
    """
    size = max(width, height)
    lo, hi = size / MAX_FOCAL_RATIO, size * MAX_FOCAL_RATIO
    if not (lo <= k[0, 0] <= hi and lo <= k[1, 1] <= hi):
        msg = (f'{where}: focal length fx={float(k[0, 0])!r}, fy={float(k[1, 1])!r} px is not plausible for a '
               f'{width}x{height} image (allowed {lo:g} to {hi:g} px)')
        raise CameraError(msg)
    if not (abs(k[0, 2]) <= MAX_FOCAL_RATIO * width and abs(k[1, 2]) <= MAX_FOCAL_RATIO * height):
        msg = f'{where}: principal point cx={float(k[0, 2])!r}, cy={float(k[1, 2])!r} px is far outside the {width}x{height} image'
        raise CameraError(msg)


def check_rotation(rotation: npt.ArrayLike, *, where: str) -> FloatArray:
    """Validate a rotation matrix.

    Args:
        rotation: shape (3, 3).
        where: names the file and field for the error message.

    Returns:
        The rotation as a float64 array, shape (3, 3).

    Raises:
        CameraError: not 3x3, not finite, not orthonormal, or a reflection (det < 0).
    """
    rot = np.asarray(rotation, dtype=np.float64)
    if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
        msg = f'{where}: rotation must be a finite 3x3 matrix, got {rot.tolist()!r}'
        raise CameraError(msg)
    err = float(np.max(np.abs(rot.T @ rot - np.eye(3))))
    if err > ORTHONORMAL_TOL:
        msg = (
            f'{where}: rotation is not orthonormal (max |R^T R - I| = {err:.3g} > '
            f'{ORTHONORMAL_TOL:g}): {rot.tolist()!r}'
        )
        raise CameraError(msg)
    if np.linalg.det(rot) < 0:
        msg = f'{where}: rotation is a reflection (det < 0): {rot.tolist()!r}'
        raise CameraError(msg)
    return rot


def _readonly(arr: npt.ArrayLike, shape: tuple[int, ...] | None = None) -> FloatArray:
    out = np.array(arr, dtype=np.float64, copy=True)
    if shape is not None:
        out = out.reshape(shape)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera of a rig: intrinsics, distortion, extrinsics and rate.

    All methods are vectorised over N points or pixels.

    Attributes:
        name: camera name, a valid ROS name token (topics ``/<name>/image_raw``).
        width: image width (px).
        height: image height (px).
        K: shape (3, 3), intrinsic matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` (px).
        distortion_model: ``'plumb_bob'``, ``'rational_polynomial'``, ``'equidistant'`` or ``'none'``.
        D: shape (5,), (8,), (4,) or (0,), distortion coefficients in OpenCV / ROS order.
        camera2world: shape (4, 4), pose of the optical frame in the world (m).
        rate_hz: frame rate (Hz).
        frame_id: TF frame of the images; ``<name>_optical`` when left empty.

    Raises:
        CameraError: on construction with invalid values (the message names the field and value).
    """

    name: str
    width: int
    height: int
    K: FloatArray
    distortion_model: str = 'none'
    D: FloatArray = field(default_factory=lambda: np.zeros(0))
    camera2world: FloatArray = field(default_factory=lambda: np.eye(4))
    rate_hz: float = 100.0
    frame_id: str = ''

    def __post_init__(self) -> None:
        where = f'camera {self.name!r}'
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            msg = f'camera name must match {_NAME_RE.pattern} (a ROS name token), got {self.name!r}'
            raise CameraError(msg)
        for attr in ('width', 'height'):
            value = getattr(self, attr)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                msg = f'{where}: {attr} must be a positive integer, got {value!r}'
                raise CameraError(msg)
            object.__setattr__(self, attr, int(value))
        try:
            k = np.array(self.K, dtype=np.float64).reshape(3, 3)
        except (ValueError, TypeError) as err:
            msg = f'{where}: K must have 9 numbers (3x3), got {self.K!r}'
            raise CameraError(msg) from err
        if not np.all(np.isfinite(k)):
            msg = f'{where}: K must be finite, got {k.tolist()!r}'
            raise CameraError(msg)
        if k[0, 0] <= 0 or k[1, 1] <= 0:
            msg = f'{where}: focal lengths fx, fy must be positive, got fx={k[0, 0]!r}, fy={k[1, 1]!r}'
            raise CameraError(msg)
        check_intrinsics_plausible(k, self.width, self.height, where=where)
        if k[0, 1] != 0 or np.any(k[1:, 0] != 0) or k[2, 1] != 0 or k[2, 2] != 1:
            msg = (
                f'{where}: K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew), '
                f'got {k.tolist()!r}'
            )
            raise CameraError(msg)
        object.__setattr__(self, 'K', _readonly(k))

        model = self.distortion_model
        if model not in DISTORTION_MODELS:
            msg = (
                f'{where}: unknown distortion_model {model!r}, expected one of '
                f'{sorted(DISTORTION_MODELS)}'
            )
            raise CameraError(msg)
        dist = np.asarray(self.D, dtype=np.float64).reshape(-1)
        if dist.size != DISTORTION_MODELS[model]:
            msg = (
                f'{where}: distortion_model {model!r} needs {DISTORTION_MODELS[model]} '
                f'coefficients in D, got {dist.size}: {dist.tolist()!r}'
            )
            raise CameraError(msg)
        if not np.all(np.isfinite(dist)):
            msg = f'{where}: D must be finite, got {dist.tolist()!r}'
            raise CameraError(msg)
        object.__setattr__(self, 'D', _readonly(dist))

        pose = np.asarray(self.camera2world, dtype=np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            msg = f'{where}: camera2world must be a finite 4x4 matrix, got {pose.tolist()!r}'
            raise CameraError(msg)
        if not np.array_equal(pose[3], [0.0, 0.0, 0.0, 1.0]):
            msg = f'{where}: camera2world last row must be [0, 0, 0, 1], got {pose[3].tolist()!r}'
            raise CameraError(msg)
        check_rotation(pose[:3, :3], where=f'{where}: camera2world')
        object.__setattr__(self, 'camera2world', _readonly(pose))

        rate = float(self.rate_hz)
        if not np.isfinite(rate) or rate <= 0:
            msg = f'{where}: rate_hz must be positive, got {self.rate_hz!r}'
            raise CameraError(msg)
        object.__setattr__(self, 'rate_hz', rate)
        if not self.frame_id:
            object.__setattr__(self, 'frame_id', f'{self.name}_optical')

        # Derived quantities, cached once: the dataclass is frozen.
        world2camera = np.eye(4)
        world2camera[:3, :3] = pose[:3, :3].T
        world2camera[:3, 3] = -pose[:3, :3].T @ pose[:3, 3]
        object.__setattr__(self, '_world2camera', _readonly(world2camera))
        # Asked on every back-projection (each camera's forces, every iteration); D is read-only.
        object.__setattr__(self, '_has_distortion', bool(np.any(dist != 0)))

    def __eq__(self, other: object) -> bool:
        """Exact equality of every field (arrays compared element-wise)."""
        if not isinstance(other, Camera):
            return NotImplemented
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray):
                if a.shape != b.shape or not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]

    # ----------------------------------------------------------------------------------------
    # Geometry accessors

    @property
    def fx(self) -> float:
        """Focal length in x (px)."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """Focal length in y (px)."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """Principal point x (px)."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """Principal point y (px)."""
        return float(self.K[1, 2])

    @property
    def size(self) -> tuple[int, int]:
        """Image size ``(width, height)`` (px), the order OpenCV uses."""
        return (self.width, self.height)

    @property
    def world2camera(self) -> FloatArray:
        """shape (4, 4): inverse of ``camera2world``."""
        return self._world2camera  # type: ignore[attr-defined, no-any-return]

    @property
    def center(self) -> FloatArray:
        """shape (3,): camera centre in the world (m)."""
        return self.camera2world[:3, 3].copy()

    @property
    def optical_axis(self) -> FloatArray:
        """shape (3,): unit viewing direction (optical z) in the world."""
        return self.camera2world[:3, 2].copy()

    @property
    def has_distortion(self) -> bool:
        """True if any distortion coefficient is non-zero."""
        return self._has_distortion  # type: ignore[attr-defined, no-any-return]

    # ----------------------------------------------------------------------------------------
    # Projection

    def world_to_camera(self, points_world: npt.ArrayLike) -> FloatArray:
        """Transform world points into the optical frame.

        Args:
            points_world: shape (N, 3), points in the world (m).

        Returns:
            shape (N, 3), points in the optical frame (m).
        """
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        w2c = self.world2camera
        return pts @ w2c[:3, :3].T + w2c[:3, 3]

    def distort_normalized(self, xy: npt.ArrayLike) -> FloatArray:
        """Apply the distortion model to normalised image coordinates ``(x/z, y/z)``.

        Args:
            xy: shape (N, 2), undistorted normalised coordinates.

        Returns:
            shape (N, 2), distorted normalised coordinates.
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.distortion_model == 'none':
            return xy.copy()
        if self.distortion_model == 'equidistant':
            return _distort_equidistant(xy, self.D)
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        r4 = r2 * r2
        r6 = r4 * r2
        d = self.D
        k1, k2, p1, p2, k3 = d[0], d[1], d[2], d[3], d[4]
        radial = 1.0 + k1 * r2 + k2 * r4 + k3 * r6
        if self.distortion_model == 'rational_polynomial':
            radial = radial / (1.0 + d[5] * r2 + d[6] * r4 + d[7] * r6)
        xy2 = 2.0 * x * y
        xd = x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2
        return np.stack([xd, yd], axis=1)

    def camera_to_pixels(self, points_camera: npt.ArrayLike, *, distort: bool = True) -> Projection:
        """Project points given in the optical frame.

        Args:
            points_camera: shape (N, 3), points in the optical frame (m).
            distort: apply the distortion model (False gives ideal pinhole pixels).

        Returns:
            The pixels (N, 2) (NaN where not in front), depths (N,) and in-front mask (N,).
        """
        pc = np.asarray(points_camera, dtype=np.float64).reshape(-1, 3)
        z = pc[:, 2]
        in_front = z > MIN_DEPTH
        with np.errstate(divide='ignore', invalid='ignore'):
            xy = pc[:, :2] / np.where(in_front, z, np.nan)[:, None]
        if distort:
            xy = self.distort_normalized(xy)
        k = self.K
        pixels = np.empty_like(xy)
        pixels[:, 0] = k[0, 0] * xy[:, 0] + k[0, 2]
        pixels[:, 1] = k[1, 1] * xy[:, 1] + k[1, 2]
        return Projection(pixels, z.copy(), in_front)

    def project_with_depth(self, points_world: npt.ArrayLike, *, distort: bool = True) -> Projection:
        """Project world points to pixels and report their depths.

        Args:
            points_world: shape (N, 3), points in the world (m).
            distort: apply the distortion model.

        Returns:
            The pixels (N, 2) (NaN where not in front), depths z in the optical frame (N,) (m)
            and the in-front mask (N,).
        """
        return self.camera_to_pixels(self.world_to_camera(points_world), distort=distort)

    def project(self, points_world: npt.ArrayLike, *, distort: bool = True) -> FloatArray:
        """Project world points to (distorted) pixels; agrees with ``cv2.projectPoints``.

        Args:
            points_world: shape (N, 3), points in the world (m).
            distort: apply the distortion model.

        Returns:
            shape (N, 2), pixels (px); NaN rows for points not in front of the camera.
        """
        return self.project_with_depth(points_world, distort=distort).pixels

    def in_image(self, pixels: npt.ArrayLike, *, margin: float = 0.0) -> npt.NDArray[np.bool_]:
        """Mask of pixels inside the image (NaN pixels are outside).

        Args:
            pixels: shape (N, 2), pixel coordinates (px).
            margin: shrink the image by this many pixels on every side.

        Returns:
            shape (N,), bool.
        """
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        with np.errstate(invalid='ignore'):
            return (
                (px[:, 0] >= -0.5 + margin)
                & (px[:, 0] <= self.width - 0.5 - margin)
                & (px[:, 1] >= -0.5 + margin)
                & (px[:, 1] <= self.height - 0.5 - margin)
            )

    # ----------------------------------------------------------------------------------------
    # Back-projection

    def undistort_pixels(self, pixels: npt.ArrayLike, *, criteria: tuple[int, int, float] | None = None) -> FloatArray:
        """Map distorted pixels to undistorted normalised coordinates with ``cv2.undistortPoints``.

        Args:
            pixels: shape (N, 2), distorted pixel coordinates (px).
            criteria: ``cv2.undistortPoints`` termination criteria ``(type, iterations, eps)``;
                None: :data:`UNDISTORT_CRITERIA` (exact round trips).

        Returns:
            shape (N, 2), normalised coordinates ``(x/z, y/z)`` in the optical frame.
        """
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        if px.shape[0] == 0:
            return np.zeros((0, 2))
        if self.distortion_model == 'none' or not self.has_distortion:
            k = self.K
            return np.stack([(px[:, 0] - k[0, 2]) / k[0, 0], (px[:, 1] - k[1, 2]) / k[1, 1]], axis=1)
        return undistort_points(px, self.K, self.D, UNDISTORT_CRITERIA if criteria is None else criteria,
                                fisheye=self.distortion_model == 'equidistant')

    def pixel_rays(self, pixels: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Back-project pixels to viewing rays in the world.

        Args:
            pixels: shape (N, 2), distorted pixel coordinates (px).

        Returns:
            ``(origins, directions)``: origins shape (N, 3) (the camera centre, m) and unit
            directions shape (N, 3) in the world.
        """
        xy = self.undistort_pixels(pixels)
        dirs_cam = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
        dirs_cam /= np.linalg.norm(dirs_cam, axis=1, keepdims=True)
        dirs = dirs_cam @ self.camera2world[:3, :3].T
        origins = np.broadcast_to(self.camera2world[:3, 3], dirs.shape).copy()
        return origins, dirs

    def plucker_lines(
        self, pixels: npt.ArrayLike, *, criteria: tuple[int, int, float] | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Plücker coordinates of the viewing rays of pixels, in the world.

        A point ``x`` lies on line ``(n, m)`` iff ``x × n - m = 0`` (paper eq. 5), and
        ``||x × n - m||`` is its distance to the line.

        Args:
            pixels: shape (N, 2), distorted pixel coordinates (px).
            criteria: undistortion criteria (see :meth:`undistort_pixels`); a tracker that
                back-projects thousands of points per frame passes fewer iterations.

        Returns:
            ``(n, m)``: unit directions shape (N, 3) and moments ``m = c × n`` shape (N, 3) (m),
            ``c`` the camera centre.
        """
        xy = self.undistort_pixels(pixels, criteria=criteria)
        rot = self.camera2world[:3, :3]
        # R (x, y, 1) normalised in the world: n is a unit vector to round-off, as eq. 5 assumes.
        n = xy @ rot[:, :2].T + rot[:, 2]
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return n, np.cross(self.camera2world[:3, 3], n)

    # ----------------------------------------------------------------------------------------
    # Variants

    def resized(self, width: int, height: int) -> Camera:
        """The same camera delivering images resized to ``width`` x ``height``.

        Pixel centres map as ``u' = (u + 0.5) * sx - 0.5`` (what ``cv2.resize`` does), so
        ``fx' = sx fx`` and ``cx' = (cx + 0.5) sx - 0.5``. Distortion acts on normalised
        coordinates and is unchanged.

        Args:
            width: new width (px).
            height: new height (px).

        Returns:
            A new Camera with scaled K and size.
        """
        if width <= 0 or height <= 0:
            msg = f'camera {self.name!r}: resize target must be positive, got {width}x{height}'
            raise CameraError(msg)
        sx = width / self.width
        sy = height / self.height
        k = np.array(self.K)
        k[0, 0] *= sx
        k[1, 1] *= sy
        k[0, 2] = (k[0, 2] + 0.5) * sx - 0.5
        k[1, 2] = (k[1, 2] + 0.5) * sy - 0.5
        return self.replace(width=int(width), height=int(height), K=k)

    def cropped(self, x: int, y: int, width: int, height: int) -> Camera:
        """The same camera delivering the ``width`` x ``height`` crop whose top-left pixel is ``(x, y)``.

        A crop moves the principal point: ``cx' = cx - x``, ``cy' = cy - y``; focal lengths and
        distortion (on normalised coordinates) are unchanged.

        Args:
            x: first column of the crop (px).
            y: first row of the crop (px).
            width: crop width (px).
            height: crop height (px).

        Returns:
            A new Camera with shifted K and the crop's size.

        Raises:
            CameraError: the crop is empty or not inside the image.
        """
        if x < 0 or y < 0 or width <= 0 or height <= 0 or x + width > self.width or y + height > self.height:
            msg = (
                f'camera {self.name!r}: crop [x={x}, y={y}, width={width}, height={height}] is not inside the '
                f'{self.width}x{self.height} image'
            )
            raise CameraError(msg)
        k = np.array(self.K)
        k[0, 2] -= x
        k[1, 2] -= y
        return self.replace(width=int(width), height=int(height), K=k)

    def scaled(self, factor: float) -> Camera:
        """The same camera at ``factor`` times the resolution (e.g. 0.5 for a pyramid level).

        Args:
            factor: positive scale; the new size is ``round(width * factor)`` etc.

        Returns:
            A new Camera (see :meth:`resized`).
        """
        if not factor > 0:
            msg = f'camera {self.name!r}: scale factor must be positive, got {factor!r}'
            raise CameraError(msg)
        return self.resized(max(1, round(self.width * factor)), max(1, round(self.height * factor)))

    def replace(self, **changes: object) -> Camera:
        """A copy with some fields changed (validated again)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        if 'name' in changes and 'frame_id' not in changes and values['frame_id'] == f'{self.name}_optical':
            values['frame_id'] = ''
        values.update(changes)
        return Camera(**values)  # type: ignore[arg-type]

    def __repr__(self) -> str:
        """Short readable summary."""
        return (
            f'Camera({self.name!r}, {self.width}x{self.height}, fx={self.fx:.2f}, fy={self.fy:.2f}, '
            f'cx={self.cx:.2f}, cy={self.cy:.2f}, {self.distortion_model}, '
            f'center={np.round(self.center, 3).tolist()}, {self.rate_hz:g} Hz)'
        )


def _distort_equidistant(xy: FloatArray, d: FloatArray) -> FloatArray:
    """Fisheye (equidistant) distortion of normalised coordinates, as ``cv2.fisheye.projectPoints``.

    ``theta = atan(r)``, ``theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)``,
    distorted point ``(theta_d / r) (x, y)`` (the point itself at r = 0).

    Args:
        xy: shape (N, 2), undistorted normalised coordinates.
        d: shape (4,), ``(k1, k2, k3, k4)``.

    Returns:
        shape (N, 2), distorted normalised coordinates.
    """
    r = np.hypot(xy[:, 0], xy[:, 1])
    theta = np.arctan(r)
    t2 = theta * theta
    theta_d = theta * (1.0 + t2 * (d[0] + t2 * (d[1] + t2 * (d[2] + t2 * d[3]))))
    with np.errstate(divide='ignore', invalid='ignore'):
        scale = np.where(r > 1e-12, theta_d / r, 1.0)
    return xy * scale[:, None]


def look_at(position: npt.ArrayLike, target: npt.ArrayLike, up: npt.ArrayLike = (0.0, 0.0, 1.0)) -> FloatArray:
    """``camera2world`` of an optical frame at ``position`` looking at ``target``.

    Optical z points at the target, x to the right of the view and y down (so that world
    ``up`` appears upwards in the image).

    Args:
        position: shape (3,), camera centre in the world (m).
        target: shape (3,), a point on the optical axis (m).
        up: shape (3,), world direction that appears up in the image.

    Returns:
        shape (4, 4), camera2world.

    Raises:
        CameraError: target equals position, or the viewing direction is parallel to ``up``.
    """
    pos = np.asarray(position, dtype=np.float64).reshape(3)
    forward = np.asarray(target, dtype=np.float64).reshape(3) - pos
    up_v = np.asarray(up, dtype=np.float64).reshape(3)
    norm = np.linalg.norm(forward)
    if not norm > 1e-9:
        msg = f'look_at: target {np.asarray(target).tolist()} equals position {pos.tolist()}'
        raise CameraError(msg)
    forward /= norm
    right = np.cross(forward, up_v)
    rnorm = np.linalg.norm(right)
    if not rnorm > 1e-9:
        msg = f'look_at: viewing direction {forward.tolist()} is parallel to up {up_v.tolist()}'
        raise CameraError(msg)
    right /= rnorm
    down = np.cross(forward, right)
    camera2world = np.eye(4)
    camera2world[:3, 0] = right
    camera2world[:3, 1] = down
    camera2world[:3, 2] = forward
    camera2world[:3, 3] = pos
    return camera2world
