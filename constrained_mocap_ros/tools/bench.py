"""``constrained-mocap bench <name>``: run one benchmark of :mod:`constrained_mocap_ros.bench`.

Every module ``constrained_mocap_ros/bench/<name>.py`` becomes ``bench <name>`` (contract in
:mod:`constrained_mocap_ros.bench`), so a new benchmark needs no change here.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil

__all__ = ['add_parser', 'benchmark_names', 'run']


def benchmark_names() -> list[str]:
    """Names of the benchmark modules in :mod:`constrained_mocap_ros.bench`, sorted."""
    package = importlib.import_module('constrained_mocap_ros.bench')
    return sorted(m.name for m in pkgutil.iter_modules(package.__path__) if not m.name.startswith('_'))


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``bench`` subcommand with one sub-subcommand per benchmark module."""
    parser = subparsers.add_parser(
        'bench',
        help='speed benchmarks (prints a table, writes JSON with --json)',
        description='Speed benchmarks: ' + ', '.join(benchmark_names()) + '. Each prints a table and '
        'writes its numbers as JSON with --json FILE.',
    )
    inner = parser.add_subparsers(dest='benchmark', metavar='BENCHMARK')
    for name in benchmark_names():
        module = importlib.import_module(f'constrained_mocap_ros.bench.{name}')
        if hasattr(module, 'add_parser'):
            before = set(inner.choices)
            module.add_parser(inner)
            added = set(inner.choices) - before
        else:
            doc = (module.__doc__ or '').strip().splitlines()
            sub = inner.add_parser(name, help=doc[0] if doc else name)
            module.add_arguments(sub)
            added = {name}
        for verb in added:
            inner.choices[verb].set_defaults(_bench_run=module.run)
    parser.set_defaults(_bench_parser=parser)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark; without one, print the list and return 2."""
    bench_run = getattr(args, '_bench_run', None)
    if bench_run is None:
        args._bench_parser.print_help()
        return 2
    return int(bench_run(args))
