"""Silhouettes of a posed model in a camera: union of convex hulls, contour points, outward normals.

A convex part (capsule, ellipsoid, box) projects to a convex region, so the model's silhouette is
the union of the convex hulls of each part's projected vertices, and the hull vertices are exactly
the surface points that generate the silhouette contour. Points between two hull vertices are
sampled along the hull edge; their reference point is the same linear interpolation of the two
vertices' reference points (a point on the mesh chord, within the mesh's facet error of the surface).
Non-convex parts are approximated by their hull (documented limitation).

Occlusion (chosen approach): a painter's algorithm over parts. Parts are filled into a uint8 label
image of a region of interest (ROI) in far-to-near order of their mean depth, so each pixel carries
the nearest part that covers it. A contour sample of part ``p`` is kept only if the pixel just
inside it (``INSIDE_PX`` along the inward normal) is labelled ``p`` (not hidden by a nearer part) and
the pixel just outside it (``OUTSIDE_PX`` along the outward normal) is background (the sample lies
on the outer boundary of the union, where the energy of paper eq. 8 has its gradient). Contours of
limbs in front of the torso are therefore not used, exactly as for the binary projection P(chi, q).
Mean-depth ordering is wrong only for interpenetrating parts with very different extents; the
overlap region of such parts is interior to the union anyway.

Outward normals come from the hull polygon's edges (the hull is ordered counter-clockwise in the
image, so the outward normal of edge ``a -> b`` is the edge direction rotated by -90 degrees).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kernels import compiled, numba_kernels
from constrained_mocap_ros.model.types import Model

from .errors import RegionError

#: Near clipping plane (m): a part with a vertex closer to a camera's image plane is not drawn.
#: A camera inside or touching the subject would otherwise project hull edges millions of pixels
#: long, and the contour sampled along them at ``spacing_px`` needs gigabytes.
NEAR_PLANE_M = 0.05

__all__ = [
    'BACKGROUND_LABEL',
    'NEAR_PLANE_M',
    'PartTable',
    'Silhouette',
    'build_part_table',
    'project_vertices',
    'projected_bbox',
    'render_silhouette',
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: Label of background pixels in :attr:`Silhouette.labels` (parts are 0..254).
BACKGROUND_LABEL = 255
#: Sub-pixel bits of cv2.fillConvexPoly coordinates (a quarter pixel).
FILL_SHIFT = 2
#: Growth of the compiled fill (px, L1): a pixel is inside a part when its centre is within this of
#: the part's hull, which is what an 8-connected outline plus the inside (OpenCV's LINE_8 fill) covers.
FILL_GROW_PX = 0.5
#: Default margin of a silhouette's ROI around the projected model (px).
ROI_MARGIN_PX = 8
#: Visibility test offsets (px) along the inward / outward normal of a contour sample.
INSIDE_PX = 1.5
OUTSIDE_PX = 1.5


@dataclass(frozen=True)
class PartTable:
    """The model's convex parts, flattened for vectorised projection.

    Parts with segment index -1 are *occluders*: static world objects (e.g. the bike frame), whose
    vertices are stored in world coordinates. They hide model contours but generate none.

    Attributes:
        part_segment: shape (P,), segment index of each part (-1: occluder).
        vertex_part: shape (V,), part index of each vertex.
        vertex_segment: shape (V,), segment index of each vertex.
        vertices: shape (V, 3), reference-configuration coordinates (m); world for occluders.
        offsets: shape (P + 1,), vertices of part p are ``offsets[p]:offsets[p + 1]``.
        n_segments: number of segments of the model.
    """

    part_segment: IntArray
    vertex_part: IntArray
    vertex_segment: IntArray
    vertices: FloatArray
    offsets: IntArray
    n_segments: int

    @property
    def offsets_i64(self) -> npt.NDArray[np.int64]:
        """``offsets`` as a C-contiguous int64 array (what the compiled kernels take; cached)."""
        return self._cached('_offsets_i64', lambda: np.ascontiguousarray(self.offsets, np.int64))

    @property
    def part_segment_i64(self) -> npt.NDArray[np.int64]:
        """``part_segment`` as a C-contiguous int64 array (cached)."""
        return self._cached('_part_segment_i64', lambda: np.ascontiguousarray(self.part_segment, np.int64))

    @property
    def vertices_c(self) -> FloatArray:
        """``vertices`` as a C-contiguous float64 array (cached)."""
        return self._cached('_vertices_c', lambda: np.ascontiguousarray(self.vertices, np.float64))

    def _cached(self, name: str, make):  # frozen dataclass: the cache goes in __dict__ directly
        value = self.__dict__.get(name)
        if value is None:
            value = make()
            self.__dict__[name] = value
        return value

    @property
    def n_parts(self) -> int:
        """Number of parts P."""
        return int(self.part_segment.shape[0])

    def posed_vertices(self, seg2world: FloatArray, kernels: str = 'numpy') -> FloatArray:
        """World positions of all vertices for segment motions ``seg2world`` (S, 4, 4) (m).

        Vertices are stored in contiguous blocks per segment: one small matmul per block is ~10x
        faster than a per-point gather of 3x3 matrices. Occluder vertices are copied. ``kernels``
        (``TrackerConfig.kernels``) compiled: one loop over the vertices
        (:func:`.kernels.numba_impl.posed_vertices`, the same fused products as numpy's BLAS:
        bit-equal here; ~6x faster than the loop over blocks, which cost ~0.3 ms a call).
        """
        if compiled(kernels):
            seg2world = np.ascontiguousarray(seg2world, np.float64)
            need = self._cached('_segments_needed', lambda: int(self.vertex_segment.max(initial=-1)) + 1)
            if seg2world.ndim != 3 or seg2world.shape[1:] != (4, 4) or seg2world.shape[0] < need:
                # The kernel does not check its indices: the numpy loop's IndexError, as a clear one.
                msg = f'seg2world: shape {seg2world.shape}, the part table needs ({need}, 4, 4) segment motions'
                raise RegionError(msg)
            return numba_kernels().posed_vertices(
                self.vertices_c, self._cached('_vertex_segment_i64', lambda: np.ascontiguousarray(self.vertex_segment, np.int64)),
                seg2world)
        out = self.vertices.copy()
        vs = self.vertex_segment
        if vs.shape[0] == 0:
            return out
        cuts = np.flatnonzero(np.diff(vs)) + 1
        starts = np.concatenate([[0], cuts])
        ends = np.concatenate([cuts, [vs.shape[0]]])
        for lo, hi in zip(starts.tolist(), ends.tolist()):
            seg = int(vs[lo])
            if seg >= 0:
                out[lo:hi] = self.vertices[lo:hi] @ seg2world[seg, :3, :3].T + seg2world[seg, :3, 3]
        return out


def _hull_vertices(vertices: FloatArray, max_vertices: int) -> FloatArray:
    """Vertices of the 3D convex hull, thinned to at most ``max_vertices`` by farthest-point sampling."""
    pts = np.asarray(vertices, dtype=np.float64)
    if pts.shape[0] > 4:
        try:
            from scipy.spatial import ConvexHull

            pts = pts[np.sort(ConvexHull(pts).vertices)]
        except Exception:  # degenerate (flat) parts keep all vertices
            pass
    if pts.shape[0] <= max_vertices:
        return pts
    # Farthest-point sampling keeps the outline even, unlike a stride.
    chosen = [int(np.argmax(np.linalg.norm(pts - pts.mean(0), axis=1)))]
    dist = np.linalg.norm(pts - pts[chosen[0]], axis=1)
    for _ in range(max_vertices - 1):
        k = int(np.argmax(dist))
        chosen.append(k)
        dist = np.minimum(dist, np.linalg.norm(pts - pts[k], axis=1))
    return pts[np.sort(chosen)]


def build_part_table(
    model: Model, *, max_vertices_per_part: int = 96, include_gear: bool = True,
    include_world_objects: bool = False,
) -> PartTable:
    """Flatten a model's segment parts into a :class:`PartTable`.

    Args:
        model: the model; every mesh of every segment becomes one part.
        max_vertices_per_part: cap on vertices per part (3D hull vertices, farthest-point thinned).
        include_gear: include gear segments (board, pedals); False tracks the athlete alone.
        include_world_objects: append the model's static world objects as occluder parts
            (segment -1, world coordinates); use :meth:`PartTable.posed_vertices` to pose them.

    Returns:
        The table (at most 255 parts).
    """
    part_segment, vertex_part, vertex_segment, verts, offsets = [], [], [], [], [0]
    for s, seg in enumerate(model.segments):
        if seg.gear and not include_gear:
            continue
        for mesh in seg.parts:
            v = _hull_vertices(mesh.vertices, max_vertices_per_part)
            p = len(part_segment)
            part_segment.append(s)
            vertex_part.append(np.full(v.shape[0], p, dtype=np.intp))
            vertex_segment.append(np.full(v.shape[0], s, dtype=np.intp))
            verts.append(v)
            offsets.append(offsets[-1] + v.shape[0])
    if include_world_objects:
        for obj in model.world_objects:
            for mesh in obj.parts:
                v = _hull_vertices(mesh.vertices, max_vertices_per_part)
                p = len(part_segment)
                part_segment.append(-1)
                vertex_part.append(np.full(v.shape[0], p, dtype=np.intp))
                vertex_segment.append(np.full(v.shape[0], -1, dtype=np.intp))
                verts.append(v)
                offsets.append(offsets[-1] + v.shape[0])
    if len(part_segment) >= BACKGROUND_LABEL:
        msg = f'model {model.name!r} has {len(part_segment)} parts; the label image holds 254'
        raise ValueError(msg)
    return PartTable(
        part_segment=np.array(part_segment, dtype=np.intp),
        vertex_part=np.concatenate(vertex_part) if verts else np.zeros(0, np.intp),
        vertex_segment=np.concatenate(vertex_segment) if verts else np.zeros(0, np.intp),
        vertices=np.concatenate(verts) if verts else np.zeros((0, 3)),
        offsets=np.array(offsets, dtype=np.intp),
        n_segments=len(model.segments),
    )


@dataclass(frozen=True)
class Silhouette:
    """The silhouette of the posed model in one camera image (or pyramid level).

    Attributes:
        roi: ``(x0, y0, w, h)`` of the label image in image pixels.
        labels: shape (h, w) uint8, nearest part index per pixel, :data:`BACKGROUND_LABEL` outside.
        points: shape (N, 2), visible outer-contour samples (px, image coordinates).
        normals: shape (N, 2), unit outward contour normals in the image.
        segments: shape (N,), segment index of each sample.
        ref_points: shape (N, 3), reference-configuration surface point of each sample (m).
        parts: shape (N,), part index of each sample.
        area: number of silhouette pixels (model parts only).
    """

    roi: tuple[int, int, int, int]
    labels: npt.NDArray[np.uint8]
    points: FloatArray
    normals: FloatArray
    segments: IntArray
    ref_points: FloatArray
    parts: IntArray
    area: int

    occluder_parts: tuple[int, ...] = ()

    @property
    def mask(self) -> npt.NDArray[np.bool_]:
        """shape (h, w), True inside the model's silhouette (ROI coordinates; occluders excluded)."""
        m = self.labels != BACKGROUND_LABEL
        for p in self.occluder_parts:
            m &= self.labels != p
        return m

    def full_mask(self, width: int, height: int) -> npt.NDArray[np.uint8]:
        """The silhouette as a full-image uint8 mask (255 inside), shape (height, width)."""
        out = np.zeros((height, width), np.uint8)
        x0, y0, w, h = self.roi
        out[y0:y0 + h, x0:x0 + w][self.mask] = 255
        return out


