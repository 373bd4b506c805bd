"""``constrained-mocap export-urdf MODEL -o FILE``: the model as URDF for RViz / robot_state_publisher."""

from __future__ import annotations

import argparse

__all__ = ['add_parser', 'run', 'summary']


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``export-urdf`` subcommand."""
    parser = subparsers.add_parser(
        'export-urdf',
        help='write a model as URDF (joint names = JointState names)',
        description='Write MODEL as a URDF: a link per segment, a revolute (or continuous) joint per '
        'model joint (named like the JointState entries), the root segment as base link; a segment '
        'moved by several joints gets geometry-less helper links <segment>__<joint> between them, and '
        'a segment moved by none a fixed joint. By default one binary STL per segment is written to '
        '<FILE stem>_meshes/ beside FILE.',
    )
    parser.add_argument('model', metavar='MODEL', help='shipped model name (e.g. cyclist) or path to a YAML file')
    parser.add_argument('-o', '--output', required=True, metavar='FILE', help='URDF file to write')
    parser.add_argument('--no-meshes', action='store_true',
                        help='no mesh files: URDF primitive visuals (ellipsoids become spheres)')
    parser.add_argument('--mesh-uri-prefix', metavar='PREFIX', default=None,
                        help='prefix of mesh references, e.g. package://pkg/urdf/cyclist_meshes/ '
                        '(default: file:// URI of the mesh directory)')
    return parser


def run(args: argparse.Namespace) -> int:
    """Write the URDF; returns 0."""
    from constrained_mocap_ros.model import load_model, write_urdf

    import xml.etree.ElementTree as ET

    model = load_model(args.model)
    path = write_urdf(model, args.output, meshes=not args.no_meshes, mesh_uri_prefix=args.mesh_uri_prefix)
    print(f'wrote {path}: {summary(ET.parse(path).getroot(), len(model.segments), model.tree.n_joints)}')
    return 0


def summary(robot, n_segments: int, n_joints: int) -> str:
    """What the URDF ``robot`` element holds, counted from its elements, e.g. for the cyclist
    ``17 segment links + 17 helper links, 31 moving joints (the JointState names) + 2 fixed``."""
    links = len(robot.findall('link'))
    joints = robot.findall('joint')
    moving = sum(j.get('type') != 'fixed' for j in joints)
    text = f'{n_segments} segment links'
    if links != n_segments:
        text += f' + {links - n_segments} helper links'
    text += f', {moving} moving joints (the JointState names)'
    if moving != n_joints:
        text += f' [model: {n_joints}]'
    if len(joints) != moving:
        text += f' + {len(joints) - moving} fixed'
    return text
