"""Synthetic scenes: motion + environment + rig, rendered and written as a rosbag2 with ground truth.

A bag written by :func:`synthesize` holds, for every camera ``c`` of the rig,
``/<c>/image_raw`` (sensor_msgs/Image rgb8) or ``/<c>/image_raw/compressed`` (JPEG
sensor_msgs/CompressedImage) and ``/<c>/camera_info``; the ground truth ``/ground_truth/joint_states``
(every model joint) and ``/ground_truth/tf`` (world -> every segment frame); and the model and rig
YAML on ``/mocap/model`` and ``/mocap/rig`` (latched). Frame set ``k`` has the stamp
``start_ns + k * 1e9 / rate`` on every camera (a hardware-triggered rig) unless ``jitter_ms`` adds
per-camera jitter (each image then shows the scene at its own jittered instant, as a
software-synchronised rig would) and ``drop_rate`` drops single camera frames.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, NamedTuple, Sequence

import numpy as np
import numpy.typing as npt

from .backgrounds import BackgroundLayer, Environment, make_environment
from .errors import SynthError
from .render import (
    Illumination,
    Light,
    MeshSet,
    apply_sensor,
    projected_roi,
    render_meshes,
    safe_projection,
    shadow_mask,
)
from .perturb import Perturbation, make_perturbation

if TYPE_CHECKING:
    from constrained_mocap_ros.camera import Camera, Rig
    from constrained_mocap_ros.model.types import Model

    from .motions import Motion

__all__ = [
    'SCENES',
    'CameraView',
    'SceneSpec',
    'SynthResult',
    'build_views',
    'frame_schedule',
    'synthesize',
]

#: First stamp of a synthetic bag (ns): 1 s, so that stamps stay positive under jitter.
START_NS = 1_000_000_000


@dataclass(frozen=True)
class SceneSpec:
    """What a scene name stands for.

    Attributes:
        model: model name for the model loader.
        environment: 'lab' or 'outdoor'.
        rig: the default rig name.
        illumination: the light changes over time.
        motion_blur: default number of sub-frame renders averaged per image (1 = none).
    """

    model: str
    environment: str
    rig: str
    illumination: Illumination
    motion_blur: int = 1


#: The scenes of the paper's experiments (sec. 4): the cyclist in the lab with four cameras, the
#: snowboarder outdoors with seven, strong sun and changing light.
SCENES: dict[str, SceneSpec] = {
    'cyclist': SceneSpec(
        'cyclist', 'lab', 'lab4',
        Illumination(gain_amplitudes=(0.3, 0.1), gain_periods_s=(1.0, 0.33), gain_phases=(-np.pi / 2, 0.0),
                     tint_amplitude=0.6,
                     tint_period_s=1.5, band_direction=(0.2, 1.0), band_speed_m_s=3.0, band_offset_m=-0.5,
                     band_width_m=1.6, band_depth=0.7, band_period_m=8.0),
        motion_blur=1,
    ),
    'snowboard': SceneSpec('snowboarder', 'outdoor', 'outdoor7', Illumination(), motion_blur=2),
}


class CameraView:
    """One camera's renderer: the pre-rendered background plus the per-frame athlete and shadows.

    Args:
        camera: the camera.
        environment: the static scene (rendered once here).
        meshes: the athlete's meshes (reference configuration).
        illumination: light changes over time.
        noise_sigma: sensor read noise (8-bit DN).
    """

    def __init__(
        self,
        camera: Camera,
        environment: Environment,
        meshes: MeshSet,
        illumination: Illumination,
        *,
        noise_sigma: float = 3.0,
    ) -> None:
        self.camera = camera
        self.environment = environment
        self.light: Light = environment.light
        self.meshes = meshes
        self.illumination = illumination
        self.noise_sigma = noise_sigma
        self.background: BackgroundLayer = environment.render(camera)
        self._base = self.background.ambient + self.background.emissive

    def radiance(
        self,
        posed: Sequence[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]],
        t: float,
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_]]:
        """Linear radiance of one image and the athlete's silhouette.

        Args:
            posed: ``(vertices, normals)`` in the world for each sub-frame (their average is the
                motion-blurred image); each shape (V, 3).
            t: time of the image (s), drives the light changes.

        Returns:
            ``(radiance (H, W, 3) float32, silhouette (H, W) bool)``; the silhouette is the union
            over sub-frames.
        """
        bg = self.background
        ill = self.illumination
        band = ill.band_visibility(bg.world_xy, t)
        m = max(len(posed), 1)
        vis_sum = np.zeros(bg.ground.shape, dtype=np.float32)
        sil = np.zeros(bg.ground.shape, dtype=bool)
        layers = []
        for verts, norms in posed:
            shadow = shadow_mask(self.camera, self.meshes, verts, self.light).astype(bool) & bg.ground
            vis = np.where(shadow, np.float32(0.0), band)
            vis_sum += vis
            pixels, _ = safe_projection(self.camera, verts)
            x0, y0, x1, y1 = projected_roi(pixels, self.camera.width, self.camera.height)
            if x1 > x0 and y1 > y0:
                layer = render_meshes(self.camera, self.meshes, verts, norms, self.light, roi=(x0, y0, x1, y1),
                                      inv_depth_init=bg.inv_depth[y0:y1, x0:x1])
                vis_model = ill.band_visibility(verts.mean(axis=0)[None, :2], t)[0]
                layers.append((layer, vis[y0:y1, x0:x1], vis_model))
                sil[y0:y1, x0:x1] |= layer.mask
        # Background once with the mean visibility; each sub-frame's athlete replaces its share.
        acc = self._base + bg.direct * (vis_sum * np.float32(1.0 / m))[..., None]
        for layer, vis_roi, vis_model in layers:
            mk = layer.mask
            y0, x0 = layer.y0, layer.x0
            h, w = mk.shape
            roi = acc[y0:y0 + h, x0:x0 + w]
            under = self._base[y0:y0 + h, x0:x0 + w][mk] + bg.direct[y0:y0 + h, x0:x0 + w][mk] * vis_roi[mk][:, None]
            athlete = layer.ambient[mk] + layer.direct[mk] * vis_model
            roi[mk] += (athlete - under) * np.float32(1.0 / m)
        acc *= np.float32(ill.gain(t))
        acc *= ill.tint(t)[None, None, :]
        return acc, sil

    def render(
        self,
        posed: Sequence[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]],
        t: float,
        rng: np.random.Generator,
    ) -> npt.NDArray[np.uint8]:
        """One uint8 RGB image (H, W, 3): :meth:`radiance` through the sensor model."""
        rad, _ = self.radiance(posed, t)
        return apply_sensor(rad, rng, noise_sigma=self.noise_sigma)


def build_views(
    model: Model,
    rig: Rig,
    spec: SceneSpec,
    *,
    seed: int = 0,
    noise_sigma: float = 3.0,
) -> list[CameraView]:
    """A :class:`CameraView` per rig camera for a scene (environment seeded with ``seed``)."""
    clothes = [seg.color for seg in model.segments if not seg.gear]
    env = make_environment(spec.environment, seed=seed, static_meshes=model.world_objects, clothes=clothes[:6])
    meshes = MeshSet.from_segments(model.segments)
    return [CameraView(cam, env, meshes, spec.illumination, noise_sigma=noise_sigma) for cam in rig.cameras]


class FrameEvent(NamedTuple):
    """One camera image of the schedule.

    Attributes:
        frame: frame-set index k.
        camera: camera index in the rig.
        stamp_ns: header stamp (ns).
    """

    frame: int
    camera: int
    stamp_ns: int


def frame_schedule(
    frames: int,
    n_cameras: int,
    rate_hz: float,
    *,
    seed: int = 0,
    jitter_ms: float = 0.0,
    drop_rate: float = 0.0,
    start_ns: int = START_NS,
) -> tuple[npt.NDArray[np.int64], list[FrameEvent]]:
    """Nominal frame-set stamps and the camera images actually delivered.

    Args:
        frames: number of frame sets.
        n_cameras: number of cameras.
        rate_hz: frame rate (Hz).
        seed: seeds jitter and drops.
        jitter_ms: standard deviation of per-camera stamp jitter (ms), clipped to +-0.45 frame.
        drop_rate: probability of dropping each camera image (0..1).
        start_ns: stamp of frame set 0 (ns).

    Returns:
        ``(nominal stamps (frames,), events)`` with the events in frame, camera order.
    """
    if frames < 1 or n_cameras < 1:
        msg = f'frames ({frames}) and cameras ({n_cameras}) must be positive'
        raise SynthError(msg)
    if not 0.0 <= drop_rate < 1.0:
        msg = f'drop_rate must be in [0, 1), got {drop_rate!r}'
        raise SynthError(msg)
    if jitter_ms < 0:
        msg = f'jitter_ms must be >= 0, got {jitter_ms!r}'
        raise SynthError(msg)
    period_ns = 1e9 / rate_hz
    nominal = start_ns + np.round(np.arange(frames) * period_ns).astype(np.int64)
    rng = np.random.default_rng([seed, 101])
    jitter = rng.standard_normal((frames, n_cameras)) * jitter_ms * 1e6
    jitter = np.clip(jitter, -0.45 * period_ns, 0.45 * period_ns)
    dropped = np.random.default_rng([seed, 202]).random((frames, n_cameras)) < drop_rate
    events = []
    for k in range(frames):
        for c in range(n_cameras):
            if not dropped[k, c]:
                stamp = int(nominal[k] + (round(jitter[k, c]) if jitter_ms > 0 else 0))
                events.append(FrameEvent(k, c, stamp))
    return nominal, events


@dataclass(frozen=True)
class SynthResult:
    """What :func:`synthesize` wrote.

    Attributes:
        path: the bag directory.
        frames: frame sets generated.
        images: camera images written (frames x cameras minus drops).
        seconds: wall time of the generation (s).
        frames_per_s: frame sets per second of wall time.
        max_constraint_violation_m: max ground-truth constraint distance over the sequence (m).
        bytes: total size of the bag directory (bytes).
        perturbation: what was perturbed (:meth:`.perturb.Perturbation.describe`).
    """

    path: Path
    frames: int
    images: int
    seconds: float
    frames_per_s: float
    max_constraint_violation_m: float
    bytes: int
    perturbation: dict | None = None


def _posed_subframes(motion: Motion, stamp_ns: int, blur: int, exposure_ns: int) -> list:
    """World vertices/normals at ``blur`` instants spread over the exposure centred on the stamp."""
    tree = motion.model.tree
    if blur <= 1:
        times = [stamp_ns]
    else:
        times = [int(stamp_ns + exposure_ns * (i / (blur - 1) - 0.5)) for i in range(blur)]
    return [motion.meshes.posed(tree.segment_transforms(motion.pose_at(t))) for t in times]


def synthesize(
    scene: str = 'cyclist',
    rig: str | Rig | None = None,
    frames: int = 30,
    resolution: tuple[int, int] | None = None,
    out: str | Path = 'out/synth_bag',
    *,
    seed: int = 0,
    jitter_ms: float = 0.0,
    drop_rate: float = 0.0,
    compressed: bool = False,
    storage: str = 'mcap',
    motion_blur: int | None = None,
    exposure_ms: float = 6.0,
    noise_sigma: float = 3.0,
    jpeg_quality: int = 90,
    contact_sheet: str | Path | None = None,
    sheet_frame: int | None = None,
    cadence_rpm: float = 70.0,
    progress: Callable[[int], None] | None = None,
    perturb: str | Perturbation | None = None,
    perturb_seed: int | None = None,
) -> SynthResult:
    """Render a scene in a rig and write the rosbag2 (see the module docstring for its topics).

    Args:
        scene: 'cyclist' or 'snowboard' (:data:`SCENES`).
        rig: rig name ('lab4', 'outdoor7'), a Rig, or None for the scene's default rig.
        frames: number of frame sets (at the rig rate).
        resolution: ``(width, height)`` to scale the rig to (px); None keeps the rig's size.
        out: bag directory to create (must not exist).
        seed: seeds the motion variation, the textures, the noise, jitter and drops.
        jitter_ms: per-camera stamp jitter, standard deviation (ms).
        drop_rate: probability of dropping each camera image.
        compressed: write JPEG CompressedImage instead of rgb8 Image.
        storage: 'mcap' or 'sqlite3'.
        motion_blur: sub-frame renders averaged per image (None: the scene's default; 1: none).
        exposure_ms: exposure time the sub-frames span (ms).
        noise_sigma: sensor read noise (8-bit DN).
        jpeg_quality: JPEG quality with ``compressed``.
        contact_sheet: also write the images of one frame set as a PNG contact sheet here.
        sheet_frame: which frame set goes on the sheet (default the middle one).
        cadence_rpm: the cyclist's cadence (crank revolutions per minute; cyclist scene only).
        progress: called with the number of frame sets done after each frame set.
        perturb: a perturbation (:mod:`.perturb`: ``light``, ``noise``, ``missing-camera``, combined
            with ``+``) or its name; None / ``none``: the take as is.
        perturb_seed: seeds the perturbation's details (default ``seed``).

    Returns:
        A :class:`SynthResult`.

    Raises:
        SynthError: unknown scene, bad sizes or options.
    """
    from constrained_mocap_ros.bag.messages import joint_state_to_msg, tf_message_from_transforms
    from constrained_mocap_ros.bag.topics import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC
    from constrained_mocap_ros.bag.writer import BagWriter
    from constrained_mocap_ros.camera import load_rig

    from .motions import make_motion

    if scene not in SCENES:
        msg = f'scene {scene!r} unknown, expected one of {sorted(SCENES)}'
        raise SynthError(msg)
    spec = SCENES[scene]
    the_rig = load_rig(rig or spec.rig) if rig is None or isinstance(rig, str) else rig
    if resolution is not None:
        w, h = (int(v) for v in resolution)
        if w < 8 or h < 8:
            msg = f'resolution must be at least 8x8 px, got {w}x{h}'
            raise SynthError(msg)
        the_rig = the_rig.scaled_to(w, h)
    blur = spec.motion_blur if motion_blur is None else int(motion_blur)
    if blur < 1:
        msg = f'motion_blur must be >= 1 sub-frame, got {blur}'
        raise SynthError(msg)
    rate = the_rig.cameras[0].rate_hz
    out = Path(out)
    if out.exists():
        msg = f'output {out} already exists'
        raise SynthError(msg)

    if perturb is None or isinstance(perturb, str):
        perturbation = make_perturbation(perturb or 'none', len(the_rig.cameras), frames,
                                         seed if perturb_seed is None else perturb_seed)
    else:
        perturbation = perturb
    if perturbation.noise_sigma is not None:
        noise_sigma = perturbation.noise_sigma
    t_start = time.perf_counter()
    nominal, events = frame_schedule(frames, len(the_rig.cameras), rate, seed=seed, jitter_ms=jitter_ms,
                                     drop_rate=drop_rate)
    options = {'cadence_rpm': cadence_rpm} if scene == 'cyclist' else {}
    motion = make_motion(scene, frames=frames, rate_hz=rate, seed=seed, start_ns=int(nominal[0]), **options)
    model = motion.model
    views = build_views(model, the_rig, spec, seed=seed, noise_sigma=noise_sigma)
    exposure_ns = int(exposure_ms * 1e6)
    by_frame: dict[int, list[FrameEvent]] = {}
    for ev in events:
        if perturbation.delivers(ev.camera, ev.frame):
            by_frame.setdefault(ev.frame, []).append(ev)
    world = the_rig.world_frame
    out.parent.mkdir(parents=True, exist_ok=True)
    images = 0
    sheet_k = frames // 2 if sheet_frame is None else min(max(int(sheet_frame), 0), frames - 1)
    sheet_images: list = []
    sheet_labels: list[str] = []
    with BagWriter(out, storage=storage) as bag:
        bag.write_description(int(nominal[0]), model_yaml=model.yaml_text or None, rig_yaml=the_rig.to_yaml())
        for k in range(frames):
            stamp = int(nominal[k])
            pose = motion.poses[k]
            # Ground truth first, so a reader sees it before the images of the same instant.
            bag.write(GROUND_TRUTH_JOINT_STATES_TOPIC, joint_state_to_msg(model.joint_names, pose.theta, stamp), stamp)
            frames_tf = model.tree.segment_frames(pose)
            bag.write(GROUND_TRUTH_TF_TOPIC, tf_message_from_transforms(
                {name: frames_tf[i] for i, name in enumerate(model.tree.segment_names)},
                parent=world, stamp_ns=stamp), stamp)
            for ev in by_frame.get(k, []):
                view = views[ev.camera]
                posed = _posed_subframes(motion, ev.stamp_ns, blur, exposure_ns)
                rng = np.random.default_rng([seed, 303, ev.camera, k])
                light = perturbation.light_factor(ev.camera, k)
                if light is None:
                    img = view.render(posed, (ev.stamp_ns - START_NS) * 1e-9, rng)
                else:
                    rad, _ = view.radiance(posed, (ev.stamp_ns - START_NS) * 1e-9)
                    img = apply_sensor(rad * light[None, None, :], rng, noise_sigma=view.noise_sigma)
                bag.write_camera_frame(view.camera, img, ev.stamp_ns, compressed=compressed,
                                       jpeg_quality=jpeg_quality)
                images += 1
                if contact_sheet is not None and k == sheet_k:
                    sheet_images.append(img)
                    sheet_labels.append(f'{view.camera.name}  t={(ev.stamp_ns - nominal[0]) * 1e-9:.2f}s')
            if progress is not None:
                progress(k + 1)
    seconds = time.perf_counter() - t_start
    if contact_sheet is not None and sheet_images:
        from .sheet import write_contact_sheet

        write_contact_sheet(contact_sheet, sheet_images, sheet_labels)
    size = sum(p.stat().st_size for p in out.rglob('*') if p.is_file())
    return SynthResult(out, frames, images, seconds, frames / max(seconds, 1e-9),
                       motion.max_constraint_violation(), size, perturbation.describe(the_rig.names))