def _model_area(table: PartTable, labels: npt.NDArray[np.uint8], occluders: tuple[int, ...]) -> int:
    """Pixels of ``labels`` covered by model parts (not background, not an occluder)."""
    if not occluders:
        return int(np.count_nonzero(labels != BACKGROUND_LABEL))
    counts = np.bincount(labels.ravel(), minlength=256)
    return int(counts[: table.n_parts][table.part_segment >= 0].sum())


def _empty(roi: tuple[int, int, int, int] = (0, 0, 0, 0)) -> Silhouette:
    return Silhouette(
        roi=roi,
        labels=np.full((roi[3], roi[2]), BACKGROUND_LABEL, np.uint8),
        points=np.zeros((0, 2)),
        normals=np.zeros((0, 2)),
        segments=np.zeros(0, np.intp),
        ref_points=np.zeros((0, 3)),
        parts=np.zeros(0, np.intp),
        area=0,
    )


# The no-contour arrays of a labels-only compiled render (read-only, shared).
_NO_POINTS = np.zeros((0, 2))
_NO_REFS = np.zeros((0, 3))
_NO_INDICES = np.zeros(0, np.intp)
for _a in (_NO_POINTS, _NO_REFS, _NO_INDICES):
    _a.setflags(write=False)

#: Distortion models the compiled projection (:func:`.kernels.numba_impl.project_points`) knows.
_KERNEL_DISTORTION = {'none': 0, 'plumb_bob': 1, 'rational_polynomial': 2}


