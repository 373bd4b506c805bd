"""Benchmarks, one module per ``constrained-mocap bench <name>`` sub-command.

Contract of a module ``bench/<name>.py`` (found by :mod:`constrained_mocap_ros.tools.bench` by
listing this package; adding the module is all it takes):

* ``add_parser(subparsers) -> argparse.ArgumentParser``: adds ``subparsers.add_parser('<name>',
  help=...)`` with the benchmark's options (including ``--json FILE``) and returns it; a module
  without it gets a sub-command named after the module, with its docstring's first line as help,
  and must then provide ``add_arguments(parser)``.
* ``run(args) -> int``: runs the benchmark, prints a table, writes the JSON file if asked,
  returns the exit status.
* ``bench(args) -> dict``: the same run returning the JSON-serialisable result (for scripts).

Keep module-level imports light (argparse, json, pathlib): ``--help`` imports every module.
Benchmarks measure speed; tests never do.
"""
from __future__ import annotations

__all__: list[str] = []
