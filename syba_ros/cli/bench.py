"""
`syba_ros bench NAME`: the benchmarks.

Each lives in syba_ros/bench/NAME.py with register(). See docs/benchmark.md, "Run".
"""
import importlib
import pkgutil

from .. import bench as bench_package


def register(subparsers):
    parser = subparsers.add_parser('bench', help='run a benchmark on ../shared/data and print '
                                                 'its table')
    benches = parser.add_subparsers(dest='bench', metavar='NAME', required=True)
    for info in sorted(pkgutil.iter_modules(bench_package.__path__), key=lambda i: i.name):
        if info.name.startswith('_'):
            continue
        module = importlib.import_module(f'{bench_package.__name__}.{info.name}')
        if hasattr(module, 'register'):
            module.register(benches)
