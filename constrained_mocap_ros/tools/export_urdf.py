"""``constrained-mocap export-urdf MODEL -o FILE``: the model as URDF for RViz / robot_state_publisher."""

from __future__ import annotations

import argparse

__all__ = ['add_parser', 'run']


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``export-urdf`` subcommand."""
    parser = subparsers.add_parser(
        'export-urdf',
        help='write a model as URDF (joint names = JointState names)',
        description='Write MODEL as a URDF: a link per segment, a revolute joint per model joint '
        '(named like the JointState entries), the root segment as base link. By default one binary '
        'STL per link is written to <FILE stem>_meshes/ beside FILE.',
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

    model = load_model(args.model)
    path = write_urdf(model, args.output, meshes=not args.no_meshes, mesh_uri_prefix=args.mesh_uri_prefix)
    print(f'wrote {path} ({len(model.segments)} links, {model.tree.n_joints} joints)')
    return 0
