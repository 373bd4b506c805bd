"""``constrained-mocap model``: inspect body + gear models (``model info MODEL``, ``model list``), ``model scale``."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

__all__ = ['add_parser', 'collect_info', 'run']


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``model`` subcommand with its ``info`` and ``list`` actions."""
    parser = subparsers.add_parser(
        'model',
        help='inspect athlete + gear models: segments, joints, constraints, DOF counts',
        description='Inspect body + gear models (config/models/*.yaml or any model file).',
    )
    actions = parser.add_subparsers(dest='model_action', metavar='ACTION', required=True)
    info = actions.add_parser(
        'info',
        help="segments, joints, constraint sets and Grübler's and the numerical DOF count",
        description="Load and validate MODEL and print its segments, joints (in JointState order), "
        "constraint sets, and Grübler's and the numerical degree-of-freedom counts (which should agree).",
    )
    info.add_argument('model', metavar='MODEL', help='shipped model name (e.g. cyclist) or path to a YAML file')
    info.add_argument('--json', action='store_true', help='print one JSON object instead of text')
    info.add_argument('--seed', type=int, default=0, help='seed of the random generic poses (default 0)')
    scale = actions.add_parser('scale', help='scale MODEL to the subject of a bag (median triangulated bone lengths)')
    scale.add_argument('model', metavar='MODEL', help='model name or YAML file')
    scale.add_argument('--from', dest='bag', required=True, metavar='BAG', help='bag with the subject')
    scale.add_argument('--out', required=True, help='personalised model YAML to write')
    scale.add_argument('--keypoints', default='simulated', metavar='DIR|simulated|DETECTOR', help='keypoint source')
    scale.add_argument('--frames', type=int, default=20, help='first frame sets to measure (default 20)')
    scale.add_argument('--keypoint-rig', metavar='RIG',
                       help="rig YAML whose pixels the --keypoints files are in (default: the bag's)")
    lst = actions.add_parser('list', help='list the shipped models', description='List the shipped models.')
    lst.add_argument('--json', action='store_true', help='print a JSON list')
    return parser


def _axis(v: Any) -> list[float]:
    return [round(float(x), 6) for x in v]


def collect_info(model_name: str, *, seed: int = 0) -> dict[str, Any]:
    """Everything ``model info`` prints, as a JSON-serialisable dict.

    Keys: name, description, source, segments, joints (names, JointState order), joint_details,
    constraints, world_objects, n_vertices, dof_grubler, dof_numerical, dof_agree, grubler,
    numerical, initial_pose_constraint_distances (max per set, m). Infinite joint limits are null.
    """
    from constrained_mocap_ros.model import analyse_dof, load_model

    model = load_model(model_name)
    tree = model.tree
    dof = analyse_dof(model, seed=seed)
    pose = model.initial_pose or tree.zero_pose()
    distances = model.constraint_distances(pose)
    return {
        'name': model.name,
        'description': model.description,
        'source': model.source,
        'segments': [
            {
                'name': seg.name,
                'parent': seg.parent,
                'gear': seg.gear,
                'joints': [tree.joint_names[j] for j in tree.segment_joints[s]],
                'n_vertices': int(sum(len(p.vertices) for p in seg.parts)),
                'color': list(seg.color),
            }
            for s, seg in enumerate(model.segments)
        ],
        'joints': list(tree.joint_names),
        'joint_details': [
            {
                'name': j.name,
                'segment': tree.segment_names[j.segment],
                'axis': _axis(j.axis),
                'point': _axis(j.point),
                # JSON has no infinity: null marks an unlimited side (a continuous joint).
                'limits': [float(v) if math.isfinite(v) else None for v in (j.lower, j.upper)],
            }
            for j in tree.joints
        ],
        'constraints': [
            {
                'name': c.name,
                'type': c.kind,
                'weight': c.weight,
                'enabled': c.enabled,
                'n_pairs': len(c.pairs),
                'segments': sorted({tree.segment_names[p.segment_a] for p in c.pairs}
                                   | {tree.segment_names[p.segment_b] for p in c.pairs if p.segment_b >= 0}),
            }
            for c in model.constraints
        ],
        'world_objects': [w.name for w in model.world_objects],
        'n_vertices': int(sum(len(p.vertices) for seg in model.segments for p in seg.parts)),
        'dof_grubler': dof.dof_grubler,
        'dof_numerical': dof.dof_numerical,
        'dof_agree': dof.agree,
        'grubler': {
            'n_links': dof.n_links,
            'n_joints': len(dof.joints),
            'joints': [
                {'name': j.name, 'kind': j.kind, 'links': list(j.links), 'freedom': j.freedom, 'detail': list(j.detail)}
                for j in dof.joints
            ],
        },
        'numerical': {
            'n_unknowns': dof.n_unknowns,
            'constraint_rows': dof.constraint_rows,
            'constraint_rank': dof.constraint_rank,
            'singular_values': [float(f'{v:.6g}') for v in dof.singular_values],
        },
        'initial_pose_constraint_distances': {k: float(v.max()) for k, v in distances.items()},
    }


