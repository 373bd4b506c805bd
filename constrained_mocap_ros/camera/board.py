"""Calibration boards: the board model, corner detection in images, and intrinsic calibration.

A ChArUco board is given as ``charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]``: ``COLS`` x ``ROWS`` *squares*
(OpenCV's ``CharucoBoard`` size), square and marker sides in metres, ArUco dictionary (default
``DICT_4X4_50``); its frame is OpenCV's (origin at the top-left outer corner, x right, y down as printed),
each detected corner carries its id, so partial views work and cameras always agree on the frame.

A checkerboard is given as ``checkerboard:COLSxROWS:SQUARE_M``: ``COLS`` x ``ROWS`` inner corners, squares
``SQUARE_M`` metres wide. Its frame has the first inner corner at the origin, x along a row of ``COLS``
corners, y along the ``ROWS`` direction, z = 0 on the board; corners are numbered row by row (``cols`` per row), as ``cv2.findChessboardCorners`` returns them.

OpenCV may start the numbering at any of the four board corners. :func:`detect_board` fixes it, so that
several cameras agree on the board frame: (1) the frame is right-handed as seen, z pointing away from the
camera (else each row is reversed); (2) the square between the first four corners is dark (else the order is
reversed, a half turn). Rule 2 needs ``cols + rows`` odd (e.g. 4 x 7): a board with ``cols + rows`` even looks
the same after a half turn, fine for intrinsics but refused for extrinsics.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from .errors import CameraError
from .pinhole import Camera

__all__ = [
    'Board',
    'BoardPoints',
    'BoardView',
    'IntrinsicsResult',
    'calibrate_intrinsics',
    'detect_board',
    'find_board',
    'parse_board',
    'pose_from_rodrigues',
]

FloatArray = npt.NDArray[np.float64]

#: Sub-pixel corner refinement: window half-size (px) and stop criteria of cv2.cornerSubPix.
SUBPIX_WINDOW = (5, 5)
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)

#: Stop criteria of the intrinsic calibration (Levenberg-Marquardt inside OpenCV).
CALIBRATE_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)

#: Warn that the principal point is not constrained when its standard deviation exceeds this fraction
#: of the image size, or when no view tilts the board more than PRINCIPAL_POINT_MIN_TILT_DEG.
PRINCIPAL_POINT_STD_FRACTION = 0.01
PRINCIPAL_POINT_MIN_TILT_DEG = 15.0

#: Fewest ChArUco corners for a view to count (a calibration view needs more than the minimum 4).
MIN_CHARUCO_CORNERS = 6

#: Fewest views for a calibration (OpenCV needs 3 for plumb_bob; fewer gives meaningless K).
MIN_VIEWS = 3

#: Coefficients each model's calibration estimates, in ``D`` order (names for the printout).
COEFFICIENT_NAMES = {
    'plumb_bob': ('k1', 'k2', 'p1', 'p2', 'k3'),
    'rational_polynomial': ('k1', 'k2', 'p1', 'p2', 'k3', 'k4', 'k5', 'k6'),
    'equidistant': ('k1', 'k2', 'k3', 'k4'),
}


@dataclass(frozen=True)
class Board:
    """A planar checkerboard or ChArUco board.

    Attributes:
        cols: inner corners along a row (checkerboard) or squares along a row (charuco).
        rows: inner corners along a column (checkerboard) or squares along a column (charuco).
        square_m: square side (m).
        kind: ``'checkerboard'`` or ``'charuco'``.
        marker_m: ArUco marker side (m, charuco only).
        dictionary: ArUco dictionary name in ``cv2.aruco`` (charuco only).
    """

    cols: int
    rows: int
    square_m: float
    kind: str = 'checkerboard'
    marker_m: float = 0.0
    dictionary: str = 'DICT_4X4_50'

    @property
    def orientation_is_unique(self) -> bool:
        """Whether every camera numbers the corners alike (charuco: ids; checkerboard: ``cols + rows`` odd)."""
        return self.kind == 'charuco' or (self.cols + self.rows) % 2 == 1

    def aruco_board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV ChArUco board (charuco only)."""
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square_m, self.marker_m, dictionary)

    @property
    def pattern_size(self) -> tuple[int, int]:
        """``(cols, rows)``, the ``patternSize`` of ``cv2.findChessboardCorners``."""
        return (self.cols, self.rows)

    def object_points(self) -> FloatArray:
        """Inner corners in the board frame (m), row by row (charuco: indexed by corner id).

        Returns:
            shape (cols * rows, 3) for a checkerboard, ((cols - 1) * (rows - 1), 3) for charuco.
        """
        if self.kind == 'charuco':
            return np.asarray(self.aruco_board().getChessboardCorners(), dtype=np.float64).reshape(-1, 3)
        grid = np.mgrid[0:self.cols, 0:self.rows].T.reshape(-1, 2)
        return np.concatenate([grid * self.square_m, np.zeros((len(grid), 1))], axis=1)

    def __str__(self) -> str:
        """The ``--board`` text."""
        if self.kind == 'charuco':
            return f'charuco:{self.cols}x{self.rows}:{self.square_m:g}:{self.marker_m:g}:{self.dictionary}'
        return f'checkerboard:{self.cols}x{self.rows}:{self.square_m:g}'


