"""Configuration dataclasses as ROS parameters: one description, read by every node and the tools.

A configurable part is a dataclass whose field names are the YAML keys and the ROS parameter
names (STYLE 10). Its docstring's ``Attributes:`` section gives each parameter's description, and
a field's metadata its bounds: ``metadata={'range': (lo, hi)}`` (inclusive) or
``metadata={'choices': (...)}``. From that, :func:`parameter_specs` describes every parameter
(the nodes declare them with descriptors from it, see ``nodes.common.declare_parameters``),
:func:`check_field_values` validates an instance, and :func:`parameter_file_text` writes a ROS
parameter file with one comment per key. No rclpy here.
"""
from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Mapping
from typing import Any, NamedTuple

from constrained_mocap_ros.safe_yaml import parse_yaml

from .errors import PipelineError

__all__ = [
    'ParameterSpec',
    'check_field_values',
    'field_defaults',
    'field_docs',
    'parameter_file_text',
    'parameter_specs',
    'parse_overrides',
    'ros_parameter_arguments',
    'typed_overrides',
]

#: ROS parameter kinds of :class:`ParameterSpec` (rcl_interfaces ParameterType names, lower case).
KINDS = ('bool', 'integer', 'double', 'string', 'bool_array', 'integer_array', 'double_array', 'string_array')


class ParameterSpec(NamedTuple):
    """One ROS parameter of a config dataclass field.

    Attributes:
        name: the field name (= parameter name = YAML key).
        default: the field default (a tuple for sequence fields).
        description: from the class docstring's ``Attributes:`` section.
        kind: one of :data:`KINDS`; arrays are declared by type, so an empty default can be set.
        range: inclusive ``(lo, hi)`` of a number, or None.
        choices: allowed values of a string, or None.
    """

    name: str
    default: Any
    description: str
    kind: str
    range: tuple[float, float] | None
    choices: tuple[str, ...] | None


def field_docs(config_type: type) -> dict[str, str]:
    """Per-field descriptions from a Google-style class docstring (``Attributes:`` section)."""
    out: dict[str, str] = {}
    current = None
    in_attrs = False
    for line in (config_type.__doc__ or '').splitlines():
        if line.strip() == 'Attributes:':
            in_attrs = True
            continue
        if not in_attrs:
            continue
        match = re.match(r'^\s{8}(\w+):\s*(.*)$', line)
        if match:
            current = match.group(1)
            out[current] = match.group(2).strip()
        elif current and line.strip() and line.startswith(' ' * 12):
            out[current] += ' ' + line.strip()
        elif not line.strip():
            continue
        else:
            current = None
    return out


def field_defaults(config_type: type) -> dict[str, Any]:
    """``{field name: default}`` of a dataclass whose fields all have defaults."""
    out = {}
    for f in dataclasses.fields(config_type):
        out[f.name] = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
    return out


def _kind(f: dataclasses.Field, default: Any) -> str:
    """ROS parameter kind of a field, from its default or else (an empty sequence) its annotation."""
    if isinstance(default, (tuple, list)):
        text = str(f.type)
        sample = default[0] if default else None
        if isinstance(sample, bool) or 'bool' in text:
            return 'bool_array'
        if isinstance(sample, float) or 'float' in text:
            return 'double_array'
        if isinstance(sample, int) or 'int' in text:
            return 'integer_array'
        return 'string_array'
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'integer'
    if isinstance(default, float):
        return 'double'
    return 'string'


def parameter_specs(config_type: type) -> list[ParameterSpec]:
    """One :class:`ParameterSpec` per field of ``config_type``, in field order."""
    docs = field_docs(config_type)
    defaults = field_defaults(config_type)
    specs = []
    for f in dataclasses.fields(config_type):
        default = defaults[f.name]
        if isinstance(default, list):
            default = tuple(default)
        rng = f.metadata.get('range')
        choices = f.metadata.get('choices')
        specs.append(ParameterSpec(f.name, default, docs.get(f.name, ''), _kind(f, default),
                                   None if rng is None else (rng[0], rng[1]),
                                   None if choices is None else tuple(choices)))
    return specs


