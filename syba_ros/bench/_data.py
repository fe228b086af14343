"""Where the benchmarks find ../shared/data, one rule for all of them."""
import os
from pathlib import Path

from ..io.frames import InputError

REPO = Path(__file__).resolve().parents[2]


def add_data_option(parser):
    parser.add_argument('--data', help='shared data folder (default $SYBA_ROS_DATA, else '
                                       '../shared/data next to the repository)')


def resolve_data_dir(option=None) -> Path:
    """--data, else $SYBA_ROS_DATA, else ../shared/data next to the repository."""
    if option:
        candidates = [Path(option)]
    else:
        candidates = ([Path(os.environ['SYBA_ROS_DATA'])] if os.environ.get('SYBA_ROS_DATA')
                      else []) + [REPO.parent / 'shared' / 'data']
    for path in candidates:
        if path.is_dir():
            return path
    raise InputError(f'benchmark data not found (looked in {", ".join(map(str, candidates))}); '
                     f'pass --data DIR')
