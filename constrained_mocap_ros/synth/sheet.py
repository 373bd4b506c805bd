"""Contact sheets: one frame set (all cameras) tiled into one labelled image."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import numpy.typing as npt

from .errors import SynthError

__all__ = ['contact_sheet', 'write_contact_sheet']


def contact_sheet(
    images: Sequence[npt.NDArray[np.uint8]],
    labels: Sequence[str],
    *,
    columns: int | None = None,
    tile_width: int = 320,
) -> npt.NDArray[np.uint8]:
    """Tile RGB images (resized to ``tile_width``) with a label in each corner.

    Args:
        images: uint8 RGB images, shape (H, W, 3) each (sizes may differ).
        labels: one label per image (e.g. the camera name).
        columns: tiles per row; default ``ceil(sqrt(n))``.
        tile_width: width of a tile (px); heights keep the first image's aspect ratio.

    Returns:
        shape (rows * tile_h, columns * tile_width, 3), uint8 RGB; empty tiles are black.
    """
    if not images or len(images) != len(labels):
        msg = f'contact sheet needs one label per image, got {len(images)} images and {len(labels)} labels'
        raise SynthError(msg)
    n = len(images)
    cols = columns or int(np.ceil(np.sqrt(n)))
    rows = -(-n // cols)
    h0, w0 = images[0].shape[:2]
    tile_h = round(tile_width * h0 / w0)
    sheet = np.zeros((rows * tile_h, cols * tile_width, 3), dtype=np.uint8)
    for i, (img, label) in enumerate(zip(images, labels)):
        tile = cv2.resize(np.ascontiguousarray(img), (tile_width, tile_h), interpolation=cv2.INTER_AREA)
        cv2.putText(tile, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(tile, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        r, c = divmod(i, cols)
        sheet[r * tile_h:(r + 1) * tile_h, c * tile_width:(c + 1) * tile_width] = tile
    return sheet


def write_contact_sheet(path: str | Path, images: Sequence[npt.NDArray[np.uint8]], labels: Sequence[str],
                        **kwargs: object) -> Path:
    """Write :func:`contact_sheet` as PNG to ``path`` (parent directories created)."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet = contact_sheet(images, labels, **kwargs)  # type: ignore[arg-type]
    if not cv2.imwrite(str(out), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR)):
        msg = f'cannot write contact sheet {out}'
        raise SynthError(msg)
    return out
