"""Named, seeded perturbations of a synthetic take: light, noise, a missing camera.

They are what a rig meets outside the ideal take and what the keypoint fusion is measured under
(``synth --perturb NAME``, ``bench fusion --perturb NAME``). Each name stands for a fixed recipe
whose details (which camera, which frames, which gains) are drawn from ``seed``, so a take is
reproducible from ``(name, seed)`` and :meth:`Perturbation.describe` says what was done:

* ``light``: the lights change in a step at a frame drawn from the second quarter of the take:
  from there on every camera's image is multiplied by its own gain, drawn from
  :data:`LIGHT_GAIN_RANGE` (a lamp switched off, a cloud, an exposure jump), and by a colour cast
  (RGB multipliers drawn from :data:`LIGHT_TINT_RANGE`, then normalised to mean 1). It applies to
  the linear radiance before the sensor (blur, noise, gamma), on top of the scene's own slow light
  changes.
* ``noise``: the sensor's read noise is :data:`NOISE_SIGMA` 8-bit digital numbers per channel
  (Gaussian, before quantisation) instead of the scene's 3.
* ``missing-camera``: one camera, drawn from the rig, delivers no image over the middle half of
  the take (frame sets ``frames // 4`` to ``3 * frames // 4 - 1``): its topics have no messages
  there, as when a cable or a driver fails. ``missing-camera-all``: the same camera for the whole take.

Names combine (``light+noise``); ``none`` is the unperturbed take (bit-identical to a take
rendered without this module).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from .errors import SynthError

__all__ = ['LIGHT_GAIN_RANGE', 'LIGHT_TINT_RANGE', 'NOISE_SIGMA', 'PERTURBATIONS', 'Perturbation',
           'make_perturbation', 'parse_perturbation']

#: The perturbation names (``none``: nothing).
PERTURBATIONS = ('none', 'light', 'noise', 'missing-camera', 'missing-camera-all')
#: Per-camera exposure gain after the light step (drawn uniformly).
LIGHT_GAIN_RANGE = (0.35, 0.65)
#: Per-channel colour-cast multipliers after the light step (drawn uniformly, then mean 1).
LIGHT_TINT_RANGE = (0.75, 1.25)
#: Sensor read noise of ``noise`` (8-bit digital numbers, standard deviation).
NOISE_SIGMA = 12.0


@dataclass(frozen=True)
class Perturbation:
    """What is done to a take (all fields default to nothing).

    Attributes:
        name: the name it was made from (``light+noise``, ``none``).
        seed: the seed its details were drawn with.
        light_from_frame: first frame set of the light step (None: no light change).
        light_gain: per camera (rig order), the exposure gain from ``light_from_frame`` on.
        light_tint: per camera, the RGB multipliers from ``light_from_frame`` on.
        noise_sigma: sensor read noise (8-bit DN) replacing the scene's (None: the scene's).
        missing_camera: index (rig order) of the camera without images (None: none).
        missing_frames: ``(first, stop)`` frame sets without its images (``stop`` excluded).
    """

    name: str = 'none'
    seed: int = 0
    light_from_frame: int | None = None
    light_gain: tuple[float, ...] = ()
    light_tint: tuple[tuple[float, float, float], ...] = ()
    noise_sigma: float | None = None
    missing_camera: int | None = None
    missing_frames: tuple[int, int] = (0, 0)

    @property
    def active(self) -> bool:
        """Anything is perturbed."""
        return self.light_from_frame is not None or self.noise_sigma is not None or self.missing_camera is not None

    def light_factor(self, camera: int, frame: int) -> npt.NDArray[np.float32] | None:
        """RGB multipliers of camera ``camera``'s radiance in frame set ``frame``, shape (3,) (None: unchanged)."""
        if self.light_from_frame is None or frame < self.light_from_frame:
            return None
        return (np.float32(self.light_gain[camera]) * np.asarray(self.light_tint[camera], dtype=np.float32))

    def delivers(self, camera: int, frame: int) -> bool:
        """Camera ``camera`` has an image in frame set ``frame``."""
        if self.missing_camera is None or camera != self.missing_camera:
            return True
        first, stop = self.missing_frames
        return not first <= frame < stop

    def describe(self, camera_names: Sequence[str]) -> dict[str, Any]:
        """JSON-serialisable account of what is done, cameras by name."""
        out: dict[str, Any] = {'name': self.name, 'seed': self.seed}
        if self.light_from_frame is not None:
            out['light'] = {'from_frame': self.light_from_frame,
                            'gain': {n: round(g, 3) for n, g in zip(camera_names, self.light_gain)},
                            'tint_rgb': {n: [round(c, 3) for c in t] for n, t in zip(camera_names, self.light_tint)}}
        if self.noise_sigma is not None:
            out['noise_sigma'] = self.noise_sigma
        if self.missing_camera is not None:
            out['missing_camera'] = {'camera': camera_names[self.missing_camera],
                                     'frames': [self.missing_frames[0], self.missing_frames[1] - 1]}
        return out