def check_field_values(config: Any, *, what: str) -> None:
    """Check every field of a dataclass instance against its metadata ``range``/``choices``.

    Args:
        config: the instance.
        what: names the owner in the message, e.g. ``tracker`` (``tracker parameter slop = ...``).

    Raises:
        PipelineError: a value outside its range or choices, naming the parameter.
    """
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if 'choices' in f.metadata and value not in f.metadata['choices']:
            msg = f'{what} parameter {f.name} = {value!r}: expected one of {tuple(f.metadata["choices"])}'
            raise PipelineError(msg)
        if 'range' in f.metadata:
            lo, hi = f.metadata['range']
            values = value if isinstance(value, (tuple, list)) else (value,)
            if not all(lo <= v <= hi for v in values):
                msg = f'{what} parameter {f.name} = {value!r} is outside [{lo}, {hi}]'
                raise PipelineError(msg)


def parameter_file_text(values: Mapping[str, Any], docs: Mapping[str, str], header: str, node_name: str) -> str:
    """ROS 2 parameter-file text ``{node: {ros__parameters: values}}`` with one comment per key."""
    import yaml

    lines = [header.rstrip('\n'), f'{node_name}:', '  ros__parameters:']
    for key, value in values.items():
        if docs.get(key):
            lines.append(f'    # {docs[key]}')
        if isinstance(value, tuple):
            value = list(value)
        text = yaml.safe_dump({key: value}, default_flow_style=True, width=10_000).strip()
        lines.append(f'    {text[1:-1]}')
    return '\n'.join(lines) + '\n'


def parse_overrides(items: Iterable[str], flag: str = '--set', *, known: Iterable[str] | None = None) -> dict[str, Any]:
    """``KEY=VALUE`` parameter items (YAML values) as a dict; ``KEY:=VALUE`` (ROS ``-p``) means the same.

    Args:
        items: the command-line items.
        flag: names the option in messages.
        known: the parameter names allowed, or None for any.

    Raises:
        PipelineError: an item without ``=``, an empty or unknown key or a value that is not
            YAML, naming ``flag`` and the item.
    """
    allowed = None if known is None else set(known)
    out = {}
    for item in items:
        key, sep, value = item.partition('=')
        key = key.strip().removesuffix(':').strip()
        if not sep or not key:
            msg = f'{flag} {item!r}: expected KEY=VALUE'
            raise PipelineError(msg)
        if allowed is not None and key not in allowed:
            msg = f'{flag} {item!r}: unknown parameter {key!r}; known: {", ".join(sorted(allowed))}'
            raise PipelineError(msg)
        out[key] = parse_yaml(value, f'{flag} {item!r}: the value', error=PipelineError)
    return out


def _typed(spec: ParameterSpec, value: Any, flag: str) -> Any:
    """``value`` in the parameter's ROS type (an int given for a double becomes a float)."""
    scalar = spec.kind.removesuffix('_array')
    array = scalar != spec.kind
    values = list(value) if array and isinstance(value, (list, tuple)) else [value]
    out = []
    for v in values:
        if scalar == 'bool' and isinstance(v, bool):
            out.append(v)
        elif scalar == 'integer' and isinstance(v, int) and not isinstance(v, bool):
            out.append(v)
        elif scalar == 'double' and isinstance(v, (int, float)) and not isinstance(v, bool):
            out.append(float(v))
        elif scalar == 'string' and v is not None and not isinstance(v, (list, dict)):
            out.append(str(v))
        else:
            msg = f'{flag} {spec.name}={v!r}: parameter {spec.name} takes {spec.kind.replace("_", " ")} values'
            raise PipelineError(msg)
    return out if array else out[0]


def typed_overrides(overrides: Mapping[str, Any], specs: Iterable[ParameterSpec], *,
                    flag: str = '--set') -> dict[str, Any]:
    """``overrides`` with each value in the type of its :class:`ParameterSpec` (keys without a spec stay).

    Raises:
        PipelineError: a value of another type (a string for a number), naming ``flag``.
    """
    by_name = {spec.name: spec for spec in specs}
    return {k: (_typed(by_name[k], v, flag) if k in by_name else v) for k, v in overrides.items()}


def ros_parameter_arguments(overrides: Mapping[str, Any], specs: Iterable[ParameterSpec], *,
                            flag: str = '--set') -> list[str]:
    """``name:=value`` items for ``--ros-args -p``, each value in its parameter's type.

    ROS reads the value as YAML and refuses a parameter of another type than declared
    (``slop:=0`` for a double); here the value is converted first (:func:`typed_overrides`).

    Raises:
        PipelineError: as :func:`typed_overrides`.
    """
    import yaml

    items = []
    for key, value in typed_overrides(overrides, specs, flag=flag).items():
        text = yaml.safe_dump({key: value}, default_flow_style=True, width=10_000).strip()[1:-1]
        items.append(f'{key}:={text.split(": ", 1)[1]}')
    return items
