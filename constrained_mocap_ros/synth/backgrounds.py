"""Procedural environments: a sunny meadow with a table cloth and an indoor lab with clutter.

An environment is ray-cast once per camera into a :class:`BackgroundLayer` (albedo split into an
ambient and a direct-light part, emissive sky, inverse depth, which pixels show the ground, the
world point of every pixel). Static meshes (the bike frame, boxes in the lab) are rasterised into
it with the same z-buffer as the athlete, so they occlude the athlete correctly, and their hard
shadows are baked into the ground. Per frame only the athlete and its shadow are drawn over it.

Textures are drawn with OpenCV shapes, stripes, checkers and multi-scale noise into images that
are sampled in world coordinates with ``cv2.remap``; a few surfaces use the athlete's clothes
colours so that colour alone does not separate the athlete from the background.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Sequence

import cv2
import numpy as np
import numpy.typing as npt

from .errors import SynthError
from .render import Light, MeshSet, render_meshes, shadow_mask, srgb_to_linear

if TYPE_CHECKING:
    from constrained_mocap_ros.camera import Camera
    from constrained_mocap_ros.model.types import Segment

__all__ = [
    'ENVIRONMENTS',
    'BackgroundLayer',
    'Environment',
    'box_segment',
    'make_environment',
]

FloatArray = npt.NDArray[np.float64]

#: Environment kinds :func:`make_environment` builds.
ENVIRONMENTS = ('outdoor', 'lab')


class BackgroundLayer(NamedTuple):
    """A camera's view of the static scene, before per-frame lighting (see :mod:`.render`).

    Attributes:
        ambient: shape (H, W, 3), float32, linear ``albedo * k_a``.
        direct: shape (H, W, 3), float32, linear ``albedo * k_d * max(0, n . l)``, static shadows baked in.
        emissive: shape (H, W, 3), float32, sky radiance (0 elsewhere).
        inv_depth: shape (H, W), float32, 1 / z of the visible static surface (0 for the sky).
        ground: shape (H, W), bool, the visible surface is the ground plane z = 0.
        world_xy: shape (H, W, 2), float32, world x, y of the visible surface point (m).
    """

    ambient: npt.NDArray[np.float32]
    direct: npt.NDArray[np.float32]
    emissive: npt.NDArray[np.float32]
    inv_depth: npt.NDArray[np.float32]
    ground: npt.NDArray[np.bool_]
    world_xy: npt.NDArray[np.float32]


# ----------------------------------------------------------------------------- texture helpers
def _noise(rng: np.random.Generator, h: int, w: int, scales: Sequence[int], weights: Sequence[float]) -> np.ndarray:
    """Multi-scale value noise in about [-1, 1], shape (h, w), float32 (tileable: wrap-padded)."""
    out = np.zeros((h, w), dtype=np.float32)
    for s, wt in zip(scales, weights):
        gh, gw = max(2, h // s), max(2, w // s)
        grid = rng.standard_normal((gh, gw)).astype(np.float32)
        grid = np.pad(grid, ((0, 1), (0, 1)), mode='wrap')
        up = cv2.resize(grid, (w + w // gw, h + h // gh), interpolation=cv2.INTER_CUBIC)[:h, :w]
        out += wt * up
    return out / max(sum(weights), 1e-6)


def _colour(rgb: Sequence[float]) -> np.ndarray:
    return np.asarray(rgb, dtype=np.float32)


def _jitter(rng: np.random.Generator, rgb: Sequence[float], amount: float = 25.0) -> tuple[float, float, float]:
    c = np.clip(np.asarray(rgb, dtype=np.float64) + rng.uniform(-amount, amount, 3), 0, 255)
    return tuple(float(x) for x in c)


def _shade_noise(img: np.ndarray, rng: np.random.Generator, amount: float, scales=(64, 16, 4)) -> np.ndarray:
    n = _noise(rng, img.shape[0], img.shape[1], scales, (1.0, 0.6, 0.4))
    return np.clip(img * (1.0 + amount * n[..., None]), 0, 255)


def _grass_tile(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    base = _noise(rng, size, size, (128, 32, 8, 2), (1.0, 0.8, 0.6, 0.7))
    g = np.empty((size, size, 3), dtype=np.float32)
    g[..., 0] = 70 + 30 * base
    g[..., 1] = 120 + 40 * base
    g[..., 2] = 45 + 20 * base
    dirt = _noise(rng, size, size, (96, 24), (1.0, 0.5)) > 0.55
    g[dirt] = g[dirt] * 0.5 + _colour((120, 100, 70)) * 0.5
    for _ in range(300):  # blades / clover
        c = _jitter(rng, (60, 140, 50), 35)
        p = rng.integers(0, size, 2)
        cv2.line(g, tuple(int(v) for v in p), tuple(int(v) for v in p + rng.integers(-6, 7, 2)), c, 1)
    return np.clip(g, 0, 255)


def _cloth_texture(rng: np.random.Generator, size_px: int, check_px: int, colour_a, colour_b) -> np.ndarray:
    """Gingham table cloth: two overlapping stripe sets of ``colour_a`` over ``colour_b``."""
    idx = np.arange(size_px) // check_px % 2
    ca, cb = _colour(colour_a), _colour(colour_b)
    mix = (idx[:, None].astype(np.float32) + idx[None, :].astype(np.float32)) / 2.0
    cloth = cb[None, None, :] * (1 - mix[..., None]) + ca[None, None, :] * mix[..., None]
    folds = _noise(rng, size_px, size_px, (max(size_px // 4, 2), max(size_px // 16, 2)), (1.0, 0.5))
    return np.clip(cloth * (1.0 + 0.12 * folds[..., None]), 0, 255)


def _backdrop_outdoor(rng: np.random.Generator, w: int, h: int, clothes: Sequence[tuple[int, int, int]]) -> np.ndarray:
    """Panorama on a cylinder (x = arc length, y = height from the top): trees, houses, people."""
    img = np.zeros((h, w, 4), dtype=np.float32)  # RGB + opacity (0 = sky shows through)
    # Tree line with irregular top.
    tops = np.clip(0.35 + 0.25 * _noise(rng, 1, w, (200, 40), (1.0, 0.5))[0], 0.1, 0.62) * h
    rows = np.arange(h)[:, None]
    trees = rows > tops[None, :]
    img[trees] = (40, 80, 35, 255)
    for _ in range(int(w / 12)):  # crowns in several greens
        c = _jitter(rng, rng.choice(np.array([(35, 75, 30), (70, 110, 40), (90, 120, 60), (30, 60, 45)])), 15)
        x = int(rng.integers(0, w))
        y = int(rng.uniform(0.25, 0.7) * h)
        cv2.ellipse(img, (x, y), (int(rng.integers(15, 60)), int(rng.integers(20, 70))), 0, 0, 360, (*c, 255), -1)
    rgb = np.ascontiguousarray(img[..., :3])
    alpha = img[..., 3].copy()
    img = rgb
    # Houses, sheds, a fence, cars, bystanders.
    for _ in range(int(w / 300)):
        x = int(rng.integers(0, w))
        bw, bh = int(rng.integers(120, 320)), int(rng.integers(80, 200))
        c = _jitter(rng, rng.choice(np.array([(180, 170, 160), (150, 70, 50), (200, 190, 150), (120, 120, 130)])), 20)
        cv2.rectangle(img, (x, h - bh - 40), (x + bw, h - 40), c, -1)
        cv2.rectangle(alpha, (x, h - bh - 40), (x + bw, h - 40), 255, -1)
        roof = np.array([[x - 10, h - bh - 40], [x + bw // 2, h - bh - 90], [x + bw + 10, h - bh - 40]], np.int32)
        cv2.fillConvexPoly(img, roof, _jitter(rng, (90, 50, 40), 20))
        cv2.fillConvexPoly(alpha, roof, 255)
        for wx in range(x + 15, x + bw - 25, 40):
            for wy in range(h - bh - 25, h - 60, 45):
                cv2.rectangle(img, (wx, wy), (wx + 20, wy + 25), _jitter(rng, (60, 80, 100), 20), -1)
    for x in range(0, w, 9):  # picket fence
        cv2.rectangle(img, (x, h - 70), (x + 4, h), (205, 200, 190), -1)
    cv2.rectangle(img, (0, h - 60), (w, h - 55), (180, 175, 165), -1)
    for _ in range(int(w / 150)):  # bystanders and bags in the athlete's colours
        c = _jitter(rng, clothes[int(rng.integers(0, len(clothes)))] if clothes else (200, 50, 50), 20)
        x = int(rng.integers(0, w))
        ph = int(rng.integers(60, 110))
        cv2.rectangle(img, (x, h - ph), (x + int(rng.integers(12, 30)), h - ph // 2), c, -1)
        cv2.rectangle(img, (x + 2, h - ph // 2), (x + 20, h), _jitter(rng, (50, 50, 70), 20), -1)
        cv2.circle(img, (x + 10, h - ph - 8), 8, _jitter(rng, (200, 160, 130), 20), -1)
    alpha[h - 120:] = 255
    return np.concatenate([_shade_noise(img, rng, 0.15), alpha[..., None]], axis=2)


def _wall_texture(rng: np.random.Generator, w: int, h: int, clothes: Sequence[tuple[int, int, int]], kind: int) -> np.ndarray:
    """A lab wall (x = along the wall, y = from the ceiling down), 1 px = 1 cm."""
    base = [(205, 200, 185), (180, 190, 200), (215, 210, 200), (170, 160, 150)][kind % 4]
    img = np.zeros((h, w, 3), dtype=np.float32)
    img[:] = _colour(base)
    if kind % 2 == 0:  # vertical stripes (wallpaper / acoustic panels)
        for x in range(0, w, 24):
            cv2.rectangle(img, (x, 0), (x + 8, h), _jitter(rng, np.array(base) * 0.85, 8), -1)
    cv2.rectangle(img, (0, h - 12), (w, h), (90, 80, 70), -1)  # skirting board
    # Shelves with boxes and binders.
    for _ in range(3):
        x = int(rng.integers(0, w - 150))
        sw = int(rng.integers(100, 220))
        y0 = int(rng.integers(60, 140))
        for level in range(int(rng.integers(2, 5))):
            y = y0 + level * 45
            cv2.rectangle(img, (x, y), (x + sw, y + 4), (110, 80, 50), -1)
            cx = x + 2
            while cx < x + sw - 10:
                bw = int(rng.integers(4, 20))
                bh = int(rng.integers(15, 38))
                c = _jitter(rng, clothes[int(rng.integers(0, len(clothes)))] if clothes and rng.random() < 0.3
                            else rng.integers(30, 230, 3), 20)
                cv2.rectangle(img, (cx, y - bh), (cx + bw, y), c, -1)
                cx += bw + 1
    # Posters, a checkerboard, a whiteboard with scribbles, a door.
    for _ in range(4):
        x, y = int(rng.integers(0, w - 80)), int(rng.integers(20, h - 140))
        pw, ph = int(rng.integers(40, 90)), int(rng.integers(50, 110))
        c = _jitter(rng, clothes[int(rng.integers(0, len(clothes)))] if clothes and rng.random() < 0.5
                    else rng.integers(30, 230, 3), 30)
        cv2.rectangle(img, (x, y), (x + pw, y + ph), c, -1)
        for _ in range(5):
            cv2.circle(img, (x + int(rng.integers(0, pw)), y + int(rng.integers(0, ph))),
                       int(rng.integers(3, 15)), _jitter(rng, rng.integers(0, 255, 3), 10), -1)
    x = int(rng.integers(0, w - 70))
    for i in range(7):
        for j in range(5):
            if (i + j) % 2:
                cv2.rectangle(img, (x + i * 9, 40 + j * 9), (x + i * 9 + 9, 49 + j * 9), (20, 20, 20), -1)
    x = int(rng.integers(0, w - 160))
    cv2.rectangle(img, (x, 30), (x + 150, 110), (240, 240, 238), -1)
    for _ in range(12):
        p = (x + int(rng.integers(5, 145)), 30 + int(rng.integers(5, 75)))
        cv2.line(img, p, (p[0] + int(rng.integers(-30, 30)), p[1] + int(rng.integers(-8, 8))),
                 _jitter(rng, (30, 60, 160), 40), 2)
    if kind == 1:
        x = int(rng.integers(0, w - 100))
        cv2.rectangle(img, (x, h - 210), (x + 90, h - 12), (140, 100, 60), -1)
        cv2.circle(img, (x + 78, h - 110), 4, (220, 200, 80), -1)
    return _shade_noise(img, rng, 0.08, (48, 12, 3))


def _floor_lab(rng: np.random.Generator, size: int) -> np.ndarray:
    """Rubber mat tiles with tape marks, 1 px = 1 cm, shape (size, size, 3)."""
    img = np.zeros((size, size, 3), dtype=np.float32)
    tile = 50
    for i in range(0, size, tile):
        for j in range(0, size, tile):
            c = _jitter(rng, (75, 78, 82) if (i // tile + j // tile) % 2 else (95, 92, 88), 10)
            cv2.rectangle(img, (j, i), (j + tile - 1, i + tile - 1), c, -1)
    for _ in range(8):
        p = rng.integers(0, size, 2)
        q = p + rng.integers(-150, 150, 2)
        cv2.line(img, tuple(int(v) for v in p), tuple(int(v) for v in q), _jitter(rng, (220, 190, 40), 30), 5)
    for _ in range(25):  # dumbbells, towels, cables
        c = _jitter(rng, rng.integers(20, 230, 3), 20)
        p = (int(rng.integers(0, size)), int(rng.integers(0, size)))
        if rng.random() < 0.5:
            cv2.ellipse(img, p, (int(rng.integers(6, 30)), int(rng.integers(4, 15))), float(rng.uniform(0, 180)), 0, 360, c, -1)
        else:
            cv2.polylines(img, [np.cumsum(rng.integers(-15, 16, (8, 2)), axis=0).astype(np.int32) + np.array(p, np.int32)],
                          False, c, 2)
    return _shade_noise(img, rng, 0.1, (64, 8, 2))


# ----------------------------------------------------------------------------- meshes
def box_segment(
    name: str, center: Sequence[float], size: Sequence[float], color: Sequence[int], yaw: float = 0.0,
    *, step: float = 0.1,
) -> Segment:
    """A static box as a one-part Segment (world coordinates), for clutter.

    Args:
        name: segment name.
        center: shape (3,), box centre (m).
        size: shape (3,), edge lengths along its own x, y, z (m).
        color: RGB 0-255.
        yaw: rotation about world z (rad).
        step: largest grid cell on a face (m).

    Returns:
        The Segment (convex, flat-shaded: own vertices per face so normals are face normals).
    """
    from constrained_mocap_ros.model.types import Mesh, Segment

    hx, hy, hz = (float(s) / 2 for s in size)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    verts, norms, faces = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v = np.cross(n, u)
            half = np.array([hx, hy, hz])
            # A grid of cells <= step on each face: small triangles, so clipping at the field of
            # view border (render.safe_projection) leaves no visible holes.
            nu = max(1, int(np.ceil(2 * abs(u @ half) / step)))
            nv = max(1, int(np.ceil(2 * abs(v @ half) / step)))
            base = len(verts)
            for j in range(nv + 1):
                for i in range(nu + 1):
                    a, b = -1 + 2 * i / nu, -1 + 2 * j / nv
                    verts.append(n * half + a * u * half + b * v * half)
                    norms.append(n)
            for j in range(nv):
                for i in range(nu):
                    q = base + j * (nu + 1) + i
                    faces.extend([(q, q + 1, q + nu + 2), (q, q + nu + 2, q + nu + 1)])
    vw = np.asarray(verts) @ rot.T + np.asarray(center, dtype=np.float64)
    nw = np.asarray(norms) @ rot.T
    mesh = Mesh(vw, np.asarray(faces, dtype=np.int64), nw, convex=True)
    return Segment(name, None, (mesh,), tuple(int(x) for x in color), gear=True)


# ----------------------------------------------------------------------------- environments
@dataclass(frozen=True)
class Environment:
    """A static scene: ground, surroundings, static meshes and the light.

    Build one with :func:`make_environment`; :meth:`render` gives a camera's
    :class:`BackgroundLayer`.

    Attributes:
        kind: 'outdoor' or 'lab'.
        light: the sun or the key lamp.
        static_meshes: world-fixed segments (the model's world objects and clutter boxes).
        textures: name -> uint8-range float32 texture image.
        extent: half size of the lab room (m) or radius of the outdoor backdrop cylinder (m).
        height: lab ceiling height or backdrop height (m).
        cloth_half: half size of the table cloth around the origin (m), 0 for none.
    """

    kind: str
    light: Light
    static_meshes: tuple[Segment, ...]
    textures: dict
    extent: float
    height: float
    cloth_half: float = 0.0

    def render(self, camera: Camera) -> BackgroundLayer:
        """Ray-cast the environment and rasterise the static meshes for one camera."""
        h, w = camera.height, camera.width
        uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        origins, dirs = camera.pixel_rays(np.stack([uu.ravel(), vv.ravel()], axis=1))
        c = origins[0]
        albedo = np.zeros((h * w, 3), dtype=np.float32)
        normal = np.zeros((h * w, 3), dtype=np.float32)
        emissive = np.zeros((h * w, 3), dtype=np.float32)
        t_hit = np.full(h * w, np.inf)
        ground = np.zeros(h * w, dtype=bool)
        with np.errstate(divide='ignore', invalid='ignore'):
            t_ground = np.where(dirs[:, 2] < -1e-9, -c[2] / dirs[:, 2], np.inf)
        if self.kind == 'outdoor':
            # Backdrop cylinder of radius R around the origin (camera inside it).
            a = dirs[:, 0] ** 2 + dirs[:, 1] ** 2
            b = 2 * (c[0] * dirs[:, 0] + c[1] * dirs[:, 1])
            cc = c[0] ** 2 + c[1] ** 2 - self.extent ** 2
            with np.errstate(divide='ignore', invalid='ignore'):
                t_cyl = (-b + np.sqrt(np.maximum(b * b - 4 * a * cc, 0))) / (2 * a)
            p_cyl = c + t_cyl[:, None] * dirs
            on_cyl = (t_cyl > 0) & (p_cyl[:, 2] >= 0) & (p_cyl[:, 2] <= self.height) & (t_cyl < t_ground)
            btex = self.textures['backdrop']
            ang = np.arctan2(p_cyl[:, 1], p_cyl[:, 0])
            bx_all = ((ang + np.pi) / (2 * np.pi) * btex.shape[1]).astype(np.float32)
            by_all = ((1.0 - p_cyl[:, 2] / self.height) * btex.shape[0]).astype(np.float32)
            opaque = np.zeros(len(dirs), dtype=bool)
            opaque[on_cyl] = _sample(btex[..., 3:].repeat(3, axis=2), bx_all[on_cyl], by_all[on_cyl],
                                     wrap=True, period=btex.shape[1])[:, 0] > 127
            on_cyl &= opaque
            on_ground = np.isfinite(t_ground) & ~on_cyl
            sky = ~on_cyl & ~on_ground
            # Ground: grass everywhere (tiled), the table cloth near the origin.
            pg = c + np.where(on_ground, t_ground, 0)[:, None] * dirs
            tex = self.textures['grass']
            tsz = tex.shape[0]
            gx = (pg[:, 0] * 100.0).astype(np.float32)  # 1 px = 1 cm
            gy = (pg[:, 1] * 100.0).astype(np.float32)
            albedo[on_ground] = _sample(tex, gx[on_ground], gy[on_ground], wrap=True, period=tsz)
            cloth = on_ground & (np.abs(pg[:, 0]) < self.cloth_half) & (np.abs(pg[:, 1]) < self.cloth_half)
            ctex = self.textures['cloth']
            scale = ctex.shape[0] / (2 * self.cloth_half)
            albedo[cloth] = _sample(ctex, ((pg[cloth, 0] + self.cloth_half) * scale).astype(np.float32),
                                    ((pg[cloth, 1] + self.cloth_half) * scale).astype(np.float32))
            normal[on_ground] = (0, 0, 1)
            t_hit[on_ground] = t_ground[on_ground]
            ground = on_ground
            # Backdrop: arc length and height.
            albedo[on_cyl] = _sample(np.ascontiguousarray(btex[..., :3]), bx_all[on_cyl], by_all[on_cyl],
                                     wrap=True, period=btex.shape[1])
            normal[on_cyl] = np.stack([-p_cyl[on_cyl, 0], -p_cyl[on_cyl, 1], np.zeros(on_cyl.sum())], 1) / self.extent
            t_hit[on_cyl] = t_cyl[on_cyl]
            # Sky: gradient plus clouds, emissive.
            d = dirs[sky]
            elev = np.clip(d[:, 2], 0, 1)[:, None]
            horizon, zenith = _colour((190, 210, 235)), _colour((70, 120, 200))
            col = horizon * (1 - elev) + zenith * elev
            stex = self.textures['clouds']
            az = np.arctan2(d[:, 1], d[:, 0])
            sx = ((az + np.pi) / (2 * np.pi) * stex.shape[1]).astype(np.float32)
            sy = (np.clip(1 - elev[:, 0] * 2.5, 0, 1) * (stex.shape[0] - 1)).astype(np.float32)
            cl = _sample(stex, sx, sy, wrap=True, period=stex.shape[1])[:, :1] / 255.0
            col = col * (1 - cl) + _colour((245, 245, 248)) * cl
            emissive[sky] = srgb_to_linear(col / 255.0)
        else:
            # Room [-E, E]^2 x [0, H]: floor, ceiling and four walls; camera inside.
            best_t = np.full(h * w, np.inf)
            face = np.full(h * w, -1)
            planes = [(2, 0.0, 0), (2, self.height, 1), (0, -self.extent, 2), (0, self.extent, 3),
                      (1, -self.extent, 4), (1, self.extent, 5)]
            for axis, value, fid in planes:
                with np.errstate(divide='ignore', invalid='ignore'):
                    t = (value - c[axis]) / dirs[:, axis]
                better = (t > 1e-6) & (t < best_t)
                best_t[better] = t[better]
                face[better] = fid
            p = c + best_t[:, None] * dirs
            for fid in range(6):
                sel = face == fid
                if not sel.any():
                    continue
                q = p[sel]
                if fid == 0:
                    tex = self.textures['floor']
                    u, v = (q[:, 0] + self.extent) * 100, (q[:, 1] + self.extent) * 100
                    normal[sel] = (0, 0, 1)
                elif fid == 1:
                    tex = self.textures['ceiling']
                    u, v = (q[:, 0] + self.extent) * 100, (q[:, 1] + self.extent) * 100
                    normal[sel] = (0, 0, -1)
                else:
                    tex = self.textures[f'wall{fid - 2}']
                    along = q[:, 1] if fid in (2, 3) else q[:, 0]
                    u, v = (along + self.extent) * 100, (self.height - q[:, 2]) * 100
                    n = np.zeros(3)
                    n[0 if fid in (2, 3) else 1] = 1.0 if fid in (2, 4) else -1.0
                    normal[sel] = n
                albedo[sel] = _sample(tex, u.astype(np.float32), v.astype(np.float32))
            t_hit = best_t
            ground = face == 0
        hit = np.isfinite(t_hit)
        world = c + np.where(hit, t_hit, 1e3)[:, None] * dirs
        depth = np.where(hit, (world - c) @ camera.camera2world[:3, 2], np.inf)
        inv_depth = np.where(hit, 1.0 / np.maximum(depth, 1e-6), 0.0).astype(np.float32)
        alb_lin = srgb_to_linear(albedo / 255.0)
        lam = np.clip(normal @ self.light.unit().astype(np.float32), 0, None)
        ambient = alb_lin * np.float32(self.light.ambient)
        direct = alb_lin * (np.float32(self.light.diffuse) * lam)[:, None]
        shape3 = (h, w, 3)
        ambient, direct, emissive = ambient.reshape(shape3), direct.reshape(shape3), emissive.reshape(shape3)
        inv_depth = inv_depth.reshape(h, w)
        ground = ground.reshape(h, w)
        world_xy = world[:, :2].astype(np.float32).reshape(h, w, 2)
        if self.static_meshes:
            meshes = MeshSet.from_segments(self.static_meshes)
            shadow = shadow_mask(camera, meshes, meshes.vertices, self.light).astype(bool)
            direct[shadow & ground] = 0.0
            layer = render_meshes(camera, meshes, meshes.vertices, meshes.normals, self.light,
                                  roi=(0, 0, w, h), inv_depth_init=inv_depth)
            m = layer.mask
            ambient[m] = layer.ambient[m]
            direct[m] = layer.direct[m]
            emissive[m] = 0.0
            ground = ground & ~m
            inv_depth = layer.inv_depth
        return BackgroundLayer(ambient, direct, emissive, inv_depth, ground, world_xy)


def _sample(tex: np.ndarray, x: np.ndarray, y: np.ndarray, *, wrap: bool = False, period: int = 0) -> np.ndarray:
    """Bilinear texture lookup at float pixel coordinates, shape (N, 3) float32."""
    if x.size == 0:
        return np.zeros((0, 3), dtype=np.float32)
    if wrap and period:
        x = np.mod(x, period).astype(np.float32)
        y = np.mod(y, tex.shape[0]).astype(np.float32) if tex.shape[0] == period else y
    border = cv2.BORDER_WRAP if wrap else cv2.BORDER_REPLICATE
    # remap wants maps under 32767 rows/cols: lay the N lookups out as rows of 1024.
    n = x.size
    cols = 1024
    rows = -(-n // cols)
    mx = np.zeros(rows * cols, dtype=np.float32)
    my = np.zeros(rows * cols, dtype=np.float32)
    mx[:n], my[:n] = x, y
    out = cv2.remap(tex.astype(np.float32), mx.reshape(rows, cols), my.reshape(rows, cols), cv2.INTER_LINEAR,
                    borderMode=border)
    return out.reshape(-1, 3)[:n]


def make_environment(
    kind: str,
    *,
    seed: int = 0,
    static_meshes: Sequence[Segment] = (),
    clothes: Sequence[tuple[int, int, int]] = (),
    light: Light | None = None,
) -> Environment:
    """Build a procedural environment.

    Args:
        kind: 'outdoor' (meadow, table cloth, trees and houses, sky; low sun, hard shadows) or
            'lab' (room with shelves, posters, mat floor; a key lamp; clutter boxes).
        seed: seed of every random choice (textures, clutter).
        static_meshes: world-fixed segments to include (the model's world objects).
        clothes: the athlete's colours (RGB 0-255); some background items reuse them.
        light: override the default light.

    Returns:
        The Environment.

    Raises:
        SynthError: unknown kind.
    """
    if kind not in ENVIRONMENTS:
        msg = f'environment kind {kind!r} unknown, expected one of {ENVIRONMENTS}'
        raise SynthError(msg)
    rng = np.random.default_rng([seed, ENVIRONMENTS.index(kind), 7919])
    clothes = tuple(tuple(int(v) for v in c) for c in clothes)
    if kind == 'outdoor':
        # Low summer-evening sun (40 deg elevation): long hard shadows.
        light = light or Light((0.60, -0.35, 0.64), ambient=0.2, diffuse=0.95)
        near = clothes[0] if clothes else (200, 40, 40)
        textures = {
            'grass': _grass_tile(rng),
            'cloth': _cloth_texture(rng, 600, 25, _jitter(rng, near, 15), (235, 235, 230)),
            'backdrop': _backdrop_outdoor(rng, 4096, 420, clothes),
            'clouds': np.repeat(np.clip((_noise(rng, 128, 1024, (64, 16, 4), (1, .6, .3)) - 0.35) * 500, 0, 255)
                                [..., None], 3, axis=2).astype(np.float32),
        }
        # Outside the camera ring (r > 5 m): in the background of the views, never in front of a camera.
        clutter = [
            box_segment('cooler_box', (4.4, 3.6, 0.2), (0.6, 0.4, 0.4), _jitter(rng, near, 20), 0.4),
            box_segment('bench', (-5.4, 3.0, 0.22), (1.6, 0.4, 0.44), (120, 90, 60), -0.3),
            box_segment('bag', (1.5, -5.3, 0.15), (0.5, 0.3, 0.3), _jitter(rng, clothes[-1] if clothes else (40, 40, 120), 20), 1.2),
            box_segment('table', (-3.0, -5.0, 0.37), (1.2, 0.7, 0.74), (200, 200, 195), 0.2),
        ]
        return Environment(kind, light, tuple(static_meshes) + tuple(clutter), textures, 14.0, 7.0, 1.6)
    light = light or Light((-0.3, 0.5, 0.81), ambient=0.4, diffuse=0.7)
    textures = {'floor': _floor_lab(rng, 700), 'ceiling': _shade_noise(np.full((700, 700, 3), 225, np.float32), rng, 0.05)}
    for i in range(4):
        textures[f'wall{i}'] = _wall_texture(rng, 700, 300, clothes, i)
    clutter = []
    for i in range(6):
        ang = rng.uniform(0, 2 * np.pi)
        # Low boxes (<= 0.6 m) at 1.6-2.6 m: in the background of the views, never in front of the rider.
        r = rng.uniform(1.6, 2.6)
        size = rng.uniform(0.25, 0.6, 3)
        colour = _jitter(rng, clothes[i % len(clothes)] if clothes and i % 2 == 0 else rng.integers(30, 220, 3), 20)
        clutter.append(box_segment(f'clutter{i}', (r * np.cos(ang), r * np.sin(ang), size[2] / 2), size, colour,
                                   float(rng.uniform(0, np.pi))))
    return Environment(kind, light, tuple(static_meshes) + tuple(clutter), textures, 3.5, 3.0)
