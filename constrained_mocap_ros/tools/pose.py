"""``constrained-mocap pose preview|init``: look at and make an initial pose on real footage.

The path of a user without ground truth::

    constrained-mocap pose preview BAG --frame 0 --out frame0.png          # images + pixel grid
    constrained-mocap pose init BAG --point cam01=u,v --point cam02=u,v \\
        --facing cam01 --out init.yaml --preview init.png                  # triangulate + place
    constrained-mocap pose preview BAG --initial-pose init.yaml --out check.png
    constrained-mocap track BAG --initial-pose init.yaml --out RESULT

``pose init`` triangulates one landmark (default ``floor``: the floor point right below the
pelvis, between the feet; or ``pelvis``) marked in two or more views, places the model on it
facing a heading (``--heading DEG`` counter-clockwise from the world +x axis, or ``--facing CAM``)
and writes an initial-pose file (:mod:`constrained_mocap_ros.region.initial_pose` format) that
can be edited further (joint angles in rad).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

__all__ = ['add_parser', 'parse_points', 'run']


def parse_points(items: list[str]) -> dict[str, tuple[float, float]]:
    """``CAM=U,V`` items (px) as camera -> (u, v).

    Raises:
        PoseInitError: malformed item, naming it.
    """
    from constrained_mocap_ros.pose_init import PoseInitError
    from constrained_mocap_ros.tools.ingest import parse_camera_items

    out = {}
    for name, text in parse_camera_items(items, '--point').items():
        try:
            u, v = (float(x) for x in text.split(','))
        except ValueError as err:
            msg = f'--point {name}={text}: expected CAM=U,V with two numbers (px)'
            raise PoseInitError(msg) from err
        out[name] = (u, v)
    return out


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``pose`` with its ``preview`` and ``init`` actions."""
    from constrained_mocap_ros.pose_init import LANDMARKS

    p = subparsers.add_parser(
        'pose', help='preview an initial pose over every camera of a bag, or make one from clicked points',
        description='Initial-pose tools for footage without ground truth (see "Real footage" in the README).')
    actions = p.add_subparsers(dest='pose_action', metavar='ACTION', required=True)

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument('bag', help='bag with images, /mocap/model and /mocap/rig (e.g. from ingest)')
        q.add_argument('--frame', type=int, default=0, metavar='N', help='frame set to draw (0-based, default 0)')
        q.add_argument('--model', help='model name or YAML (default: the one stored in the bag)')
        q.add_argument('--rig', help='rig name or YAML (default: the one stored in the bag)')
        q.add_argument('--point', action='append', default=[], metavar='CAM=U,V',
                       help='a pixel of one landmark in one camera (repeatable, one per camera)')
        q.add_argument('--grid', type=int, default=0, metavar='PX',
                       help='pixel grid spacing in camera pixels (default: about 8 lines per image; -1: none)')

    pv = actions.add_parser('preview', help='draw the posed model (left blue, right red) over every camera',
                            description='Draw the initial pose over every camera of frame set N, left limbs '
                            'blue and right limbs red, with a pixel grid to read landmark coordinates off; '
                            'without --initial-pose only the images and the grid.')
    common(pv)
    pv.add_argument('--initial-pose', help='initial-pose YAML to draw (see region/initial_pose.py)')
    pv.add_argument('--out', required=True, help='PNG to write')

    pi = actions.add_parser('init', help='initial-pose file from a landmark clicked in 2+ views and a heading',
                            description='Triangulate a landmark marked in two or more views (--point), place '
                            'the model on it facing --heading or --facing, write an initial-pose file.')
    common(pi)
    pi.add_argument('--landmark', choices=sorted(LANDMARKS), default='floor',
                    help='what the points mark: ' + '; '.join(f'{k}: {v}' for k, v in LANDMARKS.items()))
    head = pi.add_mutually_exclusive_group(required=True)
    head.add_argument('--heading', type=float, metavar='DEG',
                      help='direction the athlete faces, counter-clockwise from the world +x axis (deg)')
    head.add_argument('--facing', metavar='CAM', help='the athlete faces this camera')
    pi.add_argument('--joint', action='append', default=[], metavar='NAME=DEG',
                    help="a joint angle over the model's initial pose (deg, repeatable)")
    pi.add_argument('--out', required=True, help='initial-pose YAML to write')
    pi.add_argument('--preview', metavar='PNG', help='also draw the new pose over frame set N')
    return p