def parse_perturbation(text: str) -> tuple[str, ...]:
    """``'light+noise'`` -> ``('light', 'noise')``; ``'none'`` -> ``()``.

    Raises:
        SynthError: an unknown name (the known ones are listed).
    """
    names = tuple(n.strip() for n in str(text).split('+') if n.strip())
    bad = [n for n in names if n not in PERTURBATIONS]
    if bad or not names:
        msg = f'perturbation {text!r}: unknown {bad or "(empty)"}, expected one of {", ".join(PERTURBATIONS)} (combine with +)'
        raise SynthError(msg)
    if 'missing-camera' in names and 'missing-camera-all' in names:
        raise SynthError(f'perturbation {text!r}: missing-camera and missing-camera-all exclude each other')
    return tuple(n for n in names if n != 'none')


def make_perturbation(text: str, n_cameras: int, frames: int, seed: int = 0) -> Perturbation:
    """The perturbation named ``text`` (see the module docstring) for a take, details drawn from ``seed``.

    Args:
        text: ``none``, a name of :data:`PERTURBATIONS`, or names joined by ``+``.
        n_cameras: cameras of the rig.
        frames: frame sets of the take.
        seed: seeds which camera, which frame and which gains.

    Raises:
        SynthError: an unknown name, or a take too short for it.
    """
    names = parse_perturbation(text)
    if n_cameras < 1 or frames < 1:
        raise SynthError(f'perturbation {text!r}: needs cameras ({n_cameras}) and frames ({frames})')
    rng = np.random.default_rng([int(seed), 1414])
    fields: dict[str, Any] = {}
    # Draw every detail in a fixed order, used or not: a name's details do not depend on the others.
    step = int(rng.integers(frames // 4, max(frames // 2, frames // 4 + 1)))
    gains = tuple(float(g) for g in rng.uniform(*LIGHT_GAIN_RANGE, n_cameras))
    tints = rng.uniform(*LIGHT_TINT_RANGE, (n_cameras, 3))
    tints = tints / tints.mean(axis=1, keepdims=True)
    camera = int(rng.integers(0, n_cameras))
    if 'light' in names:
        fields.update(light_from_frame=step, light_gain=gains,
                      light_tint=tuple(tuple(float(c) for c in t) for t in tints))
    if 'noise' in names:
        fields['noise_sigma'] = NOISE_SIGMA
    if 'missing-camera' in names or 'missing-camera-all' in names:
        if n_cameras < 2:
            raise SynthError(f'perturbation {text!r}: a rig of one camera cannot miss one')
        span = (0, frames) if 'missing-camera-all' in names else (frames // 4, 3 * frames // 4)
        fields.update(missing_camera=camera, missing_frames=span)
    return Perturbation(name='+'.join(names) or 'none', seed=int(seed), **fields)