class BoardPoints(NamedTuple):
    """Board corners found in one image.

    Attributes:
        source: the image (file, frame) they were found in.
        object_points: shape (N, 3), the corners in the board frame (m).
        pixels: shape (N, 2), their pixels (px).
    """

    source: str
    object_points: FloatArray
    pixels: FloatArray


def _parse_charuco(text: str, parts: list[str]) -> Board:
    if not hasattr(getattr(cv2, 'aruco', None), 'CharucoDetector'):
        msg = f'--board {text!r}: ChArUco boards need OpenCV >= 4.7 (cv2.aruco.CharucoDetector); installed: {cv2.__version__}'
        raise CameraError(msg)
    if len(parts) not in (4, 5):
        msg = f'--board {text!r}: expected charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] (squares, metres)'
        raise CameraError(msg)
    try:
        cols, rows = (int(v) for v in parts[1].lower().split('x'))
        square, marker = float(parts[2]), float(parts[3])
    except ValueError as err:
        msg = f'--board {text!r}: COLSxROWS must be two integers, SQUARE_M and MARKER_M numbers (m)'
        raise CameraError(msg) from err
    dictionary = parts[4] if len(parts) == 5 else 'DICT_4X4_50'
    if not dictionary.startswith('DICT_') or not hasattr(cv2.aruco, dictionary):
        msg = f'--board {text!r}: unknown ArUco dictionary {dictionary!r} (e.g. DICT_4X4_50, DICT_5X5_100)'
        raise CameraError(msg)
    if cols < 3 or rows < 3 or not 0 < marker < square or square > 1.0:
        msg = f'--board {text!r}: need at least 3x3 squares and 0 < MARKER_M < SQUARE_M <= 1 m'
        raise CameraError(msg)
    return Board(cols, rows, square, kind='charuco', marker_m=marker, dictionary=dictionary)


def parse_board(text: str) -> Board:
    """``'checkerboard:4x7:0.06'`` -> Board(4, 7, 0.06); ``'charuco:7x5:0.04:0.03'`` -> a ChArUco board.

    Raises:
        CameraError: another kind or a malformed size (names the ``--board`` text).
    """
    parts = str(text).split(':')
    if parts[0] == 'charuco':
        return _parse_charuco(text, parts)
    if len(parts) != 3 or parts[0] != 'checkerboard':
        msg = (f'--board {text!r}: expected checkerboard:COLSxROWS:SQUARE_M (inner corners, metres), e.g. '
               'checkerboard:4x7:0.06, or charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]')
        raise CameraError(msg)
    try:
        cols, rows = (int(v) for v in parts[1].lower().split('x'))
        square = float(parts[2])
    except ValueError as err:
        msg = f'--board {text!r}: COLSxROWS must be two integers and SQUARE_M a number (m)'
        raise CameraError(msg) from err
    if cols < 2 or rows < 2 or not square > 0:
        msg = f'--board {text!r}: need at least 2x2 inner corners and a positive square size'
        raise CameraError(msg)
    if square > 1.0:
        msg = f'--board {text!r}: square size {square:g} m is over a metre; give it in metres (60 mm -> 0.06)'
        raise CameraError(msg)
    return Board(cols, rows, square)


