"""Bounded reading and parsing of YAML input: the one loader every file and bag document goes through.

Model, rig, calibration, initial-pose and parameter files, and the model/rig documents stored in
bags, come from users and from recordings of other machines. Two things make PyYAML's
``safe_load`` unsafe for them: a document may be huge (a 50 MB model ran for minutes), and a small
document may expand to a huge one through aliases ("billion laughs": 1 KB of ``&a``/``*a`` expands to
10^9 nodes; PyYAML builds the shared structure quickly, but every consumer that walks or dumps it
then runs out of memory). This module refuses both before anything walks the data:

* :func:`read_text_file` reads only regular files (``/dev/zero``, FIFOs and directories are refused
  without reading) of at most :attr:`YamlLimits.max_bytes`;
* :func:`parse_yaml` refuses texts over :attr:`YamlLimits.max_bytes` and documents whose alias
  expansion exceeds :attr:`YamlLimits.max_nodes` (counted on the parser's events, so the cost is one
  linear pass over the text, only for texts that define anchors);
* error messages give the line and column and PyYAML's problem, never the text itself (so a file
  that is not YAML, e.g. ``/etc/passwd`` named by mistake or by an attacker, is not quoted).

The functions take the caller's error class (a :class:`~constrained_mocap_ros.errors.MocapError`
subclass), so a model file error stays a ``ModelError`` and a rig error a ``CameraError``.
"""
from __future__ import annotations

import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from constrained_mocap_ros.errors import MocapError

__all__ = [
    'DEFAULT_LIMITS',
    'YAML_LOADER',
    'YamlLimits',
    'load_yaml_file',
    'parse_yaml',
    'read_file_bytes',
    'read_text_file',
]

# libyaml's parser when PyYAML has it (several times faster; model files are parsed often).
YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


@dataclass(frozen=True)
class YamlLimits:
    """Bounds on one YAML input.

    Attributes:
        max_bytes: largest file or text accepted (bytes). The shipped files are < 10 kB; a resolved
            model with inlined meshes stays well below the default 8 MiB.
        max_nodes: largest number of nodes (scalars, sequences, mappings) after alias expansion.
    """

    max_bytes: int = 8 * 1024 * 1024
    max_nodes: int = 1_000_000


DEFAULT_LIMITS = YamlLimits()


def read_file_bytes(
    path: str | os.PathLike[str], *, what: str, error: type[MocapError] = MocapError,
    limits: YamlLimits = DEFAULT_LIMITS,
) -> bytes:
    """The bytes of a regular file of at most ``limits.max_bytes``.

    Args:
        path: the file.
        what: what the file is, for messages (``'model file'``, ``'calibration'``).
        error: the error class to raise.
        limits: the size bound.

    Raises:
        error: missing, not a regular file (device, FIFO, directory), too large or unreadable (the
            message names the file, never its contents).
    """
    p = Path(path)
    try:
        # stat() before open(): opening a FIFO would block, and /dev/zero never ends.
        info = p.stat()
        if not stat.S_ISREG(info.st_mode):
            msg = f'{p}: {what} is not a regular file'
            raise error(msg)
        if info.st_size > limits.max_bytes:
            msg = f'{p}: {what} has {info.st_size} bytes, more than the limit of {limits.max_bytes}'
            raise error(msg)
        with p.open('rb') as fh:
            data = fh.read(limits.max_bytes + 1)  # the file may grow between stat and read
    except OSError as err:
        msg = f'{p}: cannot read {what}: {err.strerror or err}'
        raise error(msg) from err
    if len(data) > limits.max_bytes:
        msg = f'{p}: {what} is larger than the limit of {limits.max_bytes} bytes'
        raise error(msg)
    return data


def read_text_file(
    path: str | os.PathLike[str], *, what: str, error: type[MocapError] = MocapError,
    limits: YamlLimits = DEFAULT_LIMITS,
) -> str:
    """The UTF-8 text of a regular file of bounded size (:func:`read_file_bytes`).

    Raises:
        error: as :func:`read_file_bytes`, or the file is not UTF-8.
    """
    data = read_file_bytes(path, what=what, error=error, limits=limits)
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as err:
        msg = f'{path}: {what} is not UTF-8 text (byte {err.start})'
        raise error(msg) from err


def _yaml_problem(err: yaml.YAMLError) -> str:
    """PyYAML's problem and position without the quoted source line."""
    mark = getattr(err, 'problem_mark', None)
    problem = getattr(err, 'problem', None) or type(err).__name__
    if mark is not None:
        return f'line {mark.line + 1}, column {mark.column + 1}: {problem}'
    return str(problem)


def _expanded_nodes(text: str, source: str, error: type[MocapError], limit: int) -> int:
    """Number of nodes of the document with every alias expanded; stops once over ``limit``."""
    sizes: dict[str, int] = {}
    stack: list[list[Any]] = [[None, 0]]  # per open collection: [anchor, nodes inside]
    total = 0
    for event in yaml.parse(text, Loader=YAML_LOADER):
        if isinstance(event, (yaml.ScalarEvent, yaml.AliasEvent)):
            n = 1 if isinstance(event, yaml.ScalarEvent) else sizes.get(event.anchor or '', 1)
            if isinstance(event, yaml.ScalarEvent) and event.anchor:
                sizes[event.anchor] = 1
            stack[-1][1] += n
        elif isinstance(event, yaml.CollectionStartEvent):
            stack.append([event.anchor, 1])
        elif isinstance(event, yaml.CollectionEndEvent):
            anchor, n = stack.pop()
            if anchor:
                sizes[anchor] = n
            stack[-1][1] += n
        else:
            continue
        total = stack[0][1] + sum(s[1] for s in stack[1:])
        if total > limit:
            msg = f'{source}: YAML document expands to more than {limit} nodes (aliases nested too deep)'
            raise error(msg)
    return total


def parse_yaml(
    text: str, source: str, *, error: type[MocapError] = MocapError, limits: YamlLimits = DEFAULT_LIMITS,
) -> Any:
    """Parse one YAML document with PyYAML's safe loader, within ``limits``.

    Args:
        text: the document.
        source: its file name or topic, for messages.
        error: the error class to raise.
        limits: size and alias-expansion bounds.

    Returns:
        The document (None for an empty one).

    Raises:
        error: too large, too many nodes after alias expansion, or not valid YAML (line, column and
            problem; the text itself is not quoted).
    """
    if len(text) > limits.max_bytes:
        msg = f'{source}: YAML text has {len(text)} characters, more than the limit of {limits.max_bytes}'
        raise error(msg)
    try:
        if '&' in text:  # without anchors there are no aliases to expand
            _expanded_nodes(text, source, error, limits.max_nodes)
        return yaml.load(text, Loader=YAML_LOADER)  # noqa: S506 - a safe loader
    except yaml.YAMLError as err:
        msg = f'{source}: not valid YAML: {_yaml_problem(err)}'
        raise error(msg) from err
    except RecursionError as err:
        msg = f'{source}: YAML document nested too deep'
        raise error(msg) from err


def load_yaml_file(
    path: str | os.PathLike[str], *, what: str, error: type[MocapError] = MocapError,
    limits: YamlLimits = DEFAULT_LIMITS,
) -> Any:
    """:func:`read_text_file` then :func:`parse_yaml` (the source in messages is the path)."""
    return parse_yaml(read_text_file(path, what=what, error=error, limits=limits), str(path), error=error, limits=limits)
