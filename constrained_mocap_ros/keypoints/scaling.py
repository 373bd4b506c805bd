"""Subject scaling: segment lengths from triangulated bone lengths, written as a personalised model.

Over the first frame sets, the person's keypoints are triangulated (:func:`~.autoinit.triangulate_person`)
and the length of every bone below measured per frame; the bone's segment is stretched so that the
bone between the model's mapped points gets the median length over the frames; left and right are
averaged (one factor per pair, the body stays symmetric).

==============  =================================  =====================================
bone            keypoints                          segment stretched
==============  =================================  =====================================
thigh           hip - knee                         the knee keypoint's parent segment
shank           knee - ankle                       the ankle keypoint's parent segment
upper arm       shoulder - elbow                   the elbow keypoint's parent segment
forearm         elbow - wrist                      the wrist keypoint's parent segment
hip width       right hip - left hip               the left hip keypoint's parent segment
shoulder width  right shoulder - left shoulder     the left shoulder keypoint's parent segment
==============  =================================  =====================================

Every one of these is a rigid distance of the model (no joint between its ends), so its median
over any poses is the subject's. The trunk's height (hips to shoulders) is not: the lumbar joint
lies between its ends, and it is left as it is.

A factor ``r`` stretches its segment along the bone's direction ``b`` (reference configuration)
about the segment's origin ``o``: a point ``X`` of the segment moves by ``(r - 1) ((X - o) . b) b``
and every segment below it moves with the point it hangs from. Thickness (radii) is kept. Joint
points, shapes, constraint points on segments and segment origins move; world points, joint
angles and the keypoint offsets do not.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt
import yaml

from constrained_mocap_ros.model.types import Model

from .errors import KeypointError
from .mapping import KeypointMap

__all__ = [
    'BONES',
    'BoneScale',
    'bone_lengths',
    'scale_factors',
    'scaled_model_document',
    'subject_scale_from_bag',
    'write_scaled_model',
]

FloatArray = npt.NDArray[np.float64]

#: Bone name -> (proximal keypoint, distal keypoint); a bone between two left keypoints also has its
#: mirror on the right, a width (right to left) is one bone.
BONES: dict[str, tuple[str, str]] = {
    'thigh': ('left_hip', 'left_knee'),
    'shank': ('left_knee', 'left_ankle'),
    'upper_arm': ('left_shoulder', 'left_elbow'),
    'forearm': ('left_elbow', 'left_wrist'),
    'hip_width': ('right_hip', 'left_hip'),
    'shoulder_width': ('right_shoulder', 'left_shoulder'),
}


@dataclass(frozen=True)
class BoneScale:
    """The scale of one bone.

    Attributes:
        bone: bone name (:data:`BONES`).
        segments: the stretched segments (left and right, or one).
        model_m: the bone's length in the model (m).
        measured_m: median triangulated length per side (m), NaN where never measured.
        factor: the stretch of its segment(s) that gives the bone its measured length (mean over
            the measured sides; 1 when none).
        frames: frames with a measurement per side.
    """

    bone: str
    segments: tuple[str, ...]
    model_m: float
    measured_m: tuple[float, ...]
    factor: float
    frames: tuple[int, ...]


def _sides(bone: str) -> list[tuple[str, str]]:
    a, b = BONES[bone]
    if not a.startswith('left_'):
        return [(a, b)]
    return [(a, b), (a.replace('left', 'right'), b.replace('left', 'right'))]


def bone_lengths(names: Sequence[str], points: FloatArray) -> dict[tuple[str, str], float]:
    """Lengths (m) of every bone side whose keypoints are all finite in ``points`` (K, 3)."""
    by_name = {n: points[i] for i, n in enumerate(names) if np.isfinite(points[i]).all()}
    out = {}
    for bone in BONES:
        for a, b in _sides(bone):
            pa, pb = by_name.get(a), by_name.get(b)
            if pa is not None and pb is not None:
                out[(a, b)] = float(np.linalg.norm(pb - pa))
    return out


def scale_factors(model: Model, keypoint_map: KeypointMap, frames: Sequence[FloatArray], *,
                  limits: tuple[float, float] = (0.7, 1.4)) -> list[BoneScale]:
    """The scale of every bone from triangulated keypoints (K, 3) per frame, in the map's set order.

    Raises:
        KeypointError: a factor outside ``limits`` (a different person, or wrong keypoints).
    """
    names = keypoint_map.keypoint_set.names
    ref = np.full((len(names), 3), np.nan)
    ref[keypoint_map.indices] = keypoint_map.world_points(model, model.tree.zero_pose())
    model_len = bone_lengths(names, ref)
    measured: dict[tuple[str, str], list[float]] = {}
    for pts in frames:
        for side, length in bone_lengths(names, pts).items():
            measured.setdefault(side, []).append(length)
    seg_of = dict(zip(keypoint_map.names, keypoint_map.segments))
    by_name = {n: ref[i] for i, n in enumerate(names) if np.isfinite(ref[i]).all()}
    out = []
    for bone in BONES:
        sides = [s for s in _sides(bone) if s in model_len]
        if not sides:
            continue
        segments, meds, counts, factors = [], [], [], []
        for a, b in sides:
            stretched = model.tree.parents[int(seg_of[b])]
            segments.append(model.tree.segment_names[stretched])
            values = measured.get((a, b), [])
            meds.append(float(np.median(values)) if values else float('nan'))
            counts.append(len(values))
            if values:
                # How much the bone grows per unit of (r - 1) of its segment's stretch (the whole
                # bone for a limb, both ends moving for a width).
                axis = (by_name[b] - by_name[a]) / model_len[(a, b)]
                move = _displacement_fn(model, {stretched: (2.0, axis)})
                grown = move(int(seg_of[b]), by_name[b]) - move(int(seg_of[a]), by_name[a])
                reach = float(np.linalg.norm(grown)) - model_len[(a, b)]
                factors.append(1.0 + (meds[-1] - model_len[(a, b)]) / reach)
        factor = float(np.mean(factors)) if factors else 1.0
        if not limits[0] <= factor <= limits[1]:
            msg = (f'subject scaling: bone {bone}: factor {factor:.3f} (measured {meds} m, model '
                   f'{model_len[sides[0]]:.3f} m) is outside {limits}')
            raise KeypointError(msg)
        out.append(BoneScale(bone, tuple(dict.fromkeys(segments)), model_len[sides[0]], tuple(meds), factor, tuple(counts)))
    return out


def _displacement_fn(model: Model, stretch: Mapping[int, tuple[float, FloatArray]]):
    """``f(segment index, X (3,)) -> X'``: the stretch of the module docstring.

    Args:
        model: the model.
        stretch: segment index -> (factor, unit bone direction in the reference configuration).
    """
    tree = model.tree
    origins = tree.origins

    def chain(q: int) -> list[int]:
        path = [q]
        while tree.parents[path[-1]] >= 0:
            path.append(tree.parents[path[-1]])
        return path[::-1]  # root first

    def moved(q: int, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        path = chain(q)
        out = x.copy()
        for i, s in enumerate(path):
            if s not in stretch:
                continue
            r, b = stretch[s]
            # The point of segment s the rest hangs from: X itself on s, else the next segment's origin.
            attach = x if s == q else origins[path[i + 1]]
            out += (r - 1.0) * float(np.dot(attach - origins[s], b)) * b
        return out

    return moved


def _stretches(model: Model, keypoint_map: KeypointMap, scales: Sequence[BoneScale]) -> dict[int, tuple[float, FloatArray]]:
    """Segment index -> (factor, unit bone direction) of the scales."""
    tree = model.tree
    ref = dict(zip(keypoint_map.names, keypoint_map.world_points(model, tree.zero_pose())))
    out = {}
    for sc in scales:
        for seg_name, (a, b) in zip(sc.segments, _sides(sc.bone)):
            d = ref[b] - ref[a]
            out[tree.segment_index(seg_name)] = (sc.factor, d / np.linalg.norm(d))
    return out


def scaled_model_document(model: Model, keypoint_map: KeypointMap, scales: Sequence[BoneScale], *,
                          name: str) -> dict[str, Any]:
    """The model's resolved document (:attr:`Model.yaml_text`, its keypoints included) with the bones stretched."""
    doc = yaml.safe_load(model.yaml_text)
    tree = model.tree
    move = _displacement_fn(model, _stretches(model, keypoint_map, scales))

    def fix(seg_name: str, value: Any) -> list[float]:
        return [round(float(v), 7) for v in move(tree.segment_index(seg_name), np.asarray(value, dtype=np.float64))]

    for seg in doc['segments']:
        s = seg['name']
        if seg.get('origin') is not None:
            seg['origin'] = fix(s, seg['origin'])
        for shape in seg.get('shapes', []):
            for key in ('p0', 'p1', 'center'):
                if key in shape:
                    shape[key] = fix(s, shape[key])
            if shape.get('type') == 'mesh':
                # A mesh moves rigidly with its first vertex (its thickness is kept).
                first = np.asarray(shape['vertices'][0], dtype=np.float64) if 'vertices' in shape else np.zeros(3)
                shift = np.asarray(fix(s, first)) - first
                shape['vertices'] = [[round(float(c), 7) for c in np.asarray(v) + shift] for v in shape['vertices']]
    for joint in doc['joints']:
        joint['point'] = fix(joint['segment'], joint['point'])
    for cset in doc.get('constraints', []):
        for pair in cset.get('pairs', []):
            pair['point_a'] = fix(pair['segment_a'], pair['point_a'])
            pair['point_b'] = fix(pair['segment_b'], pair['point_b'])
        for point in cset.get('points', []):
            point['point'] = fix(point['segment'], point['point'])
    doc['name'] = name
    factors = ', '.join(f'{sc.bone} {sc.factor:.3f}' for sc in scales)
    doc['description'] = f'{model.name} scaled to a subject ({factors}). {doc.get("description", "")}'.strip()
    return doc


