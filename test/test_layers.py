"""
The package's layers, read from the source.

The package's layers, read from the source: no import cycle, and no import from a lower
layer of a higher one (docs/architecture.md). Lazy imports inside functions count too.
"""
import ast
import functools
from pathlib import Path
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / 'syba_ros'
# lowest first; a module may import its own layer and those below it
LAYERS = {'errors': 0, 'core': 1, 'sim': 2, 'conversions': 2, 'io': 3, 'ros': 4, 'nodes': 5,
          'cli': 6, 'bench': 7, 'entry_points': 8}
# what the lowest layers may import from outside the package and the standard library
THIRD_PARTY = {'core': {'numpy', 'cv2'}, 'sim': {'numpy', 'cv2'}, 'errors': set(),
               'conversions': {'numpy', 'cv2', 'sensor_msgs', 'diagnostic_msgs',
                               'visualization_msgs', 'geometry_msgs', 'builtin_interfaces'}}


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def imports_of(path: Path):
    """Give (imported module, line) of every import in the file, relative ones resolved."""
    name = module_name(path)
    package = name if path.name == '__init__.py' else name.rpartition('.')[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')[:len(package.split('.')) - node.level + 1]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield target, node.lineno
            for alias in node.names:  # `from . import qos` imports the module syba_ros.ros.qos
                if (PACKAGE.parent / (target.replace('.', '/') + f'/{alias.name}.py')).exists():
                    yield f'{target}.{alias.name}', node.lineno


@functools.lru_cache(maxsize=1)
def graph():
    modules = {module_name(p): p for p in PACKAGE.rglob('*.py')}
    edges = {name: {(target, line) for target, line in imports_of(path)}
             for name, path in modules.items()}
    return modules, edges


def layer(module: str):
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else None  # None: the package root


def test_every_subpackage_and_top_module_has_a_layer():
    modules, _ = graph()
    assert {layer(m) for m in modules} - {None} <= set(LAYERS), 'give a new layer its rank'


def test_no_module_imports_a_higher_layer():
    _, edges = graph()
    upward = [f'{module} -> {target} (line {line})'
              for module, targets in edges.items() if layer(module)
              for target, line in targets
              if target.startswith('syba_ros.') and layer(target)
              and LAYERS[layer(target)] > LAYERS[layer(module)]]
    assert not upward, '\n'.join(sorted(upward))


def test_the_import_graph_has_no_cycle():
    modules, edges = graph()
    inside = {m: {t for t, _ in targets if t in modules and t != m}
              for m, targets in edges.items()}
    # a package's __init__ is imported before its modules: an edge to it is no cycle risk
    # when it imports nothing, which every __init__ here must keep
    for name, path in modules.items():
        if path.name == '__init__.py':
            assert not inside[name], f'{name}/__init__.py imports {inside[name]}'
    state, cycle = {}, []

    def visit(module, trail):
        state[module] = 'open'
        for target in sorted(inside[module]):
            if state.get(target) == 'open':
                cycle.append(trail[trail.index(target):] + [target])
            elif target not in state:
                visit(target, trail + [target])
        state[module] = 'done'

    for module in sorted(inside):
        if module not in state:
            visit(module, [module])
    assert not cycle, '\n'.join(' -> '.join(c) for c in cycle)


@pytest.mark.parametrize('lowest', sorted(THIRD_PARTY))
def test_the_lowest_layers_import_only_numpy_opencv_and_message_classes(lowest):
    """
    The lowest layers import only numpy OpenCV and message classes.

    The core is pure (no rclpy, testable and benchmarked without a graph); conversions
    build message classes but never need rclpy.
    """
    modules, edges = graph()
    stdlib = set(sys.stdlib_module_names)
    foreign = sorted(f'{module} imports {target} (line {line})'
                     for module, targets in edges.items() if layer(module) == lowest
                     for target, line in targets
                     if not target.startswith('syba_ros')
                     and target.split('.')[0] not in stdlib | THIRD_PARTY[lowest])
    assert not foreign, '\n'.join(foreign)


def test_the_launch_file_and_tools_use_no_command_line_internals():
    """
    The launch file and tools use no command line internals.

    syba.launch.py and tools/ build on the ROS layer and below, never on the CLI (whose
    modules are free to change with its options).
    """
    scripts = [REPO / 'launch' / 'syba.launch.py', *sorted((REPO / 'tools').glob('*.py'))]
    found = sorted(f'{path.name} imports {target} (line {line})' for path in scripts
                   for target, line in imports_of(path)
                   if target.startswith('syba_ros.') and layer(target) in (
                       'cli', 'bench', 'entry_points'))
    assert not found, '\n'.join(found)