def find_board(image: npt.NDArray[np.uint8], board: Board, source: str = '') -> BoardPoints | None:
    """The board's corners in an image, any kind (see :func:`detect_board` for checkerboards).

    Returns:
        The corners found with their board coordinates, or None (checkerboard: not all found; charuco:
        fewer than :data:`MIN_CHARUCO_CORNERS`).
    """
    if board.kind != 'charuco':
        corners = detect_board(image, board)
        return None if corners is None else BoardPoints(source, board.object_points(), corners)
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board.aruco_board()).detectBoard(gray)
    if ids is None or len(ids) < MIN_CHARUCO_CORNERS:
        return None
    ids = ids.reshape(-1)
    return BoardPoints(source, board.object_points()[ids], corners.reshape(-1, 2).astype(np.float64))


def detect_board(image: npt.NDArray[np.uint8], board: Board) -> FloatArray | None:
    """Inner corners of a checkerboard in an image, refined to sub-pixel accuracy.

    First a quick look with the sector-based ``cv2.findChessboardCornersSB`` (no exhaustive search): it
    answers in ~0.2-0.8 s whether or not the board is there, where the two detectors below took 2-5 s
    on each VGA image without the board (measured 2026-12-23 on the rendered lab4 views of
    test_calib_cli), and most images of a multi-camera calibration lack the board in some camera.
    Without that board found, None. With it, ``cv2.findChessboardCorners`` + ``cornerSubPix``; where
    that fails (blur, glare), the exhaustive sub-pixel ``findChessboardCornersSB``, then the quick
    look's own corners.

    Args:
        image: shape (H, W) or (H, W, 3), 8-bit.
        board: the board.

    Returns:
        shape (cols * rows, 2), corner pixels (px) in :meth:`Board.object_points` order, or None when the
        whole board is not found.
    """
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    seen, quick = cv2.findChessboardCornersSB(gray, board.pattern_size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not seen:
        return None
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, board.pattern_size, flags=flags)
    if found:
        corners = cv2.cornerSubPix(gray, corners.astype(np.float32), SUBPIX_WINDOW, (-1, -1), SUBPIX_CRITERIA)
    else:
        sb_flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
        found, corners = cv2.findChessboardCornersSB(gray, board.pattern_size, flags=sb_flags)
        if not found:
            corners = quick
    return _canonical_order(gray, corners.reshape(-1, 2).astype(np.float64), board)


def _cell_brightness(gray: npt.NDArray[np.uint8], grid: FloatArray, row: int, col: int) -> float:
    centre = grid[row:row + 2, col:col + 2].reshape(-1, 2).mean(axis=0)
    u, v = int(round(centre[0])), int(round(centre[1]))
    patch = gray[max(v - 1, 0):v + 2, max(u - 1, 0):u + 2]
    return float(patch.mean()) if patch.size else 0.0


def _canonical_order(gray: npt.NDArray[np.uint8], corners: FloatArray, board: Board) -> FloatArray:
    """Corner order by the rules in the module docstring (right-handed as seen; first square dark)."""
    grid = corners.reshape(board.rows, board.cols, 2)
    x_dir, y_dir = grid[0, -1] - grid[0, 0], grid[-1, 0] - grid[0, 0]
    if x_dir[0] * y_dir[1] - x_dir[1] * y_dir[0] < 0:  # image v points down: > 0 means z away from the camera
        grid = grid[:, ::-1]
    if (board.cols + board.rows) % 2 == 1:
        neighbour = (0, 1) if board.cols > 2 else (1, 0)
        if _cell_brightness(gray, grid, 0, 0) > _cell_brightness(gray, grid, *neighbour):
            grid = grid[::-1, ::-1]
    return np.ascontiguousarray(grid.reshape(-1, 2))


