"""
No code from data: nothing in syba_ros evaluates, unpickles or imports what input names.

A static scan of the package's syntax trees for the ways Python turns data into code. Each use
that remains is allow-listed below with the reason it is safe; a new one fails the test until
it is removed or justified here (and in docs/reliability.md).
"""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'syba_ros'

FORBIDDEN_CALLS = {'eval', 'exec', 'compile', '__import__'}
FORBIDDEN_MODULES = {'pickle', 'cPickle', '_pickle', 'marshal', 'shelve', 'dill', 'cloudpickle',
                     'joblib', 'importlib', 'runpy', 'code', 'codeop'}
UNSAFE_LOADERS = {('yaml', 'load'), ('yaml', 'unsafe_load'), ('yaml', 'full_load'),
                  ('pd', 'read_pickle'), ('pandas', 'read_pickle')}

# (file, function) -> why the dynamic import there does not take a name from input data.
ALLOWED = {
    ('cli/main.py', '<module>'): 'imports importlib for build_parser',
    ('cli/main.py', 'build_parser'):
        'imports the subcommand modules listed in the SUBCOMMANDS constant',
    ('cli/bench.py', '<module>'): 'imports importlib for register',
    ('cli/bench.py', 'register'):
        'imports the modules found in the syba_ros.bench package folder itself',
    ('ros/topics.py', '<module>'): 'imports importlib for message_class',
    ('ros/topics.py', 'message_class'):
        'the player and recorder need the rclpy class of a bag/graph message type '
        '(rosidl_runtime_py is not a wheel); the name must match <package>/msg/<Type>, only '
        '<package>.msg is imported and only a message class returned '
        '(test_message_class_refuses_other_names)',
}


def _dotted(node):
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return f'{base}.{node.attr}' if base else None
    return None


def findings(tree):
    """Give (function, description) of every data-to-code construct in one module."""
    found = []

    def visit(node, function):
        for child in ast.iter_child_nodes(node):
            scope = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) \
                else function
            if isinstance(child, ast.Import):
                found.extend((scope, f'import {a.name}') for a in child.names
                             if a.name.split('.')[0] in FORBIDDEN_MODULES)
            elif isinstance(child, ast.ImportFrom) and child.module \
                    and child.module.split('.')[0] in FORBIDDEN_MODULES and not child.level:
                found.append((scope, f'from {child.module} import ...'))
            elif isinstance(child, ast.Call):
                name = _dotted(child.func) or ''
                parts = tuple(name.split('.'))
                if name in FORBIDDEN_CALLS or parts[0] in FORBIDDEN_MODULES \
                        or parts[-2:] in UNSAFE_LOADERS:
                    found.append((scope, f'call {name}'))
                for keyword in child.keywords:
                    if keyword.arg in ('allow_pickle', 'shell') and not (
                            isinstance(keyword.value, ast.Constant) and not keyword.value.value):
                        found.append((scope, f'call {name}({keyword.arg}=...)'))
            visit(child, scope)

    visit(tree, '<module>')
    return found


def scan():
    result = {}
    for path in sorted(PACKAGE.rglob('*.py')):
        relative = path.relative_to(PACKAGE).as_posix()
        for function, what in findings(ast.parse(path.read_text(), str(path))):
            result.setdefault((relative, function), []).append(what)
    return result


def test_no_eval_exec_pickle_or_dynamic_import_outside_the_allow_list():
    unexplained = {key: what for key, what in scan().items() if key not in ALLOWED}
    assert not unexplained, f'data could become code here (justify in ALLOWED or remove): ' \
                            f'{unexplained}'


def test_every_allow_listed_use_still_exists():
    stale = set(ALLOWED) - set(scan())
    assert not stale, f'remove these allow-list entries: {stale}'


def test_the_scan_sees_what_it_forbids():
    tree = ast.parse('import pickle\nfrom marshal import loads\n'
                     'def f(x):\n    eval(x); yaml.load(x); np.load(x, allow_pickle=True)\n'
                     '    subprocess.run(x, shell=True); importlib.import_module(x)\n')
    kinds = [what for _, what in findings(tree)]
    assert kinds == ['import pickle', 'from marshal import ...', 'call eval', 'call yaml.load',
                     'call np.load(allow_pickle=...)', 'call subprocess.run(shell=...)',
                     'call importlib.import_module']


@pytest.mark.parametrize('name', ['sensor_msgs/msg/Image', 'diagnostic_msgs/msg/DiagnosticArray'])
def test_message_class_finds_message_types(name):
    from syba_ros.ros.topics import message_class

    cls = message_class(name)
    assert cls.__name__ == name.rsplit('/', 1)[1] and cls.__module__.startswith(name.split('/')[0])


@pytest.mark.parametrize('name', ['os/path/join', 'json/decoder/JSONDecoder',
                                  'sensor_msgs/msg/__init__', '../msg/Image'])
def test_message_class_refuses_other_names(name):
    from syba_ros.ros.topics import message_class

    with pytest.raises(ValueError):
        message_class(name)
