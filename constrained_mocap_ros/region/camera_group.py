"""The per-camera half of the tracker: crops, pyramid, colour densities, silhouettes and forces.

Everything the tracker does camera by camera lives in :class:`CameraGroup`, which owns a subset of
the rig's cameras and their state (colour densities, the frame's crops and bin images, the cached
silhouettes between re-renders). The tracker keeps the pose, the prediction and the solve, and talks
to its groups only through the methods below, whose arguments and results are plain, picklable data
(segment motions, correspondences, energies), sent as the call records of :mod:`.group_calls`: so
one group can run in this process and the others in worker processes (:mod:`.camera_worker`) with
no change to the tracking logic.

Segment motions are passed as ``seg2world``, shape (S, 4, 4) (``KinematicTree.segment_transforms``):
a group needs no kinematics, only the model's part table.
"""
from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence, TypeVar

import cv2
import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.camera import Camera
from constrained_mocap_ros.kernels import compiled, numba_kernels
from constrained_mocap_ros.solver.data import Correspondences

from .densities import ColourDensities, DensityConfig, lab_bins
from .forces import ContourForces, ForceConfig, contour_rows, linear_luminance, reprojected_contour_rows
from .pixel_scale import camera_pixel_scale, scaled_density_config, scaled_search_samples, scaled_spacing_px
from .silhouette import (BACKGROUND_LABEL, FILL_GROW_PX, FILL_SHIFT, NEAR_PLANE_M, ROI_MARGIN_PX, PartTable, Silhouette,
                         _projection_args, project_vertices, projected_bbox, render_silhouette)

__all__ = ['CameraForces', 'CameraGroup', 'GroupSettings', 'View']

FloatArray = npt.NDArray[np.float64]
ItemT = TypeVar('ItemT')
ResultT = TypeVar('ResultT')

#: No correspondences (a camera whose silhouette has no contour).
_NO_ROWS = Correspondences(np.zeros(0, np.intp), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))


@dataclass(frozen=True)
class GroupSettings:
    """What a camera group needs of the tracker's configuration (a picklable subset).

    Attributes:
        density: the colour-density parameters.
        contour_spacing_px: contour sample spacing (px at the reference focal length, at each level).
        roi_margin_px: margin of the per-frame crop around the predicted silhouette (px at the
            reference focal length, full res).
        band_px: background band width (px at the reference focal length, full resolution).
        density_level: pyramid level the colour densities are estimated at.
        threads: threads for this group's per-camera work (prepare, forces, region energy; 1: none).
        reference_focal_px: focal length the px settings are given at; each camera scales them
            by ``fx / reference_focal_px`` (:mod:`.pixel_scale`; 0: not scaled).
        kernels: compiled or numpy silhouettes, forces and back-projection (:mod:`constrained_mocap_ros.kernels`).
        split_level: ``TrackerConfig.split_level``; 'luma': each view also carries its crop's
            linear-light luminance (:func:`.forces.linear_luminance`) for the forces.
    """

    density: DensityConfig
    contour_spacing_px: float
    roi_margin_px: int
    band_px: int
    density_level: int
    threads: int = 1
    reference_focal_px: float = 0.0
    kernels: str = 'numpy'
    split_level: str = 'luma'


@dataclass
class View:
    """One camera's data of the current frame at one pyramid level.

    Attributes:
        camera: the camera at this level's resolution.
        scale: resolution relative to full resolution (0.5 ** level).
        bins: shape (h, w), colour bin indices of the crop.
        origin: ``(x, y)`` of ``bins[0, 0]`` in this level's pixels.
        crop: ``(x0, y0, w, h)`` of the crop in this level's pixels.
        luma: shape (h, w), the crop's linear-light luminance (``split_level`` 'luma'), else None.
    """

    camera: Camera
    scale: float
    bins: npt.NDArray[np.int32]
    origin: tuple[int, int]
    crop: tuple[int, int, int, int]
    luma: npt.NDArray[np.float32] | None = None