#: Attribute under which a camera keeps the compiled projection's arguments (cameras are immutable).
_PROJECTION_ARGS_ATTR = '_kernel_projection_args'


def _projection_args(camera: object) -> tuple | None:
    """``(world2camera, fx, fy, cx, cy, dist (8,), model)`` of :func:`.kernels.numba_impl.project_points`
    for ``camera``, or None when the kernel does not know its distortion model. Built once per
    camera and kept on it (a :class:`~constrained_mocap_ros.camera.Camera` is frozen and defines
    ``__eq__``, so it is unhashable and cannot key a cache)."""
    args = getattr(camera, _PROJECTION_ARGS_ATTR, None)
    if args is not None:
        return args
    model = _KERNEL_DISTORTION.get(getattr(camera, 'distortion_model', ''), -1)
    if model < 0:
        return None
    dist = np.zeros(8)
    d = np.asarray(camera.D, np.float64).ravel()[:8]
    dist[: d.shape[0]] = d
    k = camera.K
    args = (np.array(camera.world2camera, np.float64), float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]),
            dist, model)
    try:
        object.__setattr__(camera, _PROJECTION_ARGS_ATTR, args)
    except (AttributeError, TypeError):  # no instance dict: build each time
        pass
    return args


def project_vertices(camera: object, world_points: FloatArray, kernels: str = 'numpy') -> tuple[FloatArray, FloatArray]:
    """``(pixels (N, 2), depth (N,))`` of world points: ``camera.project_with_depth``, compiled
    (:func:`.kernels.numba_impl.project_points`, the same formulas) unless ``kernels`` resolves to
    ``'numpy'`` or the camera's distortion model is not one the kernel knows (equidistant)."""
    args = _projection_args(camera) if compiled(kernels) else None
    if args is not None:
        pts = np.ascontiguousarray(world_points, np.float64).reshape(-1, 3)
        if not pts.flags.writeable:  # the kernel's signature takes writeable arrays
            pts = pts.copy()
        return numba_kernels().project_points(pts, *args)
    proj = camera.project_with_depth(world_points)
    return proj.pixels, proj.depth


