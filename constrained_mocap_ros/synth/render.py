"""Z-buffered triangle rasteriser, Lambert shading, cast shadows and illumination changes.

Everything is numpy (vectorised over triangles and their bounding-box pixels) plus a few OpenCV
calls; nothing is drawn triangle by triangle in Python.

Image conventions follow :mod:`constrained_mocap_ros.camera`: pixel ``(u, v)``, the centre of the
top-left pixel at ``(0, 0)``; a pixel is covered by a triangle when its centre is inside the
triangle's projected (distorted) vertices. Depth is the optical-frame ``z`` (m); the z-buffer holds
inverse depth ``1 / z`` (0 means empty / infinitely far), interpolated linearly in the image, which
is perspective-correct.

Radiance model (per pixel, RGB in [0, 1] before the camera):
``I = gain(t) * tint(t) * (ambient + direct * visibility(t))``, with ``ambient = albedo * k_a``,
``direct = albedo * k_d * max(0, n . l)`` (Lambert) and ``visibility`` in [0, 1] the product of the
hard cast shadows of the model on the ground and a moving soft shadow band (a cloud outdoors, a
person passing the window indoors). The sky is emissive and only follows the gain and tint.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Sequence

import cv2
import numpy as np
import numpy.typing as npt

from .errors import SynthError

if TYPE_CHECKING:  # only for annotations: keeps this module free of the model loader
    from constrained_mocap_ros.camera import Camera
    from constrained_mocap_ros.model.types import Segment

__all__ = [
    'Illumination',
    'Light',
    'MeshSet',
    'ModelLayer',
    'Raster',
    'apply_sensor',
    'projected_roi',
    'rasterize',
    'render_meshes',
    'safe_projection',
    'shadow_mask',
    'srgb_to_linear',
]

FloatArray = npt.NDArray[np.float64]

#: Triangles with a vertex closer than this to the camera (optical z, m) are not drawn.
NEAR_CLIP = 0.05
#: Tolerance of the inside test on barycentric coordinates (shared edges get no cracks).
BARY_EPS = -1e-7
#: Max number of (triangle, pixel) candidates evaluated at once (bounds memory, ~100 MB).
CHUNK_CANDIDATES = 1 << 21
#: Vertices beyond this multiple of the image corners' normalised radius are not projected.
FOV_MARGIN = 1.3
#: Relative albedo variation across the athlete's clothes and skin (folds, seams), and its seed.
FABRIC_VARIATION = 0.12
FABRIC_SEED = 2027
#: Display gamma: albedos are given as display values and shading is done in linear light.
GAMMA = 2.2


def srgb_to_linear(rgb: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """Colours given as display values in [0, 1] (like model colours / 255) to linear radiance."""
    return np.power(np.asarray(rgb, dtype=np.float32), np.float32(GAMMA))


class Raster(NamedTuple):
    """Result of :func:`rasterize` over a region of interest.

    Attributes:
        face: shape (h, w), int32, index of the visible triangle, -1 where none won.
        bary: shape (h, w, 3), float32, barycentric coordinates of the pixel centre in that triangle.
        inv_depth: shape (h, w), float32, 1 / z of the visible surface (the initial buffer where
            no triangle won).
        x0: column of the ROI's left edge in the image (px).
        y0: row of the ROI's top edge in the image (px).
    """

    face: npt.NDArray[np.int32]
    bary: npt.NDArray[np.float32]
    inv_depth: npt.NDArray[np.float32]
    x0: int
    y0: int


def rasterize(
    pixels: npt.ArrayLike,
    depth: npt.ArrayLike,
    faces: npt.ArrayLike,
    roi: tuple[int, int, int, int],
    *,
    inv_depth_init: npt.ArrayLike | None = None,
    face_mask: npt.ArrayLike | None = None,
) -> Raster:
    """Z-buffer rasterisation of triangles into a region of interest.

    Triangles are grouped by bounding-box size (powers of two); each group tests all pixel centres
    of its boxes at once with affine barycentric functions; the z-buffer is resolved with
    ``np.maximum.at`` on inverse depth, so the nearest surface wins exactly (no painter's order).

    Args:
        pixels: shape (V, 2), projected vertices (px); NaN for vertices behind the camera.
        depth: shape (V,), optical-frame z of the vertices (m).
        faces: shape (F, 3), vertex indices.
        roi: ``(x0, y0, x1, y1)``, the pixel rectangle ``[x0, x1) x [y0, y1)`` to draw into.
        inv_depth_init: shape (y1 - y0, x1 - x0), initial inverse depth (e.g. of a background with
            geometry); pixels whose surface is nearer than a triangle keep ``face == -1``.
        face_mask: shape (F,), bool, triangles to consider (e.g. front-facing ones).

    Returns:
        The :class:`Raster` of the ROI.
    """
    x0, y0, x1, y1 = (int(v) for v in roi)
    w, h = max(x1 - x0, 0), max(y1 - y0, 0)
    face_buf = np.full(h * w, -1, dtype=np.int32)
    bary_buf = np.zeros((h * w, 3), dtype=np.float32)
    if inv_depth_init is None:
        zbuf = np.zeros(h * w, dtype=np.float32)
    else:
        zbuf = np.array(inv_depth_init, dtype=np.float32).reshape(h * w)
    if w == 0 or h == 0:
        return Raster(face_buf.reshape(h, w), bary_buf.reshape(h, w, 3), zbuf.reshape(h, w), x0, y0)

    px = np.asarray(pixels, dtype=np.float64)
    z = np.asarray(depth, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    keep = np.ones(len(f), dtype=bool) if face_mask is None else np.asarray(face_mask, dtype=bool).copy()
    tz = z[f]
    keep &= np.all(tz > NEAR_CLIP, axis=1) & np.all(np.isfinite(px[f]).reshape(len(f), 6), axis=1)
    fidx = np.nonzero(keep)[0]
    if fidx.size == 0:
        return Raster(face_buf.reshape(h, w), bary_buf.reshape(h, w, 3), zbuf.reshape(h, w), x0, y0)
    tri = px[f[fidx]]  # (T, 3, 2)
    tinv = 1.0 / z[f[fidx]]  # (T, 3)
    # Pixel-centre bounding boxes, in ROI coordinates, clipped to the ROI.
    bx0 = np.maximum(np.ceil(tri[:, :, 0].min(axis=1)) - x0, 0).astype(np.int64)
    by0 = np.maximum(np.ceil(tri[:, :, 1].min(axis=1)) - y0, 0).astype(np.int64)
    bx1 = np.minimum(np.floor(tri[:, :, 0].max(axis=1)) - x0, w - 1).astype(np.int64)
    by1 = np.minimum(np.floor(tri[:, :, 1].max(axis=1)) - y0, h - 1).astype(np.int64)
    # Affine barycentrics: lambda_i(x, y) = a_i x + b_i y + c_i (ROI coordinates).
    xa, ya = tri[:, 0, 0] - x0, tri[:, 0, 1] - y0
    xb, yb = tri[:, 1, 0] - x0, tri[:, 1, 1] - y0
    xc, yc = tri[:, 2, 0] - x0, tri[:, 2, 1] - y0
    area = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
    valid = (bx1 >= bx0) & (by1 >= by0) & (np.abs(area) > 1e-12)
    with np.errstate(divide='ignore', invalid='ignore'):
        inv_area = np.where(valid, 1.0 / area, 0.0)
    # lambda_0 from edge (b, c), lambda_1 from edge (c, a); lambda_2 = 1 - l0 - l1.
    a0 = (yb - yc) * inv_area
    b0 = (xc - xb) * inv_area
    c0 = (xb * yc - xc * yb) * inv_area
    a1 = (yc - ya) * inv_area
    b1 = (xa - xc) * inv_area
    c1 = (xc * ya - xa * yc) * inv_area
    size = np.maximum(bx1 - bx0 + 1, by1 - by0 + 1)
    order = np.ceil(np.log2(np.maximum(size, 1))).astype(np.int64)
    for level in np.unique(order[valid]):
        k = 1 << int(level)
        sel = np.nonzero(valid & (order == level))[0]
        oy, ox = np.divmod(np.arange(k * k), k)
        step = max(1, CHUNK_CANDIDATES // (k * k))
        for start in range(0, sel.size, step):
            t = sel[start:start + step]
            cx = bx0[t, None] + ox[None, :]
            cy = by0[t, None] + oy[None, :]
            inside = (cx <= bx1[t, None]) & (cy <= by1[t, None])
            l0 = a0[t, None] * cx + b0[t, None] * cy + c0[t, None]
            l1 = a1[t, None] * cx + b1[t, None] * cy + c1[t, None]
            l2 = 1.0 - l0 - l1
            inside &= (l0 >= BARY_EPS) & (l1 >= BARY_EPS) & (l2 >= BARY_EPS)
            ti, ci = np.nonzero(inside)
            if ti.size == 0:
                continue
            tt = t[ti]
            pix = cy[ti, ci] * w + cx[ti, ci]
            lam = np.stack([l0[ti, ci], l1[ti, ci], l2[ti, ci]], axis=1)
            inv = np.einsum('ij,ij->i', lam, tinv[tt]).astype(np.float32)
            np.maximum.at(zbuf, pix, inv)
            win = inv >= zbuf[pix]
            face_buf[pix[win]] = fidx[tt[win]].astype(np.int32)
            bary_buf[pix[win]] = lam[win]
    return Raster(face_buf.reshape(h, w), bary_buf.reshape(h, w, 3), zbuf.reshape(h, w), x0, y0)


@dataclass(frozen=True)
class Light:
    """A directional light (the sun outdoors, a strong lamp in the lab) plus ambient light.

    Attributes:
        direction: shape (3,), unit vector from the scene towards the light (world, z up).
        ambient: ambient coefficient k_a (dimensionless).
        diffuse: Lambert coefficient k_d (dimensionless).
    """

    direction: tuple[float, float, float]
    ambient: float = 0.35
    diffuse: float = 0.75

    def unit(self) -> FloatArray:
        """The direction as a unit numpy vector, shape (3,)."""
        d = np.asarray(self.direction, dtype=np.float64)
        return d / np.linalg.norm(d)


@dataclass(frozen=True)
class MeshSet:
    """All triangles of a group of segments, concatenated for vectorised posing and rasterising.

    Attributes:
        vertices: shape (V, 3), reference-configuration (or world) coordinates (m).
        normals: shape (V, 3), unit vertex normals.
        faces: shape (F, 3), global vertex indices.
        vertex_segment: shape (V,), index of the segment each vertex belongs to.
        face_albedo: shape (F, 3), float32 linear RGB albedo of each face's segment colour.
        parts: one ``(vertex_start, vertex_stop, convex)`` per mesh part (for cast shadows).
        vertex_shade: shape (V,), float32 albedo multiplier per vertex (fabric folds and seams on
            the body, 1 on gear), interpolated across faces; seeded, so renders stay deterministic.
    """

    vertices: FloatArray
    normals: FloatArray
    faces: npt.NDArray[np.int64]
    vertex_segment: npt.NDArray[np.intp]
    face_albedo: npt.NDArray[np.float32]
    parts: tuple[tuple[int, int, bool], ...]
    vertex_shade: npt.NDArray[np.float32] | None = None

    @classmethod
    def from_segments(cls, segments: Sequence[Segment], *, fabric: float = FABRIC_VARIATION) -> MeshSet:
        """Concatenate the parts of ``segments`` (segment index = position in the sequence).

        Args:
            segments: the segments.
            fabric: relative albedo variation on non-gear segments (0 = flat colours).
        """
        verts, norms, faces, vseg, albedo, parts, shade = [], [], [], [], [], [], []
        rng = np.random.default_rng(FABRIC_SEED)
        offset = 0
        for s, seg in enumerate(segments):
            colour = srgb_to_linear(np.asarray(seg.color, dtype=np.float32) / 255.0)
            for mesh in seg.parts:
                v = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
                fc = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
                verts.append(v)
                norms.append(np.asarray(mesh.normals, dtype=np.float64).reshape(-1, 3))
                faces.append(fc + offset)
                vseg.append(np.full(len(v), s, dtype=np.intp))
                albedo.append(np.broadcast_to(colour, (len(fc), 3)))
                parts.append((offset, offset + len(v), bool(mesh.convex)))
                amount = 0.0 if seg.gear else fabric
                shade.append((1.0 + amount * rng.uniform(-1.0, 1.0, len(v))).astype(np.float32))
                offset += len(v)
        if not verts:
            return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), np.int64),
                       np.zeros(0, np.intp), np.zeros((0, 3), np.float32), ())
        return cls(np.concatenate(verts), np.concatenate(norms), np.concatenate(faces),
                   np.concatenate(vseg), np.concatenate(albedo).astype(np.float32), tuple(parts),
                   np.concatenate(shade))

    def posed(self, segment2world: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """World vertices and normals for per-segment motions.

        Args:
            segment2world: shape (S, 4, 4), reference-to-world motion of every segment.

        Returns:
            ``(vertices, normals)``, each shape (V, 3).
        """
        g = np.asarray(segment2world, dtype=np.float64)[self.vertex_segment]
        rot = g[:, :3, :3]
        v = np.einsum('vij,vj->vi', rot, self.vertices) + g[:, :3, 3]
        n = np.einsum('vij,vj->vi', rot, self.normals)
        return v, n


class ModelLayer(NamedTuple):
    """Shaded meshes over a region of interest, before illumination changes (see module doc).

    Attributes:
        ambient: shape (h, w, 3), float32, ``albedo * k_a`` where covered.
        direct: shape (h, w, 3), float32, ``albedo * k_d * max(0, n . l)`` where covered.
        mask: shape (h, w), bool, pixels where a triangle is the visible surface.
        inv_depth: shape (h, w), float32, z-buffer after drawing.
        face: shape (h, w), int32, visible triangle (-1 none).
        x0: ROI left column (px).
        y0: ROI top row (px).
    """

    ambient: npt.NDArray[np.float32]
    direct: npt.NDArray[np.float32]
    mask: npt.NDArray[np.bool_]
    inv_depth: npt.NDArray[np.float32]
    face: npt.NDArray[np.int32]
    x0: int
    y0: int


def projected_roi(pixels: npt.ArrayLike, width: int, height: int, margin: int = 2) -> tuple[int, int, int, int]:
    """Bounding box ``(x0, y0, x1, y1)`` of finite projected points, clipped to the image."""
    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    px = px[np.all(np.isfinite(px), axis=1)]
    if px.size == 0:
        return 0, 0, 0, 0
    x0 = int(np.clip(np.floor(px[:, 0].min()) - margin, 0, width))
    y0 = int(np.clip(np.floor(px[:, 1].min()) - margin, 0, height))
    x1 = int(np.clip(np.ceil(px[:, 0].max()) + margin + 1, 0, width))
    y1 = int(np.clip(np.ceil(px[:, 1].max()) + margin + 1, 0, height))
    return x0, y0, max(x0, x1), max(y0, y1)


def safe_projection(camera: Camera, points: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Project points, discarding those far outside the field of view.

    A polynomial lens model folds points far outside the image back into it (the radial factor
    turns over), so vertices whose normalised radius exceeds :data:`FOV_MARGIN` times that of the
    image corners get NaN pixels; their triangles are not drawn.

    Args:
        camera: the camera.
        points: shape (N, 3), world points (m).

    Returns:
        ``(pixels (N, 2) with NaN rows, depth (N,))``.
    """
    pc = camera.world_to_camera(points)
    proj = camera.camera_to_pixels(pc)
    corners = np.array([[0.0, 0.0], [camera.width - 1.0, 0.0], [0.0, camera.height - 1.0],
                        [camera.width - 1.0, camera.height - 1.0]])
    r2_max = float(np.max(np.sum(camera.undistort_pixels(corners) ** 2, axis=1))) * FOV_MARGIN ** 2
    with np.errstate(divide='ignore', invalid='ignore'):
        r2 = (pc[:, 0] ** 2 + pc[:, 1] ** 2) / pc[:, 2] ** 2
    pixels = proj.pixels.copy()
    pixels[~(r2 <= r2_max) | ~proj.in_front] = np.nan
    return pixels, proj.depth


def render_meshes(
    camera: Camera,
    meshes: MeshSet,
    vertices: npt.ArrayLike,
    normals: npt.ArrayLike,
    light: Light,
    *,
    roi: tuple[int, int, int, int] | None = None,
    inv_depth_init: npt.ArrayLike | None = None,
    cull_backfaces: bool = True,
) -> ModelLayer:
    """Rasterise and shade posed meshes in one camera.

    Args:
        camera: the camera (its ``project_with_depth`` applies the distortion).
        meshes: the mesh set (faces, albedo).
        vertices: shape (V, 3), world vertices (m).
        normals: shape (V, 3), world vertex normals.
        light: the light.
        roi: pixel rectangle to draw into; default the bounding box of the projected vertices.
        inv_depth_init: shape of the ROI, inverse depth of what is already there (background
            geometry occludes the meshes where it is nearer).
        cull_backfaces: skip triangles facing away from the camera (closed, outward-oriented meshes).

    Returns:
        The :class:`ModelLayer`.
    """
    v = np.asarray(vertices, dtype=np.float64)
    pixels, depth = safe_projection(camera, v)
    if roi is None:
        roi = projected_roi(pixels, camera.width, camera.height)
    face_mask = None
    if cull_backfaces and len(meshes.faces):
        tri = v[meshes.faces]
        geo_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        face_mask = np.einsum('fi,fi->f', geo_n, tri.mean(axis=1) - camera.center) < 0.0
    ras = rasterize(pixels, depth, meshes.faces, roi, inv_depth_init=inv_depth_init,
                    face_mask=face_mask)
    h, w = ras.face.shape
    ambient = np.zeros((h, w, 3), dtype=np.float32)
    direct = np.zeros((h, w, 3), dtype=np.float32)
    mask = ras.face >= 0
    if mask.any():
        fid = ras.face[mask]
        lam = ras.bary[mask]
        nrm = np.asarray(normals, dtype=np.float64)[meshes.faces[fid]]  # (P, 3, 3)
        n = np.einsum('pk,pki->pi', lam, nrm)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        lambert = np.clip(n @ light.unit(), 0.0, None).astype(np.float32)
        alb = meshes.face_albedo[fid]
        if meshes.vertex_shade is not None:
            alb = alb * np.einsum('pk,pk->p', lam, meshes.vertex_shade[meshes.faces[fid]])[:, None]
        ambient[mask] = alb * np.float32(light.ambient)
        direct[mask] = alb * (np.float32(light.diffuse) * lambert)[:, None]
    return ModelLayer(ambient, direct, mask, ras.inv_depth, ras.face, ras.x0, ras.y0)


def ground_shadow_points(points: npt.ArrayLike, light: Light) -> FloatArray:
    """Project points along the light direction onto the ground plane z = 0.

    Args:
        points: shape (N, 3), world points (m).
        light: the light (its direction must point upwards, ``l_z > 0``).

    Returns:
        shape (N, 3), points on z = 0 (points below the ground stay where they hit it).
    """
    p = np.asarray(points, dtype=np.float64)
    d = light.unit()
    if d[2] <= 1e-6:
        msg = f'light direction {light.direction} must point upwards (z > 0) to cast ground shadows'
        raise SynthError(msg)
    s = np.clip(p[:, 2], 0.0, None) / d[2]
    out = p - s[:, None] * d[None, :]
    out[:, 2] = 0.0
    return out


def shadow_mask(
    camera: Camera,
    meshes: MeshSet,
    vertices: npt.ArrayLike,
    light: Light,
) -> npt.NDArray[np.uint8]:
    """Hard cast shadow of posed meshes on the ground plane, as seen by a camera.

    Each convex part's shadow is the convex hull of its vertices projected onto z = 0 along the
    light; it is projected into the camera and filled as one convex polygon (the projection of a
    planar convex polygon stays convex up to lens distortion, negligible over a shadow). Non-convex
    parts are filled triangle by triangle.

    Args:
        camera: the camera.
        meshes: the mesh set (its ``parts`` say which vertex ranges are convex).
        vertices: shape (V, 3), world vertices (m).
        light: the light casting the shadow.

    Returns:
        shape (height, width), uint8, 1 where the ground is in the shadow of the meshes.
    """
    mask = np.zeros((camera.height, camera.width), dtype=np.uint8)
    v = np.asarray(vertices, dtype=np.float64)
    if not len(v):
        return mask
    ground = ground_shadow_points(v, light)
    shift = 4  # sub-pixel precision of cv2 polygon filling: 1/16 px
    polys = []
    for start, stop, convex in meshes.parts:
        g = ground[start:stop]
        if convex:
            hull = cv2.convexHull(g[:, :2].astype(np.float32)).reshape(-1, 2)
            pts3 = np.concatenate([hull.astype(np.float64), np.zeros((len(hull), 1))], axis=1)
            px = safe_projection(camera, pts3)[0]
            if np.all(np.isfinite(px)):
                cv2.fillConvexPoly(mask, np.round(px * (1 << shift)).astype(np.int32), 1, cv2.LINE_8, shift)
        else:
            fc = meshes.faces[(meshes.faces[:, 0] >= start) & (meshes.faces[:, 0] < stop)]
            px = safe_projection(camera, ground)[0]
            tri = px[fc]
            ok = np.all(np.isfinite(tri).reshape(len(tri), -1), axis=1)
            polys.extend(np.round(t * (1 << shift)).astype(np.int32) for t in tri[ok])
    if polys:
        cv2.fillPoly(mask, polys, 1, cv2.LINE_8, shift)
    return mask


@dataclass(frozen=True)
class Illumination:
    """Light changes over time: exposure gain, colour temperature and a moving shadow band.

    ``gain(t) = 1 + sum_k a_k sin(2 pi t / T_k + phi_k)``; the tint interpolates between warm and
    cool white with ``sin(2 pi t / tint_period_s)``; the band (a cloud or a passer-by's shadow) is
    a soft stripe of width ``band_width_m`` on the ground, perpendicular to ``band_direction``,
    moving at ``band_speed_m_s``, where the direct light drops by ``band_depth``.

    Attributes:
        gain_amplitudes: amplitudes a_k of the gain oscillations.
        gain_periods_s: their periods T_k (s).
        gain_phases: their phases phi_k (rad).
        tint_amplitude: 0 = white; 1 = full warm/cool swing (about 3000 K <-> 9000 K).
        tint_period_s: period of the colour-temperature swing (s).
        band_direction: shape (2,), ground direction the band moves along.
        band_speed_m_s: band speed (m/s).
        band_offset_m: band position at t = 0 along its direction (m).
        band_width_m: band width (m).
        band_depth: fraction of the direct light blocked inside the band (0..1).
        band_period_m: the band repeats every this many metres (m).
    """

    gain_amplitudes: tuple[float, ...] = (0.3, 0.12)
    gain_periods_s: tuple[float, ...] = (0.9, 0.31)
    gain_phases: tuple[float, ...] = (-np.pi / 2, 0.0)
    tint_amplitude: float = 0.8
    tint_period_s: float = 1.2
    band_direction: tuple[float, float] = (1.0, 0.3)
    band_speed_m_s: float = 5.0
    band_offset_m: float = -1.0
    band_width_m: float = 3.0
    band_depth: float = 0.8
    band_period_m: float = 14.0

    def gain(self, t: float) -> float:
        """Exposure gain at time ``t`` (s)."""
        g = 1.0
        for a, p, ph in zip(self.gain_amplitudes, self.gain_periods_s, self.gain_phases):
            g += a * np.sin(2.0 * np.pi * t / p + ph)
        return float(max(g, 0.05))

    def tint(self, t: float) -> npt.NDArray[np.float32]:
        """RGB multipliers of the colour temperature at ``t`` (s), shape (3,), mean about 1."""
        s = self.tint_amplitude * np.sin(2.0 * np.pi * t / self.tint_period_s)
        warm = np.array([1.12, 1.0, 0.82])
        cool = np.array([0.88, 1.0, 1.16])
        mix = np.ones(3) + max(s, 0.0) * (warm - 1.0) + max(-s, 0.0) * (cool - 1.0)
        return mix.astype(np.float32)

    def band_visibility(self, world_xy: npt.ArrayLike, t: float) -> npt.NDArray[np.float32]:
        """Direct-light visibility in [1 - band_depth, 1] at ground points ``world_xy`` (..., 2)."""
        xy = np.asarray(world_xy, dtype=np.float32)
        d = np.asarray(self.band_direction, dtype=np.float32)
        d = d / np.linalg.norm(d)
        s = xy[..., 0] * d[0] + xy[..., 1] * d[1] - np.float32(self.band_offset_m + self.band_speed_m_s * t)
        s = np.mod(s + self.band_period_m / 2, self.band_period_m) - self.band_period_m / 2
        # Soft edges (penumbra of a cloud): a raised-cosine profile over the band width.
        half = np.float32(self.band_width_m / 2)
        inside = np.clip(1.0 - np.abs(s) / half, 0.0, 1.0)
        prof = np.float32(0.5) - np.float32(0.5) * np.cos(np.float32(np.pi) * np.minimum(inside * 2, 1.0))
        return (1.0 - np.float32(self.band_depth) * prof).astype(np.float32)


def apply_sensor(
    radiance: npt.NDArray[np.float32],
    rng: np.random.Generator,
    *,
    noise_sigma: float = 3.0,
    blur_sigma: float = 0.6,
) -> npt.NDArray[np.uint8]:
    """Camera model: optical blur, Gaussian read noise, gamma, quantisation.

    Args:
        radiance: shape (H, W, 3), float32 linear RGB, 1.0 = white.
        rng: the frame's generator (seeded per scene, camera and frame).
        noise_sigma: standard deviation of the read noise (8-bit digital numbers).
        blur_sigma: Gaussian point-spread function (px); 0 disables it.

    Returns:
        shape (H, W, 3), uint8 RGB.
    """
    img = radiance
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    img = np.power(np.clip(img, 0.0, 1.5), np.float32(1 / GAMMA)) * np.float32(255.0)
    if noise_sigma > 0:
        noise = rng.standard_normal(img.shape, dtype=np.float32)
        img += noise * np.float32(noise_sigma)
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)
