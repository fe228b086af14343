"""The parameter reference, written from the nodes' config dataclasses so it cannot drift.

    python -m syba_ros.ros.reference       # rewrites config/<node>.yaml and the docs tables

config/<node>.yaml holds every parameter at its default under ``/**`` (so the file applies
whatever the node is renamed or namespaced to); docs/ros_interface.md and the README get one
table per node between ``<!-- params:<node> -->`` markers. The tests check all are current.
"""
import importlib
import re
import sys
from pathlib import Path

from ..core.config import describe_settings
from ..nodes import NODES
from .params import constraints_text

DOCUMENTS = ('docs/ros_interface.md', 'README.md')  # files with <!-- params:<node> --> tables
REPO = Path(__file__).resolve().parents[2]


def parameter_rows(node: str):
    """(full name, default, description, valid values) of every parameter of a node."""
    groups = importlib.import_module(f'syba_ros.nodes.{node}').PARAMETER_GROUPS
    rows = []
    for prefix, cls in groups:
        for name, default, description, low, high, choices in describe_settings(cls):
            rows.append((f'{prefix}.{name}' if prefix else name, default, description,
                         constraints_text(low, high, choices)))
    return rows


def _yaml_value(value) -> str:
    if isinstance(value, tuple):
        return '[' + ', '.join(map(_yaml_value, value)) + ']'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return str(value)


def defaults_yaml(node: str) -> str:
    lines = [f'# {node} parameters at their defaults '
             '(written by python -m syba_ros.ros.reference).',
             f'# Load with: --ros-args --params-file {node}.yaml', '/**:', '  ros__parameters:']
    group = None
    for name, default, description, valid in parameter_rows(node):
        prefix, _, leaf = name.rpartition('.')
        if prefix != group:
            group = prefix
            if prefix:
                lines.append(f'    {prefix}:')
        indent = '      ' if prefix else '    '
        note = f'{description} [{valid}]' if valid else description
        lines.append(f'{indent}{leaf}: {_yaml_value(default)}  # {note}')
    return '\n'.join(lines) + '\n'


def parameter_markdown(node: str) -> str:
    lines = ['| parameter | default | valid values | description |', '|---|---|---|---|']
    for name, default, description, valid in parameter_rows(node):
        cell = _yaml_value(default).replace('|', '\\|')
        lines.append(f'| `{name}` | `{cell}` | {valid} | {description.replace("|", "/")} |')
    return '\n'.join(lines)


def with_tables(text: str) -> str:
    """The docs text with every node's parameter table regenerated between its markers."""
    for node in NODES:
        pattern = re.compile(rf'(<!-- params:{node} -->\n)(?:.*?\n)?(<!-- /params:{node} -->)',
                             re.S)
        text = pattern.sub(lambda m: m.group(1) + parameter_markdown(node) + '\n' + m.group(2),
                           text)
    return text


def main() -> int:
    for node in NODES:
        (REPO / 'config' / f'{node}.yaml').write_text(defaults_yaml(node))
    for name in DOCUMENTS:
        document = REPO / name
        if document.exists():
            document.write_text(with_tables(document.read_text()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