def projected_bbox(camera: object, table: PartTable, world_vertices: FloatArray,
                   kernels: str = 'numpy') -> tuple[int, int, int, int] | None:
    """Bounding box ``(x0, y0, w, h)`` (px, clipped to the image) of the parts in front, or None."""
    pixels, depth = project_vertices(camera, world_vertices, kernels)
    offs = table.offsets
    if table.n_parts == 0:
        return None
    front = np.minimum.reduceat((depth > NEAR_PLANE_M).astype(np.int8), offs[:-1]) > 0
    if not front.any():
        return None
    sel = front[table.vertex_part] & (table.vertex_segment >= 0)
    if not sel.any():
        return None
    px = pixels[sel]
    x0 = max(int(np.floor(px[:, 0].min())), 0)
    y0 = max(int(np.floor(px[:, 1].min())), 0)
    x1 = min(int(np.ceil(px[:, 0].max())) + 1, camera.width)
    y1 = min(int(np.ceil(px[:, 1].max())) + 1, camera.height)
    if x1 <= x0 or y1 <= y0:
        return None
    return (x0, y0, x1 - x0, y1 - y0)


def _render_compiled(camera: object, table: PartTable, pix: FloatArray, depth: FloatArray, spacing_px: float,
                     margin_px: int, clip_roi: tuple[int, int, int, int] | None, labels_only: bool) -> Silhouette:
    """:func:`render_silhouette` as two compiled calls for all parts: hulls and fill
    (:func:`.kernels.numba_impl.silhouette_labels`), then the contour samples and their visibility
    (:func:`.kernels.numba_impl.contour_samples`). The same ROI, painter's order, hulls and contour
    rule as the OpenCV reference; the fill is the kernel's own (every pixel whose centre is within
    L1 distance :data:`FILL_GROW_PX` of the hull, which is what ``fillConvexPoly(LINE_8)`` paints up to
    pixels on the outline: ~2 % of the area differs, all on part outlines; test/region/test_kernels.py).
    """
    if clip_roi is None:
        box = (0, 0, int(camera.width), int(camera.height))
    else:
        box = (int(clip_roi[0]), int(clip_roi[1]), int(clip_roi[0] + clip_roi[2]), int(clip_roi[1] + clip_roi[3]))
    kern = numba_kernels()
    pix = np.ascontiguousarray(pix, np.float64)
    status, roi_arr, labels, ea, eb, epart, area, occ = kern.silhouette_labels(
        pix, np.ascontiguousarray(depth, np.float64), table.offsets_i64, table.part_segment_i64, int(margin_px),
        *box, BACKGROUND_LABEL, NEAR_PLANE_M, float(1 << FILL_SHIFT), FILL_GROW_PX)
    if status == 0:
        return _empty()
    roi = tuple(roi_arr.tolist())
    if status == 1:
        return _empty(roi)
    occluders = tuple(occ.tolist())
    if labels_only:
        return Silhouette(roi=roi, labels=labels, points=_NO_POINTS, normals=_NO_POINTS, segments=_NO_INDICES,
                          ref_points=_NO_REFS, parts=_NO_INDICES, area=int(area), occluder_parts=occluders)
    q, nrm, ref, part = kern.contour_samples(
        pix, table.vertices_c, ea, eb, epart, table.n_parts, labels, roi[0], roi[1], float(spacing_px),
        int(camera.width), int(camera.height), INSIDE_PX, OUTSIDE_PX, BACKGROUND_LABEL)
    return Silhouette(roi=roi, labels=labels, points=q, normals=nrm, segments=table.part_segment[part],
                      ref_points=ref, parts=part, area=int(area), occluder_parts=occluders)


