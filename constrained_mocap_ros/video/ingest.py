"""Synchronised videos (or image folders) of a calibrated rig -> a rosbag2 that ``track`` reads.

The bag holds, per camera, ``/<cam>/image_raw`` (rgb8) or ``/<cam>/image_raw/compressed`` (JPEG)
and ``/<cam>/camera_info`` (the calibration adjusted for the resize), and the model and rig
descriptions on ``/mocap/model`` and ``/mocap/rig`` (latched), as ``synth`` writes them.

Stamps: camera ``c``'s ``k``-th ingested frame is frame ``offset_c + k`` of its source and gets
``start_ns + t_c(offset_c + k) - t_c(offset_c)``, with ``t_c`` the video time
(:mod:`constrained_mocap_ros.video.reader`); frame sets of synchronised videos at one frame rate
therefore carry equal stamps.

Sizes: a source's frames must have the size its camera is calibrated for; anything else
(scaled, letterboxed, rotated) is refused with an error naming camera, file and both sizes, and
the calibration has to be imported for the video's size first. ``resolution`` / ``scale`` then
resize the frames and the calibration together (:meth:`Camera.resized`).
"""
from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import cv2

from constrained_mocap_ros.camera import Camera, Rig

from .errors import VideoError
from .reader import FrameReader, SourceInfo, open_frames

if TYPE_CHECKING:
    from constrained_mocap_ros.model.types import Model

__all__ = ['DEFAULT_START_NS', 'FPS_TOLERANCE', 'IngestResult', 'camera_for_video', 'ingest_videos']

#: Stamp of the first frame set (ns): video time 0 shifted by 1 s, because tf2 reads a stamp of 0
#: as "the latest transform" (the same start as synthetic bags).
DEFAULT_START_NS = 1_000_000_000
#: Relative frame-rate difference above which cameras are not read in lockstep.
FPS_TOLERANCE = 1e-3


@dataclass
class IngestResult:
    """What :func:`ingest_videos` wrote.

    Attributes:
        path: the bag directory.
        frames: frame sets written.
        images: images written (frames x cameras).
        seconds: wall time of the ingest (s).
        fps: the sources' frame rate (Hz).
        bytes: size of the bag on disk.
        rig: the rig stored in the bag (cameras with a source, resized, ``rate_hz`` = fps).
        sources: per camera, the source read.
        ended_by: camera whose source ended the ingest ('' when ``frames`` was reached).
        stamp_fallbacks: per camera, frames stamped ``index / fps`` for want of container times.
    """

    path: Path
    frames: int
    images: int
    seconds: float
    fps: float
    bytes: int
    rig: Rig
    sources: dict[str, SourceInfo] = field(default_factory=dict)
    ended_by: str = ''
    stamp_fallbacks: dict[str, int] = field(default_factory=dict)

    @property
    def frames_per_s(self) -> float:
        """Frame sets written per second of wall time."""
        return self.frames / self.seconds if self.seconds > 0 else 0.0


def camera_for_video(
    camera: Camera, info: SourceInfo, *, resolution: tuple[int, int] | None = None, scale: float | None = None,
) -> Camera:
    """The camera of the ingested images of one source.

    Args:
        camera: the calibrated camera; its size must equal the source's frame size.
        info: the source (size and frame rate).
        resolution: ``(W, H)`` of the ingested images, or None.
        scale: factor on the calibrated size, or None (not with ``resolution``).

    Returns:
        ``camera`` resized (K scaled, :meth:`Camera.resized`) with ``rate_hz`` = the source's fps.

    Raises:
        VideoError: the frame size differs from the calibrated size.
    """
    if (info.width, info.height) != (camera.width, camera.height):
        msg = (
            f'camera {camera.name}: {info.kind} {info.path} has {info.width}x{info.height} frames but the '
            f'calibration is for {camera.width}x{camera.height}; fit the calibration to the video first '
            f'(calib import FILE --format F --video {camera.name}=VIDEO [--size-rule {camera.name}=stretch|crop]) '
            'instead of a silent resize'
        )
        raise VideoError(msg)
    out = camera
    if resolution is not None:
        out = camera.resized(*resolution)
    elif scale is not None:
        out = camera.scaled(scale)
    return out.replace(rate_hz=info.fps)


def _bag_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob('*') if f.is_file())


