"""Pose previews: the posed model over every camera of a frame set, left and right told apart.

What a user looks at before tracking real footage: does the initial pose sit on the person in
every view, with the left limbs on the person's left? Left segments are drawn blue, right ones
red, the trunk and head yellow, gear grey (legend on the picture). A pixel grid labelled in the
camera's own pixel coordinates lets the user read off the ``u, v`` of a landmark to click
(``pose init --point cam=u,v``); marks show clicked pixels (circles) and a triangulated point's
reprojection (crosses).
"""
from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.camera import Rig
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model

from .overlay import overlay_model, part_table

__all__ = ['SIDE_RGB', 'Mark', 'PreviewError', 'frame_set_at', 'pose_preview', 'segment_side', 'side_colors', 'write_png']

#: Overlay colour (RGB) per body side.
SIDE_RGB: dict[str, tuple[int, int, int]] = {
    'left': (40, 110, 255),
    'right': (255, 50, 40),
    'centre': (255, 215, 0),
    'gear': (160, 160, 160),
}
#: Tiles are drawn at most this high (px); the grid still counts the camera's own pixels.
MAX_TILE_HEIGHT = 720
#: Grid spacing in camera pixels when none is given: about eight lines over the image height.
GRID_LINES = 8

_LEFT = re.compile(r'(^|_)(l|left)($|_)|left', re.IGNORECASE)
_RIGHT = re.compile(r'(^|_)(r|right)($|_)|right', re.IGNORECASE)

Image = npt.NDArray[np.uint8]


class PreviewError(MocapError):
    """A preview cannot be drawn or written (the message names the camera or file)."""


class Mark(NamedTuple):
    """A pixel to mark in one camera's image.

    Attributes:
        uv: ``(u, v)`` (px, camera pixels).
        label: short text beside the mark.
        kind: ``'click'`` (circle, a pixel the user gave) or ``'projection'`` (cross, a point
            projected into the image).
    """

    uv: tuple[float, float]
    label: str = ''
    kind: str = 'click'


def segment_side(model: Model, index: int) -> str:
    """``'left'``, ``'right'``, ``'centre'`` or ``'gear'`` of segment ``index`` (from its name:
    ``_l`` / ``_r`` suffixes, or 'left' / 'right' in it)."""
    seg = model.segments[index]
    if seg.gear:
        return 'gear'
    if _LEFT.search(seg.name):
        return 'left'
    if _RIGHT.search(seg.name):
        return 'right'
    return 'centre'


def side_colors(model: Model) -> npt.NDArray[np.float64]:
    """RGB per segment by side (:data:`SIDE_RGB`), shape (S, 3)."""
    return np.array([SIDE_RGB[segment_side(model, i)] for i in range(len(model.segments))], np.float64)


