"""``constrained-mocap export RESULT_BAG --format trc|mot|c3d|bvh|csv --out FILE``.

Joint-centre trajectories (TRC, C3D), joint angles (MOT, CSV) and the animated skeleton (BVH) of a
result bag, for OpenSim, Visual3D, spreadsheets and Blender. See :mod:`constrained_mocap_ros.export`.
"""
from __future__ import annotations

import argparse

__all__ = ['add_parser', 'run']

FORMATS = ('trc', 'mot', 'c3d', 'bvh', 'csv')


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``export`` subcommand."""
    p = subparsers.add_parser(
        'export',
        help='write a result bag as TRC, MOT, C3D, BVH or CSV (OpenSim, Visual3D, Blender, spreadsheets)',
        description='Write the tracked take of RESULT_BAG (track or run --record) as: trc (joint centres '
        'and constraint points, OpenSim/Pose2Sim layout; default Y up, mm), mot (OpenSim joint angles in '
        'degrees, pelvis in m), c3d (labelled points; default Z up, mm), bvh (skeleton for Blender; Y up, m) '
        'or csv (joint angles in degrees and segment poses in m, Z up). Lost frames are gaps: empty TRC/CSV '
        'cells, NaN in MOT, invalid C3D points (residual -1); BVH has no gap mark and needs --gaps hold.',
    )
    p.add_argument('result', metavar='RESULT_BAG', help='result bag with /joint_states, /tf (and /mocap/diagnostics)')
    p.add_argument('--format', required=True, choices=FORMATS, help='file format')
    p.add_argument('--out', required=True, metavar='FILE', help='file to write')
    p.add_argument('--model', help='model name or YAML (default: the one stored in the bag)')
    p.add_argument('--up', choices=('y', 'z'), default=None,
                   help='up axis of positions: z = the tracker world (REP 103), y = OpenSim/BVH (x forward, '
                   'y up, z right); default per format (trc y, c3d z, mot y, bvh y, csv z)')
    p.add_argument('--units', choices=('m', 'mm'), default=None, help='position units (default trc/c3d mm, others m)')
    p.add_argument('--gaps', choices=('mark', 'hold'), default='mark',
                   help="lost frames: 'mark' them as the format expects (default), 'hold' the last tracked pose")
    return p


def run(args: argparse.Namespace) -> int:
    """Export; prints what was written. Returns 0."""
    import time

    from constrained_mocap_ros.export import ExportOptions, export_motion, read_motion
    from constrained_mocap_ros.model.loader import load_model

    t0 = time.perf_counter()
    model = load_model(args.model) if args.model else None
    motion = read_motion(args.result, model)
    summary = export_motion(motion, args.format, args.out, ExportOptions(up=args.up, units=args.units, gaps=args.gaps))
    print(f'wrote {args.out} ({args.format}): {summary}; {time.perf_counter() - t0:.2f} s')
    return 0