@dataclass(frozen=True)
class CameraForces:
    """One camera's contour forces at the current pose, as the tracker's solve needs them.

    Attributes:
        name: camera name.
        forces: the contour forces (shifts, weights, segments, reference points); None: no contour.
        correspondences: the forces' point-line rows for the solver (empty without forces).
        silhouette_ms: time spent rendering / re-projecting the silhouette (ms; a re-projection made
            in the forces' compiled call, :func:`.forces.reprojected_contour_rows`, counts as forces_ms).
        forces_ms: time spent on the forces and the back-projection (ms).
    """

    name: str
    forces: ContourForces | None
    correspondences: Correspondences
    silhouette_ms: float
    forces_ms: float



def _inside_reason(camera: Camera, table: PartTable, world_vertices: npt.NDArray[np.float64]) -> str:
    """Why ``camera`` cannot be used: it is inside or within NEAR_PLANE_M of a body part's hull.

    Such a part is not drawn (silhouette.NEAR_PLANE_M), so the camera's silhouette, and every force
    from it, would be wrong. Tested on each part's bounding box in the camera frame grown by
    NEAR_PLANE_M (hulls are convex; a part passing beside or behind a camera does not count);
    world objects (occluders) do not count. Returns '' when the camera is clear of the model.
    """
    body = table.vertex_segment >= 0
    if table.n_parts == 0 or not body.any():
        return ''
    w2c = camera.world2camera
    local = world_vertices @ w2c[:3, :3].T + w2c[:3, 3]
    offs = table.offsets[:-1]
    lo = np.minimum.reduceat(local, offs, axis=0) - NEAR_PLANE_M
    hi = np.maximum.reduceat(local, offs, axis=0) + NEAR_PLANE_M
    around = np.all((lo <= 0.0) & (hi >= 0.0), axis=1) & (table.part_segment >= 0)
    if not around.any():
        return ''
    nearest = float(np.min(np.linalg.norm(local[body], axis=1)))
    return (f'{camera.name}: camera inside or within {NEAR_PLANE_M} m of the model (nearest vertex '
            f'{nearest:.3f} m away); not used')


def _not_in_view_reason(camera: Camera, world_vertices: npt.NDArray[np.float64]) -> str:
    """Why ``camera`` sees no part of the model: outside its view, or the camera is inside it."""
    depth = camera.project_with_depth(world_vertices).depth
    if depth.size and np.any((depth > 0) & (depth <= NEAR_PLANE_M)) or (np.any(depth > 0) and np.any(depth <= 0)):
        return (f'{camera.name}: camera inside or within {NEAR_PLANE_M} m of the model (nearest vertex '
                f'{np.min(np.abs(depth)):.3f} m from its image plane); not used')
    return f'{camera.name}: model not in view'

def _nothing() -> None:
    """A density job with no camera to update."""


def _density_view(per_level: Sequence[View | None], density_level: int) -> View:
    """The view the colour densities are estimated at: ``density_level``, clipped to the prepared levels."""
    first = next(i for i, v in enumerate(per_level) if v is not None)
    return per_level[min(max(density_level, first), len(per_level) - 1)]


@dataclass
class _KeptHulls:
    """One camera's part projections and hulls kept between the region energies of a frame
    (:meth:`CameraGroup._energy_labels`)."""

    pix: FloatArray  # (V, 2) projected vertices
    depth: FloatArray  # (V,)
    index: npt.NDArray[np.int64]  # (P, max part vertices + 1) hull vertex indices
    size: npt.NDArray[np.int64]  # (P,)
    ok: npt.NDArray[np.bool_]  # (P,) kept
    origin: npt.NDArray[np.int64]  # (2,) ROI origin the hulls are relative to

    @staticmethod
    def empty(table: PartTable) -> _KeptHulls:
        n, nv = table.n_parts, table.vertices.shape[0]
        longest = int(np.diff(table.offsets).max(initial=0))
        return _KeptHulls(np.zeros((nv, 2)), np.zeros(nv), np.zeros((n, longest + 1), np.int64), np.zeros(n, np.int64),
                          np.zeros(n, np.bool_), np.full(2, -1, np.int64))


