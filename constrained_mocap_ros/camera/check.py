"""Drawing a rig over real images: world axes, a floor grid, the other cameras, triangulated points.

What ``calib check`` shows a user before tracking: if the floor grid lies on the floor, the axes stand at the
world origin and the other cameras' markers sit on the cameras visible in the image, the calibration fits
these images. Points the user picks in several views are triangulated and drawn with their per-view
reprojection error.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from .errors import CameraError
from .pinhole import Camera
from .rig import Rig
from .triangulation import Triangulation, triangulate

__all__ = ['CheckStyle', 'PickedPoint', 'check_sheet', 'draw_check', 'triangulate_picks']

FloatArray = npt.NDArray[np.float64]
Image = npt.NDArray[np.uint8]

#: Samples per drawn 3D segment, so that lens distortion bends the lines as it bends the floor.
SEGMENT_SAMPLES = 40

# BGR colours
AXIS_COLOURS = ((40, 40, 235), (40, 200, 40), (235, 120, 30))  # x red, y green, z blue
GRID_COLOUR = (0, 215, 255)
CAMERA_COLOUR = (255, 0, 255)
GIVEN_COLOUR = (0, 255, 0)
REPROJECTED_COLOUR = (0, 0, 255)


@dataclass(frozen=True)
class CheckStyle:
    """What to draw and how large.

    Attributes:
        grid_half_size_m: the floor grid covers ``[-h, h]`` in x and y (m).
        grid_step_m: grid spacing (m).
        axis_length_m: length of the drawn world axes (m).
        floor_z_m: height of the grid (m).
        line_px: line width at 1000 px image height (scaled with the image).
    """

    grid_half_size_m: float = 3.0
    grid_step_m: float = 0.5
    axis_length_m: float = 1.0
    floor_z_m: float = 0.0
    line_px: float = 2.0


@dataclass(frozen=True)
class PickedPoint:
    """A point a user picked in several views, and its triangulation.

    Attributes:
        label: name shown in the image (``P1`` ...).
        pixels: camera name -> picked pixel (u, v) (px).
        result: the triangulation (errors in the order of ``pixels``).
    """

    label: str
    pixels: dict[str, tuple[float, float]]
    result: Triangulation


def triangulate_picks(rig: Rig, picks: Sequence[Mapping[str, tuple[float, float]]]) -> list[PickedPoint]:
    """Triangulate each pick (camera name -> pixel, at least two cameras).

    Raises:
        CameraError: a pick with fewer than two views or an unknown camera (names the point).
    """
    out = []
    for i, pick in enumerate(picks, start=1):
        label = f'P{i}'
        if len(pick) < 2:
            msg = f'point {label}: needs pixels in at least two cameras, got {sorted(pick)}'
            raise CameraError(msg)
        cams = [rig.camera(n) for n in pick]
        try:
            result = triangulate(cams, [pick[n] for n in pick])
        except CameraError as err:
            msg = f'point {label}: {err}'
            raise CameraError(msg) from err
        out.append(PickedPoint(label, {n: tuple(map(float, uv)) for n, uv in pick.items()}, result))
    return out


def _polyline(camera: Camera, start: FloatArray, end: FloatArray) -> list[npt.NDArray[np.int32]]:
    """Projected pieces of a 3D segment (split where it leaves the front of the camera)."""
    t = np.linspace(0.0, 1.0, SEGMENT_SAMPLES)[:, None]
    proj = camera.project_with_depth(start + t * (end - start))
    ok = proj.in_front & np.all(np.isfinite(proj.pixels), axis=1)
    # distortion models fold back far outside the image; keep samples within 1.5 image sizes
    ok &= np.all(np.abs(proj.pixels - [camera.width / 2, camera.height / 2]) < [1.5 * camera.width, 1.5 * camera.height], axis=1)
    pieces, current = [], []
    for good, px in zip(ok, proj.pixels):
        if good:
            current.append(px)
        elif current:
            pieces.append(current)
            current = []
    if current:
        pieces.append(current)
    return [np.round(np.array(p) * 16).astype(np.int32).reshape(-1, 1, 2) for p in pieces if len(p) >= 2]


def _text(image: Image, text: str, org: tuple[float, float], colour: tuple[int, int, int], scale: float) -> None:
    x, y = int(org[0]), int(org[1])
    thickness = max(1, int(round(2 * scale)))
    cv2.putText(image, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), thickness + 3, cv2.LINE_AA)
    cv2.putText(image, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, thickness, cv2.LINE_AA)


def draw_check(
    image: Image,
    camera: Camera,
    rig: Rig,
    *,
    points: Sequence[PickedPoint] = (),
    style: CheckStyle | None = None,
) -> Image:
    """The image with the floor grid, world axes, other cameras and picked points drawn over it.

    Args:
        image: shape (camera.height, camera.width, 3), BGR.
        camera: the camera that took it.
        rig: the rig (for the other cameras).
        points: triangulated picks; drawn given pixel (green ring), reprojection (red cross) and error.
        style: sizes.

    Returns:
        A new BGR image.

    Raises:
        CameraError: the image size differs from the camera's.
    """
    style = style or CheckStyle()
    if (image.shape[1], image.shape[0]) != camera.size:
        msg = (f'camera {camera.name!r}: image is {image.shape[1]}x{image.shape[0]} but the calibration is '
               f'{camera.width}x{camera.height}; fit the rig to the images first (calib import --video-size)')
        raise CameraError(msg)
    out = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    unit = out.shape[0] / 1000.0
    width = max(1, int(round(style.line_px * unit)))
    scale = 0.7 * unit

    def line(a: FloatArray, b: FloatArray, colour: tuple[int, int, int], w: int) -> None:
        for piece in _polyline(camera, np.asarray(a, float), np.asarray(b, float)):
            cv2.polylines(out, [piece], False, colour, w, cv2.LINE_AA, shift=4)

    h, step, z = style.grid_half_size_m, style.grid_step_m, style.floor_z_m
    for v in np.arange(-h, h + 1e-9, step):
        line([v, -h, z], [v, h, z], GRID_COLOUR, max(1, width // 2))
        line([-h, v, z], [h, v, z], GRID_COLOUR, max(1, width // 2))
    origin = np.array([0.0, 0.0, z])
    for axis, (colour, name) in enumerate(zip(AXIS_COLOURS, 'XYZ')):
        tip = origin.copy()
        tip[axis] += style.axis_length_m
        line(origin, tip, colour, 2 * width)
        px = camera.project(tip[None])[0]
        if np.all(np.isfinite(px)) and camera.in_image(px[None])[0]:
            _text(out, name, (px[0] + 6 * unit, px[1]), colour, scale * 1.2)

    out_of_view = []
    for other in rig.cameras:
        if other.name == camera.name:
            continue
        line(other.center, other.center + 0.4 * other.optical_axis, CAMERA_COLOUR, width)
        px = camera.project(other.center[None])[0]
        if np.all(np.isfinite(px)) and camera.in_image(px[None])[0]:
            r = int(14 * unit)
            cv2.circle(out, (int(px[0]), int(px[1])), r, CAMERA_COLOUR, width, cv2.LINE_AA)
            cv2.drawMarker(out, (int(px[0]), int(px[1])), CAMERA_COLOUR, cv2.MARKER_CROSS, 2 * r, width)
            _text(out, other.name, (px[0] + r + 4, px[1] - r), CAMERA_COLOUR, scale)
        else:
            out_of_view.append(other.name)

    for pt in points:
        reproj = camera.project(pt.result.point[None])[0]
        r = int(10 * unit)
        if camera.name in pt.pixels:
            u, v = pt.pixels[camera.name]
            err = float(np.linalg.norm(reproj - [u, v]))
            cv2.circle(out, (int(round(u)), int(round(v))), r, GIVEN_COLOUR, width, cv2.LINE_AA)
            label = f'{pt.label} {err:.1f}px'
        else:
            label = f'{pt.label} (predicted)'
        if np.all(np.isfinite(reproj)):
            cv2.drawMarker(out, (int(round(reproj[0])), int(round(reproj[1]))), REPROJECTED_COLOUR,
                           cv2.MARKER_TILTED_CROSS, 2 * r, width)
            _text(out, label, (reproj[0] + r + 4, reproj[1] + r + 4), (255, 255, 255), scale)
    _text(out, f'{camera.name}  {camera.width}x{camera.height}  fx {camera.fx:.0f}', (10 * unit, 40 * unit),
          (255, 255, 255), scale * 1.2)
    if out_of_view:
        _text(out, 'not in view: ' + ', '.join(out_of_view), (10 * unit, 80 * unit), CAMERA_COLOUR, scale * 1.1)
    return out


def check_sheet(images: Sequence[Image], *, height: int = 960, style: CheckStyle | None = None) -> Image:
    """The drawn views side by side, each scaled to ``height`` px, with a legend strip below.

    Returns:
        BGR image.
    """
    tiles = [cv2.resize(im, (max(1, round(im.shape[1] * height / im.shape[0])), height), interpolation=cv2.INTER_AREA)
             for im in images]
    sheet = np.hstack(tiles)
    legend = np.zeros((44, sheet.shape[1], 3), np.uint8)
    style = style or CheckStyle()
    items = [(f'floor grid z={style.floor_z_m:g} m, {style.grid_step_m:g} m squares', GRID_COLOUR), ('X', AXIS_COLOURS[0]), ('Y', AXIS_COLOURS[1]), (f'Z ({style.axis_length_m:g} m)', AXIS_COLOURS[2]),
             ('other cameras', CAMERA_COLOUR), ('picked', GIVEN_COLOUR), ('triangulated + reprojected', REPROJECTED_COLOUR)]
    x = 10
    for text, colour in items:
        cv2.rectangle(legend, (x, 14), (x + 18, 30), colour, -1)
        cv2.putText(legend, text, (x + 24, 29), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
        x += 34 + 11 * len(text)
    return np.vstack([sheet, legend])