def _print_text(info: dict[str, Any]) -> None:
    print(f"model {info['name']}: {info['description']}")
    print(f"  file: {info['source']}")
    segs = info['segments']
    print(f"segments ({len(segs)}, {info['n_vertices']} vertices):")
    for s in segs:
        parent = s['parent'] or '(root, free 6-DOF)'
        gear = '  [gear]' if s['gear'] else ''
        joints = ', '.join(s['joints']) or '-'
        print(f"  {s['name']:<12} <- {parent:<18} joints: {joints}{gear}")
    print(f"joints ({len(info['joints'])}, JointState order):")
    for j in info['joint_details']:
        lo, hi = j['limits']
        limits = 'continuous' if lo is None and hi is None else f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
        print(f"  {j['name']:<18} {j['segment']:<11} axis {j['axis']}  point {j['point']}  limits {limits}")
    print(f"constraint sets ({len(info['constraints'])}):")
    for c in info['constraints']:
        state = 'enabled' if c['enabled'] else 'disabled'
        d = info['initial_pose_constraint_distances'][c['name']]
        print(f"  {c['name']:<20} {c['type']:<12} {c['n_pairs']} point(s), weight {c['weight']:g}, {state}; "
              f"segments {', '.join(c['segments'])}; max distance at the initial pose {d * 1000:.1f} mm")
    if info['world_objects']:
        print(f"world objects: {', '.join(info['world_objects'])}")
    g, n = info['grubler'], info['numerical']
    freedoms = ' + '.join(str(j['freedom']) for j in g['joints'])
    print(f"Grübler: N = {g['n_links']} links, g = {g['n_joints']} joints; "
          f"F = 6 (N - g) + sum f = 6 ({g['n_links']} - {g['n_joints']}) + ({freedoms}) = {info['dof_grubler']}")
    contacts = [f"{j['name']} f={j['freedom']}" for j in g['joints'] if j['kind'] == 'constraint']
    print(f"  constraint joints: {', '.join(contacts) or 'none'}")
    print(f"numerical: 6 + n = {n['n_unknowns']} unknowns - rank {n['constraint_rank']} of {n['constraint_rows']} "
          f"constraint rows = {info['dof_numerical']}")
    verdict = 'agree' if info['dof_agree'] else 'DISAGREE (over- or under-constrained model)'
    print(f"DOF: Grübler {info['dof_grubler']}, numerical {info['dof_numerical']}: {verdict}")


def run(args: argparse.Namespace) -> int:
    """Run ``model info`` or ``model list``; returns 0."""
    if args.model_action == 'list':
        from constrained_mocap_ros.model import shipped_models

        names = list(shipped_models())
        print(json.dumps(names) if args.json else '\n'.join(names))
        return 0
    if args.model_action == 'scale':
        from constrained_mocap_ros.camera import load_rig
        from constrained_mocap_ros.keypoints.scaling import write_scaled_model

        print(json.dumps(write_scaled_model(
            args.model, args.bag, args.out, keypoints=args.keypoints, frames=args.frames,
            keypoint_rig=load_rig(args.keypoint_rig) if getattr(args, 'keypoint_rig', None) else None), indent=2))
        return 0
    info = collect_info(args.model, seed=args.seed)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        _print_text(info)
    return 0
