"""The package's layers: the core under tools/ and nodes/, which sit side by side and never import each other.

Every ``import`` and ``from ... import`` of every module (module level and inside functions) is
read with ``ast``; relative imports are resolved against the module's package.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = 'constrained_mocap_ros'
#: ROS 2 Python packages the core must not import (the nodes' message and client libraries).
ROS_MODULES = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'sensor_msgs', 'geometry_msgs',
               'diagnostic_msgs', 'visualization_msgs', 'tf2_msgs', 'rosgraph_msgs')


def _imports(path: Path, module: str) -> list[tuple[str, bool]]:
    """``(imported module, at module level)`` of every import in ``path``."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    package = module.rpartition('.')[0] if path.name != '__init__.py' else module
    top_level = {id(node) for node in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, id(node) in top_level) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')[: len(package.split('.')) - node.level + 1]
                name = '.'.join([*base, node.module] if node.module else base)
            else:
                name = node.module or ''
            out.append((name, id(node) in top_level))
            # ``from constrained_mocap_ros import tools`` imports a subpackage too.
            out += [(f'{name}.{alias.name}', id(node) in top_level) for alias in node.names]
    return out


def _modules(repo_root: Path) -> dict[str, Path]:
    root = repo_root / PKG
    out = {}
    for path in sorted(root.rglob('*.py')):
        rel = path.relative_to(repo_root).with_suffix('')
        parts = list(rel.parts)
        if parts[-1] == '__init__':
            parts = parts[:-1]
        out['.'.join(parts)] = path
    return out


def _layer(module: str) -> str:
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else ''


def _is(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + '.')


def test_the_import_reader_sees_what_it_must(tmp_path: Path) -> None:
    source = tmp_path / 'probe.py'
    source.write_text('import os\nfrom . import sibling\n\ndef f():\n    from ..tools.track import x\n', encoding='utf-8')
    found = _imports(source, f'{PKG}.nodes.probe')
    assert ('os', True) in found
    assert (f'{PKG}.nodes.sibling', True) in found
    assert (f'{PKG}.tools.track', False) in found


#: Entry points (commands and nodes) on top, then report/ and bench/, then the core (everything else).
ENTRY = ('tools', 'nodes', 'cli', '__main__')
MIDDLE = ('report', 'bench')


def test_layers_do_not_import_upwards_or_sideways(repo_root: Path) -> None:
    modules = _modules(repo_root)
    assert f'{PKG}.nodes.tracker' in modules and f'{PKG}.tools.run' in modules
    problems = []
    for module, path in modules.items():
        layer = _layer(module)
        for name, _ in _imports(path, module):
            if layer != 'nodes' and (any(_is(name, m) for m in ROS_MODULES) or _is(name, f'{PKG}.nodes')):
                problems.append(f'{module} imports {name}: only nodes/ may import rclpy, ROS messages or nodes/')
            if layer == 'nodes' and _is(name, f'{PKG}.tools'):
                problems.append(f'{module} imports {name}: nodes/ must not import tools/')
            above = ENTRY if layer in MIDDLE else () if layer in ENTRY else ENTRY + MIDDLE
            for upper in above:
                if _is(name, f'{PKG}.{upper}'):
                    problems.append(f'{module} imports {name}: {layer or "the package"} is below {upper}')
    assert problems == []


def test_tools_start_nodes_by_module_name_only(repo_root: Path) -> None:
    """``run`` launches ``python -m constrained_mocap_ros.nodes.<name>``: a string, not an import."""
    text = (repo_root / PKG / 'tools' / 'run.py').read_text(encoding='utf-8')
    assert "f'constrained_mocap_ros.nodes.{name}'" in text
