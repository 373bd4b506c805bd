"""Fitting a calibration to the size of the images a camera really delivers.

The rule (stated once; ``calib import`` and :func:`~constrained_mocap_ros.camera.formats.import_calibration`
apply it, the README repeats it):

* same size: the calibration is used as it is;
* same aspect ratio (the sizes agree to within :data:`ASPECT_TOL_PX` px after scaling): the images are a
  uniform resize of the calibrated ones, K is scaled (:meth:`Camera.resized`);
* width and height swapped (possibly scaled): the video is rotated by 90 degrees against the calibration;
  refused, since the direction of rotation cannot be told from the sizes;
* any other difference (letterbox, crop, padding, anisotropic scale): refused, unless a rule for that camera
  says what happened (:data:`SIZE_RULES`):

  - ``stretch``: the image was resized to the new size in each axis independently (``fx' = fx w/W``,
    ``fy' = fy h/H``);
  - ``crop``: the image was cropped symmetrically about its centre, K keeps its focal lengths and the
    principal point moves by half the difference (``cx' = cx - (W - w) / 2``; the difference must be even);
  - ``crop:X,Y``: the video's top-left pixel is pixel ``(X, Y)`` of the calibrated image
    (``cx' = cx - X``, ``cy' = cy - Y``), e.g. ``crop:0,0`` for columns cut off on the right.

  Both use :meth:`Camera.cropped`, so the crop must lie inside the calibrated image (a padded, larger
  video is refused).
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

from ..errors import CameraError
from ..pinhole import Camera
from ..rig import Rig

__all__ = ['ASPECT_TOL_PX', 'SIZE_RULES', 'SizeFit', 'fit_camera_to_size', 'fit_rig_to_sizes', 'parse_size']

#: Two sizes have the same aspect ratio when scaling one onto the other misses by at most this (px);
#: covers rounding of odd sizes (e.g. 1088 x 1920 at 1/3 -> 363 x 640).
ASPECT_TOL_PX = 1.0

#: Rules a user can give for a size difference that is not a uniform scale.
SIZE_RULES = ('stretch', 'crop', 'crop:X,Y')


class SizeFit(NamedTuple):
    """A camera fitted to an image size, and what was done (one line for the user)."""

    camera: Camera
    action: str


def parse_size(text: str, where: str) -> tuple[int, int]:
    """``'1080x1920'`` -> ``(1080, 1920)``.

    Raises:
        CameraError: not two positive integers ``WxH`` (names ``where``).
    """
    parts = str(text).lower().split('x')
    try:
        width, height = (int(p) for p in parts)
    except ValueError as err:
        msg = f'{where}: image size must be WIDTHxHEIGHT in px (e.g. 1080x1920), got {text!r}'
        raise CameraError(msg) from err
    if width <= 0 or height <= 0:
        msg = f'{where}: image size must be positive, got {text!r}'
        raise CameraError(msg)
    return width, height


def fit_camera_to_size(camera: Camera, width: int, height: int, rule: str | None = None) -> SizeFit:
    """The camera delivering ``width`` x ``height`` images, by the rule in this module's docstring.

    Args:
        camera: the calibrated camera.
        width: real image width (px).
        height: real image height (px).
        rule: ``None`` (only exact or uniformly scaled sizes are accepted), ``'stretch'``, ``'crop'``
            or ``'crop:X,Y'``.

    Returns:
        The fitted camera and a description of what was done.

    Raises:
        CameraError: the sizes differ in a way the rule does not cover (the message names the camera,
            both sizes and the options).
    """
    cal_w, cal_h = camera.width, camera.height
    sizes = f'camera {camera.name!r}: images are {width}x{height} but the calibration is {cal_w}x{cal_h}'
    if (width, height) == (cal_w, cal_h) and rule is None:
        return SizeFit(camera, f'{camera.name}: {width}x{height}, as calibrated')
    if rule is None:
        scale = width / cal_w
        if abs(cal_h * scale - height) <= ASPECT_TOL_PX:
            return SizeFit(
                camera.resized(width, height),
                f'{camera.name}: {cal_w}x{cal_h} -> {width}x{height}, uniform scale {scale:.6g} (K scaled)',
            )
        scale_t = width / cal_h
        if abs(cal_w * scale_t - height) <= ASPECT_TOL_PX:
            msg = (
                f'{sizes}: width and height are swapped, the video is rotated by 90 degrees against the '
                'calibration; rotate the frames back before use or calibrate the rotated camera'
            )
            raise CameraError(msg)
        msg = (
            f'{sizes}, which is not a uniform scale (x {width / cal_w:.6g}, y {height / cal_h:.6g}); '
            f'say what happened with a size rule (calib import --size-rule {camera.name}=RULE): "stretch" (resized per axis), '
            '"crop" (cropped/padded about the centre) or "crop:X,Y" (video pixel 0,0 is calibrated pixel X,Y)'
        )
        raise CameraError(msg)
    if rule == 'stretch':
        return SizeFit(
            camera.resized(width, height),
            f'{camera.name}: {cal_w}x{cal_h} -> {width}x{height}, stretched (x {width / cal_w:.6g}, '
            f'y {height / cal_h:.6g})',
        )
    if rule == 'crop':
        if (cal_w - width) % 2 or (cal_h - height) % 2:
            msg = (f'{sizes}: a centred crop needs an even difference in each axis; give the offset with '
                   'crop:X,Y, or stretch if the image was resized')
            raise CameraError(msg)
        dx, dy = (cal_w - width) // 2, (cal_h - height) // 2
    elif rule.startswith('crop:'):
        try:
            dx, dy = (int(v) for v in rule[len('crop:'):].split(','))
        except ValueError as err:
            msg = f'camera {camera.name!r}: size rule {rule!r}: expected crop:X,Y with two whole numbers (px)'
            raise CameraError(msg) from err
    else:
        msg = f'camera {camera.name!r}: unknown size rule {rule!r}; expected one of {list(SIZE_RULES)}'
        raise CameraError(msg)
    try:
        cropped = camera.cropped(dx, dy, width, height)
    except CameraError as err:
        msg = f'{sizes}: size rule {rule!r}: {err}'
        raise CameraError(msg) from err
    return SizeFit(
        cropped,
        f'{camera.name}: {cal_w}x{cal_h} -> {width}x{height}, cropped at offset ({dx:g}, {dy:g}) px '
        '(principal point moved, focal lengths kept)',
    )


def fit_rig_to_sizes(
    rig: Rig,
    image_sizes: Mapping[str, tuple[int, int]],
    rules: Mapping[str, str] | None = None,
) -> tuple[Rig, list[str]]:
    """Fit every camera named in ``image_sizes`` (see :func:`fit_camera_to_size`).

    Args:
        rig: the calibrated rig.
        image_sizes: camera name -> real ``(width, height)`` (px); cameras not named keep their size.
        rules: camera name -> size rule for sizes that are not a uniform scale.

    Returns:
        The fitted rig and one line per fitted camera.

    Raises:
        CameraError: an unknown camera name, or a size the rule does not cover.
    """
    rules = dict(rules or {})
    unknown = sorted((set(image_sizes) | set(rules)) - set(rig.names))
    if unknown:
        msg = f'rig {rig.name!r} ({rig.source or "in code"}): image size or size rule for unknown camera(s) {unknown}; cameras: {rig.names}'
        raise CameraError(msg)
    cameras, actions = [], []
    for cam in rig.cameras:
        if cam.name in image_sizes:
            width, height = image_sizes[cam.name]
            fit = fit_camera_to_size(cam, int(width), int(height), rules.get(cam.name))
            cameras.append(fit.camera)
            actions.append(fit.action)
        elif cam.name in rules:
            msg = f'camera {cam.name!r}: size rule {rules[cam.name]!r} given without an image size'
            raise CameraError(msg)
        else:
            cameras.append(cam)
    return Rig(name=rig.name, cameras=tuple(cameras), world_frame=rig.world_frame,
               description=rig.description, source=rig.source), actions