class CameraGroup:
    """Per-camera state and work of the tracker for a subset of the rig's cameras.

    Args:
        cameras: this group's cameras.
        table: the model's part table (silhouettes).
        n_segments: number of model segments (densities are per segment).
        settings: the group's parameters.
    """

    def __init__(self, cameras: Sequence[Camera], table: PartTable, n_segments: int, settings: GroupSettings) -> None:
        self.cameras = list(cameras)
        self.table = table
        self.settings = settings
        self.n_segments = int(n_segments)
        #: Per camera: its pixel scale (fx / reference focal length, :mod:`.pixel_scale`).
        self.pixel_scale = {c.name: camera_pixel_scale(c.fx, settings.reference_focal_px) for c in self.cameras}
        self.densities = {c.name: ColourDensities(self.n_segments, scaled_density_config(settings.density, self.pixel_scale[c.name]))
                          for c in self.cameras}
        self._levels: dict[tuple[str, int], Camera] = {}
        self._views: dict[str, list[View]] = {}
        self._cached: dict[str, Silhouette] = {}
        #: Per camera, the region energy's kept part hulls (:meth:`_energy_labels`), for this frame's views.
        self._hulls: dict[str, _KeptHulls] = {}
        self._energy_motion: FloatArray | None = None  # the segment motions of the previous energy
        self._part_segment_clipped = np.maximum(table.part_segment, 0)
        self._body_parts = table.part_segment >= 0
        self._pool = None
        if settings.threads > 1:
            from concurrent.futures import ThreadPoolExecutor

            # The kernels, OpenCV and the larger numpy operations release the GIL: cameras overlap
            # partly. The calling thread takes a share too (:meth:`_map`), so threads - 1 helpers.
            self._pool = ThreadPoolExecutor(max_workers=settings.threads - 1, thread_name_prefix='region')
        # Load (or compile) the kernels now, not in the first frame; and make OpenCV build its
        # Lab conversion tables (its first RGB -> Lab call took ~50 ms here, 2026-12-25).
        compiled(settings.kernels)
        if self.densities:
            lab_bins(np.zeros((2, 2, 3), np.uint8), next(iter(self.densities.values())).config, settings.kernels)
        self._seg_lut = np.full(256, -1, np.intp)
        self._seg_lut[: table.n_parts] = table.part_segment
        self._seg_lut_i64 = self._seg_lut.astype(np.int64)

    @property
    def names(self) -> list[str]:
        """This group's camera names."""
        return [c.name for c in self.cameras]

    def reset(self, segments: tuple[int, ...] | None = None) -> None:
        """Forget the colour densities (they are re-estimated at the next frame); with
        ``segments``, only those segments' own."""
        for d in self.densities.values():
            if segments is None:
                d.reset()
            else:
                d.forget_segments(list(segments))

    def close(self) -> None:
        """Stop the thread pool, if any."""
        if self._pool is not None:
            self._pool.shutdown(wait=False)
            self._pool = None

    def _level_camera(self, camera: Camera, level: int) -> Camera:
        key = (camera.name, level)
        cam = self._levels.get(key)
        if cam is None:
            cam = camera if level == 0 else camera.scaled(0.5**level)
            self._levels[key] = cam
        return cam

    def _map(self, fn: Callable[[ItemT], ResultT], items: Sequence[ItemT]) -> list[ResultT]:
        """``[fn(i) for i in items]``, with ``threads``: the calling thread and the ``threads - 1``
        helpers each take the next item not yet taken until none is left (cameras differ in cost,
        and a helper starts later than the caller), one pool task per helper. A task per item
        (before 2026-12-25) paid the pool's hand-over per camera (~0.15 ms of work each). The
        kernels and OpenCV release the GIL; the Python between them does not."""
        n = min(self.settings.threads, len(items))
        if self._pool is None or n < 2:
            return [fn(i) for i in items]
        out: list[ResultT] = [None] * len(items)  # type: ignore[list-item]
        taken = itertools.count()  # shared by the threads: next() of a count is atomic under the GIL

        def take() -> None:
            for k in taken:
                if k >= len(items):
                    return
                out[k] = fn(items[k])

        helpers = [self._pool.submit(take) for _ in range(n - 1)]
        try:
            take()
        finally:
            errors = [h.exception() for h in helpers]  # every helper done before returning or raising
        for err in errors:
            if err is not None:
                raise err
        return out

    # ------------------------------------------------------------------------- per frame
    def prepare(
        self, images: Mapping[str, npt.NDArray[np.uint8]], seg2world: FloatArray, levels: int, search_scale: float,
        finest: int = 0,
    ) -> tuple[list[str], list[str]]:
        """Crop, downsample and bin this frame's images around the predicted silhouette.

        Cameras whose densities are not ready yet estimate them from the predicted segmentation.

        Args:
            images: camera name -> checked RGB image (this group's cameras that have one).
            seg2world: shape (S, 4, 4), predicted segment motions.
            levels: pyramid levels of this frame (the views are levels ``0 .. levels - 1``).
            search_scale: the frame's search-range multiplier (widens the crop).
            finest: levels below this are not refined this frame: their views are None (no bins).

        Returns:
            ``(cameras with a view, reasons)``: the reasons name cameras that see no model, or
            that are inside or touching it (not used).
        """
        wv = self.table.posed_vertices(seg2world, self.settings.kernels)
        self._views = {}
        self._cached = {}
        self._hulls = {}
        self._energy_motion = None
        jobs = [(cam, images[cam.name]) for cam in self.cameras if cam.name in images]
        reasons = []
        # One camera's crop, pyramid and bins are independent of the others' (and OpenCV and the
        # kernels release the GIL): taken by the threads as the forces are (:meth:`_map`).
        for name, per_level, reason in self._map(
                lambda job: self._prepare_camera(job[0], job[1], wv, levels, search_scale, finest), jobs):
            if per_level is None:
                reasons.append(reason)
            else:
                self._views[name] = per_level
        return list(self._views), reasons

    def _prepare_camera(self, cam: Camera, image: npt.NDArray[np.uint8], wv: FloatArray, levels: int,
                        search_scale: float, finest: int) -> tuple[str, list[View | None] | None, str]:
        """:meth:`prepare` of one camera: ``(name, its views per level, '')``, or ``(name, None,
        reason)`` when it sees no model or is inside it. Touches only this camera's densities."""
        cfg = self.settings
        align = 1 << (levels - 1)
        inside, bbox = self._view_box(cam, wv)
        if inside:
            return cam.name, None, inside
        if bbox is None:
            return cam.name, None, _not_in_view_reason(cam, wv)
        x0, y0, w, h = bbox
        ps = self.pixel_scale[cam.name]
        margin = int(cfg.roi_margin_px * ps * search_scale) + self.densities[cam.name].config.band_px
        cx0 = max(0, (x0 - margin) // align * align)
        cy0 = max(0, (y0 - margin) // align * align)
        cx1 = min(cam.width, x0 + w + margin)
        cy1 = min(cam.height, y0 + h + margin)
        crop_img = image[cy0:cy1, cx0:cx1]
        dens = self.densities[cam.name]
        # Linear light (what the lens blurred) is averaged down the pyramid, not display values.
        luma0 = linear_luminance(crop_img, cfg.kernels) if cfg.split_level == 'luma' else None
        per_level: list[View | None] = [None] * min(finest, levels - 1)
        for lev in range(len(per_level), levels):
            s = 0.5**lev
            lcam = self._level_camera(cam, lev)
            img_l = crop_img if lev == 0 else cv2.resize(crop_img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
            luma = luma0 if lev == 0 or luma0 is None else cv2.resize(luma0, (img_l.shape[1], img_l.shape[0]),
                                                                       interpolation=cv2.INTER_AREA)
            ox, oy = int(round(cx0 * s)), int(round(cy0 * s))
            # Binned with the camera's own density settings (its chroma bins follow its pixel scale).
            per_level.append(View(lcam, s, lab_bins(img_l, dens.config, cfg.kernels), (ox, oy),
                                  (ox, oy, img_l.shape[1], img_l.shape[0]), luma))
        if not dens.ready:
            dv = _density_view(per_level, cfg.density_level)
            dens.update(dv.bins, dv.origin, render_silhouette(dv.camera, self.table, wv, clip_roi=dv.crop, labels_only=True,
                                                   kernels=cfg.kernels),
                        self.table.part_segment, dv.scale, kernels=cfg.kernels)
        return cam.name, per_level, ''

    def _view_box(self, cam: Camera, wv: FloatArray) -> tuple[str, tuple[int, int, int, int] | None]:
        """``(_inside_reason, projected_bbox)`` of ``cam`` for the posed vertices ``wv``; compiled
        (and a distortion model the kernels know): one call of
        :func:`constrained_mocap_ros.kernels.numba_impl.camera_view_box` (the same box; the inside test on
        the kernel's camera-frame coordinates, which agree with numpy's to round-off)."""
        args = _projection_args(cam) if compiled(self.settings.kernels) else None
        if args is None:
            inside = _inside_reason(cam, self.table, wv)
            return inside, (None if inside else projected_bbox(cam, self.table, wv, self.settings.kernels))
        inside, nearest, status, x0, y0, w, h = numba_kernels().camera_view_box(
            np.ascontiguousarray(wv, np.float64), *args, self.table.offsets_i64, self.table.part_segment_i64,
            NEAR_PLANE_M, int(cam.width), int(cam.height))
        if inside:
            return (f'{cam.name}: camera inside or within {NEAR_PLANE_M} m of the model (nearest vertex '
                    f'{nearest:.3f} m away); not used'), None
        return '', ((int(x0), int(y0), int(w), int(h)) if status else None)

    def forces(self, level: int, seg2world: FloatArray, render: bool, force_cfg: ForceConfig) -> list[CameraForces]:
        """Contour forces of every ready camera at pyramid ``level`` for the pose ``seg2world``.

        Args:
            level: pyramid level.
            seg2world: shape (S, 4, 4), current segment motions.
            render: re-render the silhouettes; otherwise the contour generators of the last
                render at this level are re-projected at the new pose (their normals kept).
            force_cfg: the force parameters.

        Returns:
            One entry per camera with a view and ready densities (forces None: no contour).
        """
        wv = self.table.posed_vertices(seg2world, self.settings.kernels) if render else None
        jobs = [(name, per_level[level]) for name, per_level in self._views.items() if self.densities[name].ready]

        def one(job: tuple[str, View]) -> CameraForces:
            name, view = job
            t0 = time.perf_counter()
            key = f'{name}/{level}'
            sil = self._cached.get(key)
            if wv is not None or sil is None:
                verts = wv if wv is not None else self.table.posed_vertices(seg2world, self.settings.kernels)
                spacing = scaled_spacing_px(self.settings.contour_spacing_px, self.pixel_scale[name])
                sil = render_silhouette(view.camera, self.table, verts, spacing_px=spacing, clip_roi=view.crop,
                                        kernels=self.settings.kernels)
                self._cached[key] = sil
            elif compiled(self.settings.kernels):
                # Re-posed, projected and split in one compiled call; its time counts as the forces'.
                fused = reprojected_contour_rows(sil, seg2world, view.bins, view.origin, self.densities[name],
                                                 self.camera_force_config(name, force_cfg), view.camera, view.luma)
                if fused is not None:
                    return CameraForces(name, fused[0], fused[1], 0.0, (time.perf_counter() - t0) * 1e3)
                world = numba_kernels().transform_points(
                    np.ascontiguousarray(seg2world, np.float64), np.ascontiguousarray(sil.segments, np.int64),
                    np.ascontiguousarray(sil.ref_points, np.float64))
                sil = replace(sil, points=project_vertices(view.camera, world, self.settings.kernels)[0])
            else:
                world = np.einsum('pij,pj->pi', seg2world[sil.segments, :3, :3], sil.ref_points) + seg2world[sil.segments, :3, 3]
                sil = replace(sil, points=project_vertices(view.camera, world, self.settings.kernels)[0])
            t1 = time.perf_counter()
            if sil.points.shape[0] == 0:
                return CameraForces(name, None, _NO_ROWS, (t1 - t0) * 1e3, 0.0)
            fc, rows = contour_rows(sil, view.bins, view.origin, self.densities[name],
                                    self.camera_force_config(name, force_cfg), view.camera, view.luma)
            return CameraForces(name, fc, rows, (t1 - t0) * 1e3, (time.perf_counter() - t1) * 1e3)

        return self._map(one, jobs)

    def camera_force_config(self, name: str, force_cfg: ForceConfig) -> ForceConfig:
        """The frame's force settings for camera ``name``: the normal search scaled to its pixel scale."""
        ps = self.pixel_scale[name]
        if ps == 1.0 or self.settings.reference_focal_px <= 0:
            return force_cfg
        return replace(force_cfg, search_samples=scaled_search_samples(force_cfg.search_samples, ps))

    def region_energy(self, seg2world: FloatArray) -> float:
        """Sum over the model's pixels in this group's cameras of ``log p1_s - log p2_s`` (clipped).

        ``s`` is the segment covering the pixel (per-segment densities, as the forces use). Up to a
        constant this is minus the energy of paper eq. 8, so larger is better. Full resolution.
        """
        wv = self.table.posed_vertices(seg2world, self.settings.kernels)
        moved = self._moved_parts(seg2world)
        # Each camera's term on the threads (its kept hulls are its own); summed in camera order,
        # as one loop summed them (the same bits).
        total = 0.0
        for term in self._map(lambda item: self._camera_energy(item[0], item[1], wv, moved), list(self._views.items())):
            total += term
        return total

    def _camera_energy(self, name: str, per_level: list[View | None], wv: FloatArray,
                       moved: npt.NDArray[np.bool_] | None) -> float:
        """One camera's term of :meth:`region_energy` (0.0: no densities yet, or no model pixel)."""
        view = next(v for v in per_level if v is not None)  # full resolution unless tracking coarse
        dens = self.densities[name]
        if not dens.ready:
            self._hulls.pop(name, None)  # (kept state follows every energy, or none)
            return 0.0
        kept = self._energy_labels(name, view, wv, moved)
        if kept is not None:
            area, (x0, y0), labels = kept
            if not area:
                return 0.0
            ox, oy = view.origin
            return float(numba_kernels().region_log_ratio_sum(
                labels, self._seg_lut_i64, view.bins, x0 - ox, y0 - oy, *dens.ratio_lookup_args()))
        sil = render_silhouette(view.camera, self.table, wv, clip_roi=view.crop, labels_only=True,
                                kernels=self.settings.kernels)
        if sil.area == 0:
            return 0.0
        x0, y0, w, h = sil.roi
        ox, oy = view.origin
        if compiled(self.settings.kernels):
            return float(numba_kernels().region_log_ratio_sum(
                sil.labels, self._seg_lut_i64, view.bins, x0 - ox, y0 - oy, *dens.ratio_lookup_args()))
        seg = self._seg_lut[sil.labels]
        inside = seg >= 0
        b = view.bins[y0 - oy:y0 - oy + h, x0 - ox:x0 - ox + w][inside]
        return float(dens.clipped_log_ratio(seg[inside], b).sum())

    def _energy_labels(self, name: str, view: View, wv: FloatArray,
                       moved: npt.NDArray[np.bool_] | None) -> tuple[int, tuple[int, int], npt.NDArray[np.uint8]] | None:
        """The labels-only silhouette of :meth:`region_energy` for camera ``name``, with each part's
        projection and hull kept from the camera's previous energy of this frame while the part
        did not move (:func:`~constrained_mocap_ros.kernels.numba_impl.project_parts` and ``silhouette_labels_kept``:
        the same labels as :func:`.silhouette.render_silhouette`). The limb search evaluates ~20
        poses a frame that differ in one limb, so most parts keep theirs.

        Args:
            moved: shape (P,), parts moved since the previous energy (None: all).

        Returns:
            ``(model area, ROI origin, labels)``, or None where the kernels do not run (numpy, or a
            distortion model the kernels do not know): the caller renders.
        """
        args = _projection_args(view.camera) if compiled(self.settings.kernels) else None
        if args is None:
            return None
        table = self.table
        kept = self._hulls.get(name)
        if kept is None or moved is None:
            kept = _KeptHulls.empty(table)
            self._hulls[name] = kept
            moved = np.zeros(table.n_parts, np.bool_)  # (nothing kept yet)
        pts = np.ascontiguousarray(wv, np.float64)
        if not pts.flags.writeable:  # the kernel's signature takes writeable arrays
            pts = pts.copy()
        kern = numba_kernels()
        kern.project_parts(pts, *args, kept.pix, kept.depth, moved, table.offsets_i64, kept.ok)
        cx, cy, cw, ch = view.crop
        status, roi, labels, _, _, _, area, _ = kern.silhouette_labels_kept(
            kept.pix, kept.depth, table.offsets_i64, table.part_segment_i64, ROI_MARGIN_PX, int(cx), int(cy),
            int(cx + cw), int(cy + ch), BACKGROUND_LABEL, NEAR_PLANE_M, float(1 << FILL_SHIFT), FILL_GROW_PX, True,
            kept.index, kept.size, kept.ok, kept.origin)
        if status != 2:
            return 0, (0, 0), labels
        return int(area), (int(roi[0]), int(roi[1])), labels

    def _moved_parts(self, seg2world: FloatArray) -> npt.NDArray[np.bool_] | None:
        """Parts whose segment motion differs (bit for bit) from the previous region energy's, None
        at the frame's first; remembers ``seg2world``. Occluders never move."""
        now = np.array(seg2world, np.float64)
        before, self._energy_motion = self._energy_motion, now
        if before is None or before.shape != now.shape:
            return None
        n = now.shape[0]
        moved = np.any(now.reshape(n, 16).view(np.uint64) != before.reshape(n, 16).view(np.uint64), axis=1)
        return moved[self._part_segment_clipped] & self._body_parts

    def update_densities(self, seg2world: FloatArray, trusted: npt.NDArray[np.bool_] | None,
                         cameras: Sequence[str] | None = None) -> None:
        """Blend the segmentation at ``seg2world`` into every viewed camera's colour densities.

        Args:
            seg2world: shape (S, 4, 4), the frame's final segment motions.
            trusted: shape (S,), segments whose densities may be updated (None: all).
            cameras: only these cameras (None: every viewed one; names not viewed are ignored).
        """
        self.density_job(seg2world, trusted, cameras)()

    def density_job(self, seg2world: FloatArray, trusted: npt.NDArray[np.bool_] | None,
                    cameras: Sequence[str] | None = None) -> Callable[[], None]:
        """:meth:`update_densities` as a function to run later, on any thread: it keeps this frame's
        views (the next :meth:`prepare` replaces them) and touches only the due cameras' densities,
        which :meth:`prepare` does not read (it reads their settings, and updates only cameras whose
        densities are not ready, which no update is due for)."""
        views = self._views if cameras is None else {n: self._views[n] for n in cameras if n in self._views}
        if not views:
            return _nothing
        cfg = self.settings
        densities = {name: self.densities[name] for name in views}

        def job() -> None:
            wv = self.table.posed_vertices(seg2world, cfg.kernels)
            for name, per_level in views.items():
                view = _density_view(per_level, cfg.density_level)
                sil = render_silhouette(view.camera, self.table, wv, clip_roi=view.crop, labels_only=True,
                                        kernels=cfg.kernels)
                densities[name].update(view.bins, view.origin, sil, self.table.part_segment, view.scale,
                                       trusted=trusted, kernels=cfg.kernels)

        return job