def subject_scale_from_bag(bag_path: str, model: Model, rig: Any, keypoints: str, *, frames: int = 20,
                           keypoint_map_path: str | None = None, simulated: object = None,
                           slop_ns: int = 0) -> tuple[list[BoneScale], KeypointMap]:
    """Bone scales from the first ``frames`` frame sets of a bag (keypoint source as for ``--init auto``)."""
    from constrained_mocap_ros.bag import BagReader

    from .autoinit import open_keypoint_source, triangulate_person

    cameras = list(rig)
    source, kmap = open_keypoint_source(keypoints, model, cameras, bag_path=bag_path,
                                        keypoint_map_path=keypoint_map_path, simulated=simulated)
    perm = kmap.keypoint_set.swap_permutation()
    points = []
    with BagReader(bag_path) as bag:
        for k, fs in enumerate(bag.iter_frame_sets(rig.names, complete_only=False, slop_ns=slop_ns)):
            if k >= frames:
                break
            people = {c.name: source.people(c.name, k, fs.stamp_ns, fs.messages.get(c.name))
                      for c in cameras}
            points.append(triangulate_person(cameras, people, perm)[1].points)
    if not points:
        raise KeypointError(f'{bag_path}: no frame sets')
    return scale_factors(model, kmap, points), kmap