class BoardView(NamedTuple):
    """One image of the board after calibration.

    Attributes:
        source: image file (and frame) it came from.
        board2camera: shape (4, 4), pose of the board in the optical frame (m).
        rms_px: RMS reprojection error of its corners (px).
    """

    source: str
    board2camera: FloatArray
    rms_px: float


@dataclass(frozen=True)
class IntrinsicsResult:
    """An intrinsic calibration.

    Attributes:
        camera: the calibrated camera (identity extrinsics).
        rms_px: RMS reprojection error over all corners (px).
        std: parameter -> standard deviation (fx, fy, cx, cy in px; distortion coefficients unitless);
            empty where OpenCV does not estimate it (fisheye).
        views: the views used.
        warnings: what the user should know (an unconstrained principal point, few views).
    """

    camera: Camera
    rms_px: float
    std: dict[str, float] = field(default_factory=dict)
    views: tuple[BoardView, ...] = ()
    warnings: tuple[str, ...] = ()

    def report(self) -> str:
        """Human-readable summary (values with their standard deviations)."""
        cam = self.camera

        def val(name: str, value: float, unit: str = '') -> str:
            sd = self.std.get(name)
            return f'{name} = {value:.6g}{unit}' + (f' +- {sd:.2g}' if sd is not None else '')

        lines = [
            f'{cam.name}: {cam.width}x{cam.height} px, model {cam.distortion_model}, {len(self.views)} view(s), '
            f'reprojection RMS {self.rms_px:.3f} px',
            '  ' + ', '.join(val(n, v) for n, v in zip(('fx', 'fy', 'cx', 'cy'), (cam.fx, cam.fy, cam.cx, cam.cy))) + ' px',
            '  ' + ', '.join(val(n, float(v)) for n, v in zip(COEFFICIENT_NAMES.get(cam.distortion_model, ()), cam.D)),
        ]
        if not self.std:
            lines.append('  (no parameter uncertainties: cv2.fisheye does not estimate them)')
        worst = sorted(self.views, key=lambda v: -v.rms_px)[:3]
        lines.append('  worst views: ' + ', '.join(f'{v.source} {v.rms_px:.2f} px' for v in worst))
        lines += [f'  WARNING: {w}' for w in self.warnings]
        return '\n'.join(lines)


def pose_from_rodrigues(rvec: npt.ArrayLike, tvec: npt.ArrayLike) -> FloatArray:
    """4x4 pose of an OpenCV ``(rvec, tvec)`` pair (Rodrigues vector, translation in m), as solvePnP gives."""
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3))[0]
    pose[:3, 3] = np.asarray(tvec, dtype=np.float64).reshape(3)
    return pose


