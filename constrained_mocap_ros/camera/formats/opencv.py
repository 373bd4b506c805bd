"""OpenCV FileStorage calibrations (YAML or XML, read and written with ``cv2.FileStorage``).

Layout (EasyMocap's ``intri.yml`` / ``extri.yml`` names, plus the image size and model)::

    names: [cam01, cam02]          # sequence of camera names
    K_cam01: 3x3 matrix            # px
    dist_cam01: 1xN matrix         # OpenCV order; N = 0, 4, 5, 8 (or 4 with model equidistant)
    width_cam01: 1088              # px
    height_cam01: 1920
    model_cam01: plumb_bob         # optional: plumb_bob | rational_polynomial | equidistant | none
    R_cam01: 3x1 Rodrigues vector  # world2camera, x_cam = R x_world + T
    Rot_cam01: 3x3 matrix          # the same rotation as a matrix (either one is enough)
    T_cam01: 3x1                   # world2camera translation (m)

A file with ``intri`` in its name is read together with the ``extri`` file next to it (EasyMocap keeps them
apart). A single-camera file from OpenCV's calibration sample (``camera_matrix``, ``distortion_coefficients``,
``image_width``, ``image_height``) is read as a one-camera rig at the world origin.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import CameraError
from ..pinhole import DISTORTION_MODELS, Camera
from ..rig import Rig
from .base import camera_name_token, pose_from_world2camera

__all__ = ['FORMAT', 'OpenCvFormat']


class _Storage:
    """Read access to one or two FileStorage files, with errors naming the file and node."""

    def __init__(self, paths: list[Path]) -> None:
        self.paths = paths
        self.nodes: list[cv2.FileStorage] = []
        for path in paths:
            if not path.is_file():
                msg = f'opencv calibration {path}: no such file'
                raise CameraError(msg)
            try:
                fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
            except cv2.error as err:
                msg = f'opencv calibration {path}: not an OpenCV FileStorage file: {err}'
                raise CameraError(msg) from err
            if not fs.isOpened():
                msg = f'opencv calibration {path}: OpenCV cannot open it as FileStorage YAML/XML'
                raise CameraError(msg)
            self.nodes.append(fs)
        self.where = ' + '.join(str(p) for p in paths)

    def node(self, key: str) -> cv2.FileNode | None:
        for fs in self.nodes:
            node = fs.getNode(key)
            if not node.empty():
                return node
        return None

    def matrix(self, key: str, shape: tuple[int, ...] | None, *, required: bool = True) -> np.ndarray | None:
        node = self.node(key)
        if node is None:
            if required:
                msg = f'opencv calibration {self.where}: missing node {key!r}'
                raise CameraError(msg)
            return None
        mat = node.mat()
        if mat is None and node.isSeq():
            mat = np.array([node.at(i).real() for i in range(node.size())])
        if mat is None:
            msg = f'opencv calibration {self.where}: node {key!r} is not a matrix'
            raise CameraError(msg)
        arr = np.asarray(mat, dtype=np.float64)
        if shape is not None:
            if arr.size != int(np.prod(shape)):
                msg = f'opencv calibration {self.where}: node {key!r} must have {int(np.prod(shape))} values, got shape {arr.shape}'
                raise CameraError(msg)
            arr = arr.reshape(shape)
        if not np.all(np.isfinite(arr)):
            msg = f'opencv calibration {self.where}: node {key!r} is not finite'
            raise CameraError(msg)
        return arr

    def integer(self, key: str) -> int:
        node = self.node(key)
        if node is None or not node.isInt():
            msg = f'opencv calibration {self.where}: missing or non-integer node {key!r} (image size, px)'
            raise CameraError(msg)
        return int(node.real())

    def string(self, key: str) -> str | None:
        node = self.node(key)
        return None if node is None else node.string()

    def names(self) -> list[str] | None:
        node = self.node('names')
        if node is None:
            return None
        if not node.isSeq():
            msg = f'opencv calibration {self.where}: node names must be a sequence of camera names'
            raise CameraError(msg)
        return [node.at(i).string() for i in range(node.size())]

    def release(self) -> None:
        for fs in self.nodes:
            fs.release()


def _model(storage: _Storage, key: str, d: np.ndarray) -> tuple[str, np.ndarray]:
    declared = storage.string(key)
    if declared:
        if declared not in DISTORTION_MODELS:
            msg = f'opencv calibration {storage.where}: node {key} = {declared!r}, expected one of {sorted(DISTORTION_MODELS)}'
            raise CameraError(msg)
        return declared, d
    if d.size == 0 or not np.any(d):
        return ('plumb_bob', np.zeros(5)) if d.size else ('none', d)
    if d.size in (4, 5):
        return 'plumb_bob', np.concatenate([d, np.zeros(5 - d.size)])
    if d.size == 8:
        return 'rational_polynomial', d
    msg = f'opencv calibration {storage.where}: {d.size} distortion coefficients; supported: 4, 5 (plumb_bob) or 8 (rational_polynomial)'
    raise CameraError(msg)


def _make(storage: _Storage, name: str, **kw: object) -> Camera:
    try:
        return Camera(name=camera_name_token(name), **kw)  # type: ignore[arg-type]
    except CameraError as err:
        msg = f'opencv calibration {storage.where}: camera {name!r}: {err}'
        raise CameraError(msg) from err


@dataclass(frozen=True)
class OpenCvFormat:
    """OpenCV FileStorage YAML/XML (layout in this module's docstring)."""

    name: str = 'opencv'
    description: str = 'OpenCV FileStorage YAML/XML (EasyMocap intri/extri names, or one camera_matrix)'
    can_write: bool = True

    def read(self, path: Path) -> Rig:
        """Read the file (and its ``extri`` partner for an ``intri`` file)."""
        paths = [Path(path)]
        if 'intri' in Path(path).name:
            partner = Path(path).with_name(Path(path).name.replace('intri', 'extri'))
            if not partner.is_file() and Path(path).is_file():
                msg = f'opencv calibration {path}: its extrinsics file {partner}: no such file'
                raise CameraError(msg)
            paths.append(partner)
        storage = _Storage(paths)
        try:
            names = storage.names()
            if names is None:
                cameras = [self._single(storage, Path(path))]
            else:
                cameras = [self._camera(storage, n) for n in names]
        finally:
            storage.release()
        if not cameras:
            msg = f'opencv calibration {storage.where}: node names is empty'
            raise CameraError(msg)
        return Rig(name=camera_name_token(Path(path).stem), cameras=tuple(cameras),
                   description=f'imported from OpenCV calibration {Path(path).name}', source=str(path))

    @staticmethod
    def _single(storage: _Storage, path: Path) -> Camera:
        k = storage.matrix('camera_matrix', (3, 3))
        d = storage.matrix('distortion_coefficients', None, required=False)
        model, d = _model(storage, 'distortion_model', np.zeros(0) if d is None else d.reshape(-1))
        return _make(storage, path.stem, width=storage.integer('image_width'), height=storage.integer('image_height'),
                     K=k, distortion_model=model, D=d)

    @staticmethod
    def _camera(storage: _Storage, name: str) -> Camera:
        k = storage.matrix(f'K_{name}', (3, 3))
        d = storage.matrix(f'dist_{name}', None, required=False)
        model, d = _model(storage, f'model_{name}', np.zeros(0) if d is None else d.reshape(-1))
        rot = storage.matrix(f'Rot_{name}', (3, 3), required=False)
        if rot is None:
            rot = cv2.Rodrigues(storage.matrix(f'R_{name}', (3,)))[0]
        t = storage.matrix(f'T_{name}', (3,))
        return _make(storage, name, width=storage.integer(f'width_{name}'), height=storage.integer(f'height_{name}'),
                     K=k, distortion_model=model, D=d, camera2world=pose_from_world2camera(rot, t))

    def write(self, rig: Rig, path: Path) -> list[Path]:
        """Write one FileStorage file (YAML for ``.yml``/``.yaml``, XML for ``.xml``)."""
        if path.suffix.lower() not in {'.yml', '.yaml', '.xml'}:
            msg = f'opencv: output {path} must end in .yml, .yaml or .xml'
            raise CameraError(msg)
        path.parent.mkdir(parents=True, exist_ok=True)
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        if not fs.isOpened():
            msg = f'opencv: cannot write {path}'
            raise CameraError(msg)
        try:
            fs.startWriteStruct('names', cv2.FileNode_SEQ)
            for cam in rig.cameras:
                fs.write('', cam.name)
            fs.endWriteStruct()
            for cam in rig.cameras:
                w2c = cam.world2camera
                fs.write(f'K_{cam.name}', np.array(cam.K))
                fs.write(f'dist_{cam.name}', np.array(cam.D).reshape(1, -1) if cam.D.size else np.zeros((1, 0)))
                fs.write(f'model_{cam.name}', cam.distortion_model)
                fs.write(f'width_{cam.name}', cam.width)
                fs.write(f'height_{cam.name}', cam.height)
                fs.write(f'R_{cam.name}', cv2.Rodrigues(w2c[:3, :3])[0])
                fs.write(f'Rot_{cam.name}', np.array(w2c[:3, :3]))
                fs.write(f'T_{cam.name}', np.array(w2c[:3, 3]).reshape(3, 1))
        finally:
            fs.release()
        return [path]


FORMAT = OpenCvFormat()
