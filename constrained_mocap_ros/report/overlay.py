"""Pictures of a tracked pose: the posed model drawn over a camera image (paper Figs. 7, 9, 11).

The model is drawn the way the tracker sees it: the union of the convex hulls of its projected
parts (:func:`constrained_mocap_ros.region.silhouette.render_silhouette`), each pixel tinted with
its segment's colour and the outer contour outlined, so a misfit shows as a tinted band that
misses the athlete in the image.
"""
from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.camera import Camera
from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model
from constrained_mocap_ros.region.silhouette import PartTable, build_part_table, render_silhouette

__all__ = ['OVERLAY_ALPHA', 'gear_bbox', 'overlay_model', 'part_table']

#: Opacity of the segment colours over the image.
OVERLAY_ALPHA = 0.45
#: Contour colour (RGB) and thickness (px).
CONTOUR_RGB = (255, 255, 0)
CONTOUR_PX = 1

Image = npt.NDArray[np.uint8]


def part_table(model: Model) -> PartTable:
    """The model's convex parts as the tracker uses them (gear included, world objects not)."""
    return build_part_table(model, include_gear=True)


def overlay_model(
    image: Image, camera: Camera, model: Model, pose: Pose, *, table: PartTable | None = None,
    alpha: float = OVERLAY_ALPHA, colors: npt.ArrayLike | None = None,
) -> Image:
    """Draw the posed model over an RGB image of ``camera``.

    Args:
        image: shape (H, W, 3) uint8 RGB, the camera's image at the pose's stamp.
        camera: the camera the image comes from (same size as the image).
        model: the model.
        pose: the pose to draw.
        table: the model's part table (pass one to reuse it over many frames).
        alpha: opacity of the segment colours.
        colors: shape (S, 3), RGB 0-255 per segment instead of the model's segment colours.

    Returns:
        A new RGB image.
    """
    table = part_table(model) if table is None else table
    world = table.posed_vertices(model.tree.segment_transforms(pose))
    sil = render_silhouette(camera, table, world, margin_px=2)
    out = image.copy()
    x0, y0, w, h = sil.roi
    if w == 0 or h == 0:
        return out
    segment_rgb = np.array([seg.color for seg in model.segments] if colors is None else colors, np.float64)
    part_rgb = np.zeros((256, 3), np.float64)
    for p, s in enumerate(table.part_segment.tolist()):
        if s >= 0:
            part_rgb[p] = segment_rgb[s]
    inside = sil.mask
    roi = out[y0:y0 + h, x0:x0 + w].astype(np.float64)
    tint = part_rgb[sil.labels]
    roi[inside] = (1.0 - alpha) * roi[inside] + alpha * tint[inside]
    out[y0:y0 + h, x0:x0 + w] = np.clip(roi, 0, 255).astype(np.uint8)
    contours, _ = cv2.findContours(inside.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(out[y0:y0 + h, x0:x0 + w], contours, -1, CONTOUR_RGB, CONTOUR_PX, lineType=cv2.LINE_AA)
    return out


def gear_bbox(camera: Camera, model: Model, pose: Pose, *, margin_px: int = 12) -> tuple[int, int, int, int] | None:
    """Pixel box ``(x0, y0, w, h)`` around the projected gear segments (pedals, board), or None."""
    table = build_part_table(model, include_gear=True)
    world = table.posed_vertices(model.tree.segment_transforms(pose))
    gear = np.array([s >= 0 and model.segments[s].gear for s in table.vertex_segment.tolist()], bool)
    if not gear.any():
        return None
    px = camera.project(world[gear])
    px = px[np.isfinite(px).all(axis=1)]
    if px.shape[0] == 0:
        return None
    x0 = max(int(px[:, 0].min()) - margin_px, 0)
    y0 = max(int(px[:, 1].min()) - margin_px, 0)
    x1 = min(int(np.ceil(px[:, 0].max())) + margin_px, camera.width)
    y1 = min(int(np.ceil(px[:, 1].max())) + margin_px, camera.height)
    if x1 <= x0 or y1 <= y0:
        return None
    return (x0, y0, x1 - x0, y1 - y0)