def write_scaled_model(model_name: str, bag_path: str, out: str, *, keypoints: str = 'simulated', frames: int = 20,
                       name: str | None = None, keypoint_map_path: str | None = None,
                       keypoint_rig: Any = None) -> dict[str, Any]:
    """``model scale``: scale ``model_name`` to the person in a bag and write the model file ``out``.

    ``keypoint_rig``: the rig whose pixels the keypoints are in (default the bag's;
    :func:`~.source.keypoint_cameras`).

    Returns:
        A JSON-serialisable summary: the factors, measured and model lengths per bone, the file.
    """
    from pathlib import Path

    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.model import load_model

    model = load_model(model_name)
    with BagReader(bag_path) as bag:
        rig = bag.rig()
    if rig is None:
        raise KeypointError(f'bag {bag_path}: no rig stored on /mocap/rig')
    if keypoint_rig is not None:
        from constrained_mocap_ros.camera import Rig

        from .source import keypoint_cameras

        rig = Rig(rig.name, tuple(keypoint_cameras(list(rig), keypoint_rig)), rig.world_frame)
    scales, kmap = subject_scale_from_bag(bag_path, model, rig, keypoints, frames=frames,
                                          keypoint_map_path=keypoint_map_path)
    doc = scaled_model_document(model, kmap, scales, name=name or Path(out).stem)
    header = (f'# {doc["name"]}: {model.name} scaled to the subject of {bag_path} '
              f'({keypoints} keypoints, {frames} frame sets; constrained-mocap model scale)\n')
    Path(out).write_text(header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100), encoding='utf-8')
    load_model(out)  # the file must load as it is
    return {'model': model.name, 'out': str(out), 'keypoints': keypoints, 'frames': frames, 'bones': [
        {'bone': s.bone, 'segments': list(s.segments), 'model_mm': round(s.model_m * 1e3, 1),
         'measured_mm': [round(m * 1e3, 1) for m in s.measured_m], 'frames': list(s.frames), 'factor': round(s.factor, 4)}
        for s in scales]}
