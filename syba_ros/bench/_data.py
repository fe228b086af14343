"""
Where the benchmarks find ../shared/data, one rule for all of them.

See docs/benchmark.md, "Run".
"""
import os
from pathlib import Path

from ..errors import InputError

REPO = Path(__file__).resolve().parents[2]


def add_data_option(parser):
    parser.add_argument('--data', help='shared data folder (default $SYBA_ROS_DATA, else '
                                       '../shared/data next to the repository)')


def resolve_data_dir(option=None) -> Path:
    """
    Return --data, else $SYBA_ROS_DATA, else ../shared/data next to the repository.

    A folder the user named (option or variable) that does not exist is an error, not a silent
    fallback.
    """
    chosen = option or os.environ.get('SYBA_ROS_DATA')
    path = Path(chosen) if chosen else REPO.parent / 'shared' / 'data'
    if path.is_dir():
        return path
    named = ('--data' if option else '$SYBA_ROS_DATA') if chosen else None
    raise InputError(f'benchmark data not found: {path} ' + (
        f'(from {named})' if named else '(pass --data DIR or set $SYBA_ROS_DATA)'))