def ingest_videos(
    sources: Mapping[str, str | Path],
    rig: Rig,
    out: str | Path,
    *,
    model: Model | None = None,
    resolution: tuple[int, int] | None = None,
    scale: float | None = None,
    offsets: Mapping[str, int] | None = None,
    frames: int | None = None,
    compressed: bool = False,
    jpeg_quality: int = 90,
    start_ns: int = DEFAULT_START_NS,
    fps: float | None = None,
    storage: str = 'mcap',
    progress: Callable[[int, int | None], None] | None = None,
) -> IngestResult:
    """Write synchronised sources of ``rig``'s cameras into a rosbag2 stamped by video time.

    Args:
        sources: camera name -> video file, image folder or glob pattern (one per camera, in the
            order they are written; the stored rig keeps the rig's camera order).
        rig: the calibrated rig; cameras without a source are left out of the stored rig.
        out: bag directory to create (must not exist).
        model: the model whose YAML goes on ``/mocap/model`` (None: no model description).
        resolution: ``(W, H)`` of every ingested image, or None.
        scale: factor on every camera's calibrated size (not with ``resolution``), or None.
        offsets: camera -> leading frames of its source to skip (>= 0), to align sources that
            started at different times.
        frames: at most this many frame sets (None: until the shortest source ends).
        compressed: JPEG CompressedImage instead of rgb8 Image.
        jpeg_quality: JPEG quality 1..100.
        start_ns: stamp of the first frame set (ns).
        fps: frame rate of image folders (default: their camera's ``rate_hz``).
        storage: ``'mcap'`` or ``'sqlite3'``.
        progress: called after every frame set with ``(frame sets done, expected total or None)``.

    Returns:
        The summary.

    Raises:
        VideoError: unknown camera or offset, missing or unreadable source, a frame size that
            differs from the calibration, different frame rates, or nothing to ingest.
    """
    from constrained_mocap_ros.bag.writer import BagWriter

    if not sources:
        msg = 'ingest: no source given (one video or image folder per camera)'
        raise VideoError(msg)
    if resolution is not None and scale is not None:
        msg = 'ingest: give either a resolution or a scale, not both'
        raise VideoError(msg)
    if scale is not None and not scale > 0:
        msg = f'ingest: scale must be positive, got {scale!r}'
        raise VideoError(msg)
    if resolution is not None and min(resolution) <= 0:
        msg = f'ingest: resolution must be positive, got {resolution[0]}x{resolution[1]}'
        raise VideoError(msg)
    if frames is not None and frames <= 0:
        msg = f'ingest: frames must be positive, got {frames!r}'
        raise VideoError(msg)
    unknown = [name for name in sources if name not in rig.names]
    if unknown:
        msg = f'ingest: camera(s) {unknown} not in rig {rig.name!r} ({rig.source or "in code"}; cameras: {rig.names})'
        raise VideoError(msg)
    offsets = dict(offsets or {})
    bad = {name: n for name, n in offsets.items() if name not in sources or n < 0}
    if bad:
        msg = f'ingest: offsets {bad} must be >= 0 frames and name cameras with a source ({list(sources)})'
        raise VideoError(msg)
    out = Path(out)
    if out.exists():
        msg = f'ingest: output {out} already exists'
        raise VideoError(msg)

    names = [n for n in rig.names if n in sources]
    readers: dict[str, FrameReader] = {}
    try:
        for name in names:
            cam = rig.camera(name)
            readers[name] = open_frames(sources[name], fps=fps if fps is not None else cam.rate_hz,
                                        where=f'camera {name}')
        infos = {name: r.info for name, r in readers.items()}
        cameras = {name: camera_for_video(rig.camera(name), infos[name], resolution=resolution, scale=scale)
                   for name in names}
        rates = {name: info.fps for name, info in infos.items()}
        ref = rates[names[0]]
        if any(abs(r - ref) > FPS_TOLERANCE * ref for r in rates.values()):
            msg = f'ingest: the sources have different frame rates {rates} (Hz); resample them to one rate first'
            raise VideoError(msg)
        out_rig = Rig(name=rig.name, cameras=tuple(cameras[n] for n in names), world_frame=rig.world_frame,
                      description=rig.description, source=rig.source)
        origins: dict[str, int] = {}
        for name in names:
            skip = offsets.get(name, 0)
            if skip and readers[name].skip(skip) < skip:
                msg = f'ingest: camera {name}: offset {skip} frames is past the end of {infos[name].path}'
                raise VideoError(msg)
        remaining = [info.frame_count - offsets.get(n, 0) for n, info in infos.items() if info.frame_count]
        total = min(remaining) if len(remaining) == len(names) else None
        if frames is not None:
            total = min(total, frames) if total is not None else frames
        t0 = time.monotonic()
        done = 0
        ended_by = ''
        with BagWriter(out, storage=storage) as bag:
            bag.write_description(start_ns, model_yaml=(model.yaml_text or None) if model is not None else None,
                                  rig_yaml=out_rig.to_yaml())
            while frames is None or done < frames:
                batch = {}
                for name in names:
                    frame = readers[name].read()
                    if frame is None:
                        ended_by = name
                        break
                    batch[name] = frame
                if ended_by:
                    break
                for name, frame in batch.items():
                    cam = cameras[name]
                    origin = origins.setdefault(name, frame.time_ns)
                    image = frame.image
                    if image.shape[:2] != (infos[name].height, infos[name].width):
                        msg = (f'ingest: camera {name}: frame {frame.index} of {infos[name].path} is '
                               f'{image.shape[1]}x{image.shape[0]}, the first was '
                               f'{infos[name].width}x{infos[name].height}')
                        raise VideoError(msg)
                    if (image.shape[1], image.shape[0]) != cam.size:
                        image = cv2.resize(image, cam.size, interpolation=cv2.INTER_AREA)
                    rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
                    bag.write_camera_frame(cam, rgb, start_ns + frame.time_ns - origin, compressed=compressed,
                                           jpeg_quality=jpeg_quality)
                done += 1
                if progress is not None:
                    progress(done, total)
        if done == 0:
            shutil.rmtree(out, ignore_errors=True)
            msg = f'ingest: camera {ended_by}: no frame left after offset {offsets.get(ended_by, 0)} in {infos[ended_by].path}'
            raise VideoError(msg)
        return IngestResult(
            path=out, frames=done, images=done * len(names), seconds=time.monotonic() - t0, fps=ref,
            bytes=_bag_bytes(out), rig=out_rig, sources=infos, ended_by=ended_by,
            stamp_fallbacks={n: r.stamp_fallbacks for n, r in readers.items()},
        )
    finally:
        for reader in readers.values():
            reader.close()