def calibrate_intrinsics(
    views: Sequence[BoardPoints],
    image_size: tuple[int, int],
    *,
    model: str = 'plumb_bob',
    name: str = 'camera',
    fix_k3: bool = False,
) -> IntrinsicsResult:
    """Intrinsic calibration from board corners (OpenCV ``calibrateCameraExtended`` / ``fisheye.calibrate``).

    Args:
        views: board corners per view, from :func:`find_board`.
        image_size: ``(width, height)`` of the images (px).
        model: ``plumb_bob``, ``rational_polynomial`` or ``equidistant`` (fisheye).
        name: camera name.
        fix_k3: keep k3 = 0 (plumb_bob, rational_polynomial): few or fronto-parallel views do not constrain it.

    Returns:
        The result with RMS, standard deviations, per-view errors and warnings.

    Raises:
        CameraError: fewer than :data:`MIN_VIEWS` views, an unknown model, or OpenCV failing.
    """
    if model not in COEFFICIENT_NAMES:
        msg = f'intrinsics: unknown model {model!r}; expected one of {sorted(COEFFICIENT_NAMES)}'
        raise CameraError(msg)
    if len(views) < MIN_VIEWS:
        msg = f'intrinsics: the board was found in {len(views)} image(s); need at least {MIN_VIEWS}'
        raise CameraError(msg)
    sources = [v.source for v in views]
    objects = [np.asarray(v.object_points, dtype=np.float32).reshape(-1, 3) for v in views]
    corners = [np.asarray(v.pixels, dtype=np.float32).reshape(-1, 1, 2) for v in views]
    width, height = image_size
    std: dict[str, float] = {}
    try:
        if model == 'equidistant':
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            rms, k, d, rvecs, tvecs = cv2.fisheye.calibrate(
                [o.reshape(-1, 1, 3) for o in objects], corners, (width, height), None, None,
                flags=flags, criteria=CALIBRATE_CRITERIA,
            )
        else:
            flags = cv2.CALIB_RATIONAL_MODEL if model == 'rational_polynomial' else 0
            if fix_k3:
                flags |= cv2.CALIB_FIX_K3
            rms, k, d, rvecs, tvecs, std_intr, _, _ = cv2.calibrateCameraExtended(
                objects, corners, (width, height), None, None, flags=flags, criteria=CALIBRATE_CRITERIA,
            )
            std_intr = np.asarray(std_intr).reshape(-1)
            names = ('fx', 'fy', 'cx', 'cy', 'k1', 'k2', 'p1', 'p2', 'k3', 'k4', 'k5', 'k6')
            std = {n: float(s) for n, s in zip(names, std_intr)}
            if model == 'plumb_bob':
                for n in ('k4', 'k5', 'k6'):
                    std.pop(n, None)
    except cv2.error as err:
        msg = f'intrinsics: OpenCV calibration failed: {err}'
        raise CameraError(msg) from err
    d = np.asarray(d, dtype=np.float64).reshape(-1)[: len(COEFFICIENT_NAMES[model])]
    k = np.asarray(k, dtype=np.float64)
    k[0, 1] = 0.0
    camera = Camera(name=name, width=width, height=height, K=k, distortion_model=model, D=d)

    views = []
    for source, obj, c, rvec, tvec in zip(sources, objects, corners, rvecs, tvecs):
        pose = pose_from_rodrigues(rvec, tvec)
        pts = obj.astype(np.float64) @ pose[:3, :3].T + pose[:3, 3]
        err = camera.camera_to_pixels(pts).pixels - c.reshape(-1, 2)
        views.append(BoardView(source, pose, float(np.sqrt(np.mean(np.sum(err ** 2, axis=1))))))

    warnings = []
    tilts = [np.degrees(np.arccos(abs(v.board2camera[2, 2]))) for v in views]
    if max(tilts) < PRINCIPAL_POINT_MIN_TILT_DEG:
        warnings.append(
            f'every view shows the board within {max(tilts):.0f} deg of facing the camera; the principal point and '
            f'focal length are poorly constrained (tilt the board by {PRINCIPAL_POINT_MIN_TILT_DEG:g}+ deg in some views)'
        )
    for axis, size in (('cx', width), ('cy', height)):
        if axis in std and std[axis] > PRINCIPAL_POINT_STD_FRACTION * size:
            warnings.append(
                f'{axis} is uncertain by {std[axis]:.1f} px (> {PRINCIPAL_POINT_STD_FRACTION:.0%} of the image): the '
                'views do not constrain the principal point; add views with the board tilted and near the image edges'
            )
    if len(views) < 10:
        warnings.append(f'only {len(views)} views; 10-30 views spread over the image give a reliable calibration')
    return IntrinsicsResult(camera, float(rms), std, tuple(views), tuple(warnings))