def _joints(items: list[str]) -> dict[str, float]:
    from constrained_mocap_ros.pose_init import PoseInitError

    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        try:
            out[name.strip()] = math.radians(float(value))
        except ValueError as err:
            msg = f'--joint {item!r}: expected NAME=DEG'
            raise PoseInitError(msg) from err
        if not sep:
            msg = f'--joint {item!r}: expected NAME=DEG'
            raise PoseInitError(msg)
    return out


def run(args: argparse.Namespace) -> int:
    """Run ``pose preview`` or ``pose init``."""
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.camera.triangulation import triangulate
    from constrained_mocap_ros.pose_init import PoseInitError, manual_initial_pose
    from constrained_mocap_ros.region import read_initial_pose, write_initial_pose
    from constrained_mocap_ros.pipeline import load_model_for_bag
    from constrained_mocap_ros.report.preview import Mark, frame_set_at, pose_preview, write_png
    from constrained_mocap_ros.tools.track import DEFAULT_SLOP_MS

    points = parse_points(args.point)
    with BagReader(args.bag) as bag:
        model = load_model_for_bag(bag, args.model)
        rig = load_rig(args.rig) if args.rig else bag.rig()
        if rig is None:
            msg = f'bag {args.bag}: no rig stored on /mocap/rig; pass --rig'
            raise PoseInitError(msg)
        cameras = {c.name: c for c in rig}
        unknown = sorted(set(points) - set(cameras))
        if unknown:
            msg = f'--point: camera(s) {unknown} not in the rig (cameras: {rig.names})'
            raise PoseInitError(msg)
        draw_to = args.out if args.pose_action == 'preview' else args.preview
        stamp, images = (frame_set_at(bag, args.frame, rig.names, slop_ns=round(DEFAULT_SLOP_MS * 1e6))
                         if draw_to else (None, {}))
    marks: dict[str, list[Mark]] = {name: [Mark(uv, name)] for name, uv in points.items()}
    grid = None if args.grid < 0 else args.grid
    pose = None
    point = None
    if len(points) >= 2 and args.pose_action == 'preview':
        point = triangulate([cameras[n] for n in points], list(points.values())).point
    title = f'{Path(args.bag).name} frame {args.frame}'
    if args.pose_action == 'init':
        made = manual_initial_pose(model, cameras, points, heading_deg=args.heading, facing=args.facing,
                                   landmark=args.landmark, joints_rad=_joints(args.joint))
        point = made.triangulated.point
        write_initial_pose(args.out, model, made.pose)
        errors = ', '.join(f'{n} {e:.1f} px' for n, e in made.reprojection_px.items())
        print(f'{args.landmark} point at {[round(float(x), 3) for x in point]} m (reprojection: {errors}); '
              f'heading {math.degrees(made.heading_rad):.1f} deg; wrote {args.out}')
        pose = made.pose
        title += f'  {args.out}'
    elif args.initial_pose:
        pose = read_initial_pose(args.initial_pose, model)
        title += f'  {args.initial_pose}'
    if point is not None:
        for name in cameras:
            uv = cameras[name].project(point.reshape(1, 3))[0]
            if all(math.isfinite(x) for x in uv):
                marks.setdefault(name, []).append(Mark((float(uv[0]), float(uv[1])), '', 'projection'))
    if draw_to:
        missing = [n for n in rig.names if n not in images]
        picture = pose_preview(images, rig, model, pose, title=title, marks=marks, grid_px=grid)
        write_png(draw_to, picture)
        note = f' (no image of {missing} in that frame set)' if missing else ''
        print(f'wrote {draw_to}: frame set {args.frame}, stamp {stamp} ns, {len(images)} cameras{note}',
              file=sys.stderr if args.pose_action == 'init' else sys.stdout)
    return 0