def _grid(tile: Image, scale: float, step_px: int) -> None:
    """Lines every ``step_px`` camera pixels over a tile drawn at ``scale``, labelled in camera px."""
    h, w = tile.shape[:2]
    for axis, extent in ((0, w), (1, h)):
        value = step_px
        while value * scale < extent:
            pos = round(value * scale)
            if axis == 0:
                cv2.line(tile, (pos, 0), (pos, h - 1), (255, 255, 255), 1, cv2.LINE_AA)
                cv2.putText(tile, str(value), (pos + 2, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1,
                            cv2.LINE_AA)
            else:
                cv2.line(tile, (0, pos), (w - 1, pos), (255, 255, 255), 1, cv2.LINE_AA)
                cv2.putText(tile, str(value), (2, pos - 2), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1,
                            cv2.LINE_AA)
            value += step_px


def _marks(tile: Image, scale: float, marks: Sequence[Mark]) -> None:
    for mark in marks:
        u, v = (round(c * scale) for c in mark.uv)
        if mark.kind == 'projection':
            cv2.drawMarker(tile, (u, v), (0, 255, 0), cv2.MARKER_CROSS, 14, 2, cv2.LINE_AA)
        else:
            cv2.circle(tile, (u, v), 6, (255, 0, 255), 2, cv2.LINE_AA)
        if mark.label:
            cv2.putText(tile, mark.label, (u + 8, v - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                        cv2.LINE_AA)


def _caption(width: int, text: str, *, legend: bool) -> Image:
    strip = np.full((22, width, 3), 255, np.uint8)
    cv2.putText(strip, text, (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    if legend:
        x = width - 4
        for side in ('gear', 'centre', 'right', 'left'):
            (tw, _), _ = cv2.getTextSize(side, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
            x -= tw + 4
            cv2.putText(strip, side, (x, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
            x -= 16
            cv2.rectangle(strip, (x, 5), (x + 12, 17), SIDE_RGB[side], -1)
            x -= 8
    return strip


def pose_preview(
    images: Mapping[str, Image], rig: Rig, model: Model, pose: Pose | None, *, title: str = '',
    marks: Mapping[str, Sequence[Mark]] | None = None, grid_px: int | None = 0,
    max_tile_height: int = MAX_TILE_HEIGHT, tile_height: int | None = None,
) -> Image:
    """One picture: every camera's image with the posed model (side colours), marks and grid.

    Args:
        images: camera name -> RGB image, shape (H, W, 3) uint8, of the camera's size.
        rig: the rig the images come from.
        model: the model.
        pose: the pose to draw, or None for the bare images (to read pixel coordinates off).
        title: caption of the whole picture (left of the legend).
        marks: camera name -> pixels to mark.
        grid_px: grid spacing in camera pixels; 0: about :data:`GRID_LINES` lines; None: no grid.
        max_tile_height: tiles are scaled down to at most this height (px).
        tile_height: tiles are scaled (up or down) to this height (px) instead, e.g. to show
            small tracking images at a readable size.

    Returns:
        RGB image: a caption strip with the legend over the tiles side by side.
    """
    table = part_table(model)
    colors = side_colors(model)
    tiles = []
    for name, image in images.items():
        camera = rig.camera(name)
        drawn = image if pose is None else overlay_model(image, camera, model, pose, table=table, colors=colors)
        scale = tile_height / drawn.shape[0] if tile_height else min(1.0, max_tile_height / drawn.shape[0])
        tile = drawn if scale == 1.0 else cv2.resize(
            drawn, (round(drawn.shape[1] * scale), round(drawn.shape[0] * scale)),
            interpolation=cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR)
        tile = np.ascontiguousarray(tile)
        if grid_px is not None:
            step = grid_px or max(10, round(camera.height / GRID_LINES, -1 if camera.height >= 200 else 0))
            _grid(tile, scale, int(step))
        _marks(tile, scale, (marks or {}).get(name, ()))
        tiles.append(np.concatenate([_caption(tile.shape[1], name, legend=False), tile], axis=0))
    height = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, height - t.shape[0]), (0, 4), (0, 0)), constant_values=255) for t in tiles]
    body = np.concatenate(tiles, axis=1)
    return np.concatenate([_caption(body.shape[1], title, legend=pose is not None), body], axis=0)


def frame_set_at(bag: Any, index: int, cameras: list[str], *, slop_ns: int) -> tuple[int, dict[str, Image]]:
    """The ``index``-th frame set (0-based) of an open bag: ``(stamp_ns, camera -> RGB)``.

    Args:
        bag: an open :class:`~constrained_mocap_ros.bag.BagReader`.
        index: frame set number, as ``track`` counts them.
        cameras: cameras to read.
        slop_ns: grouping tolerance of the frame sets (ns), as ``track --slop``.

    Raises:
        PreviewError: negative index, or the bag has fewer frame sets.
    """
    if index < 0:
        msg = f'--frame must be >= 0, got {index}'
        raise PreviewError(msg)
    count = 0
    for fs in bag.iter_frame_sets(cameras, complete_only=False, slop_ns=slop_ns):
        if count == index:
            return fs.stamp_ns, dict(fs.messages)
        count += 1
    msg = f'bag {bag.path}: no frame set {index} (it has {count})'
    raise PreviewError(msg)


def write_png(path: str | Path, rgb: Image) -> Path:
    """Write an RGB image as PNG (folders created).

    Raises:
        PreviewError: OpenCV could not write the file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        msg = f'could not write {path} (does its suffix name an image format?)'
        raise PreviewError(msg)
    return path