def render_silhouette(
    camera: object,
    table: PartTable,
    world_vertices: FloatArray,
    *,
    spacing_px: float = 4.0,
    margin_px: int = ROI_MARGIN_PX,
    clip_roi: tuple[int, int, int, int] | None = None,
    labels_only: bool = False,
    kernels: str = 'numpy',
) -> Silhouette:
    """Render the silhouette of the posed parts and sample its visible outer contour.

    Args:
        camera: a :class:`constrained_mocap_ros.camera.Camera` (its ``project_with_depth``,
            ``width`` and ``height`` are used); a pyramid level is a ``camera.scaled(f)``.
        table: the model's parts.
        world_vertices: shape (V, 3), ``table.vertices`` moved to the world by the pose (m).
        spacing_px: distance between contour samples along a hull edge (px).
        margin_px: ROI margin around the projected model (px).
        clip_roi: optional ``(x0, y0, w, h)`` the ROI is clipped to (the frame's crop).
        labels_only: fill the label image only, no contour samples (for region energies).
        kernels: ``TrackerConfig.kernels``; the projection, the hulls and fill, and the contour
            sampling and visibility test run as the compiled :func:`.kernels.numba_impl.project_points`,
            :func:`.kernels.numba_impl.silhouette_labels` and :func:`.kernels.numba_impl.contour_samples`
            (:func:`_render_compiled`) unless it resolves to ``'numpy'`` (OpenCV's hulls and fill).

    Returns:
        The silhouette; empty (no points, zero area) when no part is fully in front of the camera
        or the model projects outside the image.
    """
    pix, depth = project_vertices(camera, world_vertices, kernels)
    if compiled(kernels):
        return _render_compiled(camera, table, pix, depth, spacing_px, margin_px, clip_roi, labels_only)
    offs = table.offsets
    n_parts = table.n_parts
    # A part is drawn only if all its vertices are in front (a hull of a part crossing the image
    # plane is meaningless).
    front = np.minimum.reduceat((depth > NEAR_PLANE_M).astype(np.int8), offs[:-1]) > 0 if n_parts else np.zeros(0, bool)
    if not front.any():
        return _empty()
    ok = front[table.vertex_part] & (table.vertex_segment >= 0)
    if not ok.any():
        return _empty()
    px_ok = pix[ok]
    x0 = int(np.floor(px_ok[:, 0].min())) - margin_px
    y0 = int(np.floor(px_ok[:, 1].min())) - margin_px
    x1 = int(np.ceil(px_ok[:, 0].max())) + margin_px + 1
    y1 = int(np.ceil(px_ok[:, 1].max())) + margin_px + 1
    bx0, by0, bx1, by1 = 0, 0, camera.width, camera.height
    if clip_roi is not None:
        bx0, by0 = clip_roi[0], clip_roi[1]
        bx1, by1 = clip_roi[0] + clip_roi[2], clip_roi[1] + clip_roi[3]
    x0, y0 = max(x0, bx0), max(y0, by0)
    x1, y1 = min(x1, bx1), min(y1, by1)
    if x1 <= x0 or y1 <= y0:
        return _empty()
    roi = (x0, y0, x1 - x0, y1 - y0)
    labels = np.full((roi[3], roi[2]), BACKGROUND_LABEL, np.uint8)

    part_depth = np.add.reduceat(depth, offs[:-1]) / np.maximum(np.diff(offs), 1)
    order = [int(p) for p in np.argsort(-part_depth) if front[p]]
    local = (pix - np.array([x0, y0])).astype(np.float32)
    fixed = np.round(local * float(1 << FILL_SHIFT)).astype(np.int32)
    offs_list = offs.tolist()
    part_segment = table.part_segment.tolist()
    hulls, parts_used, starts = [], [], []
    for p in order:
        lo, hi = offs_list[p], offs_list[p + 1]
        idx = cv2.convexHull(local[lo:hi], clockwise=False, returnPoints=False)
        if idx is None or len(idx) < 3:
            continue
        idx = idx.reshape(-1)
        cv2.fillConvexPoly(labels, fixed[lo:hi][idx], p, cv2.LINE_8, FILL_SHIFT)
        if part_segment[p] < 0:
            continue  # an occluder hides what is behind it but has no contour forces
        hulls.append(idx)
        parts_used.append(p)
        starts.append(lo)
    occluders = tuple(p for p in order if part_segment[p] < 0)
    if not hulls:
        return _empty(roi)
    if labels_only:
        return replace(_empty(roi), labels=labels, area=_model_area(table, labels, occluders),
                       occluder_parts=occluders)
    lens = np.fromiter((h.shape[0] for h in hulls), dtype=np.intp, count=len(hulls))
    first = np.cumsum(lens) - lens
    ea = np.concatenate(hulls).astype(np.intp) + np.repeat(np.array(starts, dtype=np.intp), lens)
    # Successor of each hull vertex within its own hull (cyclic).
    nxt = np.arange(ea.shape[0]) + 1
    last = first + lens - 1
    nxt[last] = first
    eb = ea[nxt]
    epart = np.repeat(np.array(parts_used, dtype=np.intp), lens)
    area = _model_area(table, labels, occluders)
    pa, pb = pix[ea], pix[eb]
    d = pb - pa
    length = np.linalg.norm(d, axis=1)
    keep = length > 1e-9
    ea, eb, epart, pa, d, length = ea[keep], eb[keep], epart[keep], pa[keep], d[keep], length[keep]
    # cv2.convexHull(clockwise=False) is counter-clockwise in a y-up frame, i.e. clockwise on
    # screen (y down); verify with the signed area rather than trust the flag.
    tangent = d / length[:, None]
    normal = np.stack([tangent[:, 1], -tangent[:, 0]], axis=1)
    centre = np.zeros((n_parts, 2))
    np.add.at(centre, epart, pa)
    centre /= np.maximum(np.bincount(epart, minlength=n_parts), 1)[:, None]
    flip = np.einsum('ij,ij->i', normal, pa + 0.5 * d - centre[epart]) < 0
    normal[flip] *= -1.0

    nsamp = np.maximum(1, np.ceil(length / spacing_px).astype(np.intp))
    rep = np.repeat(np.arange(ea.shape[0]), nsamp)
    start = np.cumsum(nsamp) - nsamp
    t = (np.arange(rep.shape[0]) - start[rep]) / nsamp[rep]
    q = pa[rep] + t[:, None] * d[rep]
    nrm = normal[rep]
    part = epart[rep]
    va = table.vertices[ea[rep]]
    vb = table.vertices[eb[rep]]
    ref = va + t[:, None] * (vb - va)

    # Visibility: inside pixel carries this part, outside pixel is background (or off the ROI).
    h, w = labels.shape
    loc = q - np.array([x0, y0])
    inside = np.round(loc - INSIDE_PX * nrm).astype(np.intp)
    outside = np.round(loc + OUTSIDE_PX * nrm).astype(np.intp)
    in_ok = (inside[:, 0] >= 0) & (inside[:, 0] < w) & (inside[:, 1] >= 0) & (inside[:, 1] < h)
    vis = np.zeros(q.shape[0], bool)
    ii = np.clip(inside, 0, [w - 1, h - 1])
    vis[in_ok] = labels[ii[in_ok, 1], ii[in_ok, 0]] == part[in_ok]
    out_in = (outside[:, 0] >= 0) & (outside[:, 0] < w) & (outside[:, 1] >= 0) & (outside[:, 1] < h)
    oo = np.clip(outside, 0, [w - 1, h - 1])
    out_bg = np.ones(q.shape[0], bool)
    out_bg[out_in] = labels[oo[out_in, 1], oo[out_in, 0]] == BACKGROUND_LABEL
    # Samples on the image border carry no information about the silhouette there.
    in_image = (q[:, 0] >= 0) & (q[:, 0] <= camera.width - 1) & (q[:, 1] >= 0) & (q[:, 1] <= camera.height - 1)
    sel = vis & out_bg & in_image & out_in
    return Silhouette(
        roi=roi,
        labels=labels,
        points=q[sel],
        normals=nrm[sel],
        segments=table.part_segment[part[sel]],
        ref_points=ref[sel],
        parts=part[sel],
        area=area,
        occluder_parts=occluders,
    )
