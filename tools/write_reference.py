#!/usr/bin/env python3
"""
Write the parameter reference from the nodes' config dataclasses, so it cannot drift.

    python tools/write_reference.py       # rewrites config/<node>.yaml and the docs tables

What it writes is said in ``main``. See docs/ros_interface.md, "Parameters".
"""
import importlib
from pathlib import Path
import re
import sys

from syba_ros.core.alignment import AlignmentConfig
from syba_ros.core.config import describe_settings
from syba_ros.core.depth import DepthConfig
from syba_ros.core.detection_config import DetectionConfig
from syba_ros.core.ego_motion import EgoMotionConfig
from syba_ros.core.events import EventConfig
from syba_ros.core.tracking import TrackerConfig
from syba_ros.nodes import NODES
from syba_ros.ros.params import constraints_text

DOCUMENTS = ('docs/ros_interface.md', 'README.md')  # files with <!-- params:<node> --> tables
SETTINGS_DOCUMENTS = ('docs/ego_motion.md', 'docs/monitoring.md')  # <!-- settings:... --> tables
# the config classes a <!-- settings:<core module>.<class> --> marker may name
SETTINGS_CLASSES = {f'{cls.__module__.rpartition(".")[2]}.{cls.__name__}': cls
                    for cls in (AlignmentConfig, DetectionConfig, TrackerConfig, EventConfig,
                                EgoMotionConfig, DepthConfig)}
_SETTINGS = re.compile(
    r'(<!-- settings:(\w+)\.(\w+) -->\n)(?:.*?\n)?(<!-- /settings:\2\.\3 -->)', re.S)
REPO = Path(__file__).resolve().parents[1]


def settings_rows(config_class, prefix=''):
    """Return (full name, default, description, valid values) of every field of a config class."""
    return [(f'{prefix}.{name}' if prefix else name, default, description,
             constraints_text(low, high, choices))
            for name, default, description, low, high, choices in describe_settings(config_class)]


def parameter_rows(node: str):
    """Return (full name, default, description, valid values) of every parameter of a node."""
    groups = importlib.import_module(f'syba_ros.nodes.{node}').PARAMETER_GROUPS
    return [row for prefix, cls in groups for row in settings_rows(cls, prefix)]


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
             '(written by python tools/write_reference.py).',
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


def rows_markdown(rows) -> str:
    """Return a parameter table: name, default, valid values, description."""
    lines = ['| parameter | default | valid values | description |', '|---|---|---|---|']
    for name, default, description, valid in rows:
        cell = _yaml_value(default).replace('|', '\\|')
        lines.append(f'| `{name}` | `{cell}` | {valid} | {description.replace("|", "/")} |')
    return '\n'.join(lines)


def _settings_table(match) -> str:
    rows = settings_rows(SETTINGS_CLASSES[f'{match.group(2)}.{match.group(3)}'])
    return match.group(1) + rows_markdown(rows) + '\n' + match.group(4)


def with_tables(text: str) -> str:
    """
    Return the docs text with every parameter and settings table regenerated between its markers.

    Every node's parameter table and every config class's settings table.
    """
    for node in NODES:
        pattern = re.compile(rf'(<!-- params:{node} -->\n)(?:.*?\n)?(<!-- /params:{node} -->)',
                             re.S)
        text = pattern.sub(lambda m: m.group(1) + rows_markdown(parameter_rows(node)) + '\n'
                           + m.group(2), text)
    return _SETTINGS.sub(_settings_table, text)


def main() -> int:
    """
    Write config/<node>.yaml and the docs tables; return the exit code.

    config/<node>.yaml holds every parameter at its default under ``/**`` (so the file applies
    whatever the node is renamed or namespaced to); docs/ros_interface.md and the README get one
    table per node between ``<!-- params:<node> -->`` markers, and the stage docs one table per
    config class between ``<!-- settings:<core module>.<class> -->`` markers. The tests check
    all are current.
    """
    for node in NODES:
        (REPO / 'config' / f'{node}.yaml').write_text(defaults_yaml(node))
    for name in DOCUMENTS + SETTINGS_DOCUMENTS:
        document = REPO / name
        if document.exists():
            document.write_text(with_tables(document.read_text()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
