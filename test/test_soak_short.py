"""
The soak benchmark, 30 s in CI: every node alive, no exception, flat memory, outputs flowing.

The full run is `syba_ros bench soak` (10 minutes at 30 Hz; figures in docs/reliability.md).
"""
import json
import subprocess

from helpers import syba
import pytest
from syba_ros.bench.soak import slope_per_minute, stop_counts

SECONDS = 30
# Python processes still settle their allocator arenas in the first minute; a leak of a frame
# (0.47 MB) per second would be 28 MB/min.
MAX_SLOPE_MB_PER_MIN = 20.0


def test_slope_and_counts_helpers():
    assert slope_per_minute([0, 30, 60, 90], [100, 101, 102, 103]) == pytest.approx(2.0)
    assert stop_counts('[INFO] [fm]: stopping; fields: 3, skipped image: 2') == {
        'fields': 3, 'skipped image': 2}


@pytest.fixture(scope='module')
def short_soak(ros_env, tmp_path_factory):
    path = tmp_path_factory.mktemp('soak') / 'soak.json'
    done = subprocess.run(syba('bench', 'soak', '--minutes', SECONDS / 60, '--warmup', 10,
                               '--json', path), env=ros_env, capture_output=True, text=True,
                          timeout=SECONDS + 90)
    return done, json.loads(path.read_text()) if path.exists() else None


@pytest.mark.graph
@pytest.mark.slow
def test_short_soak_keeps_every_node_alive_and_flat(short_soak):
    done, figures = short_soak
    assert done.returncode == 0 and figures, done.stdout + done.stderr
    assert 'Traceback' not in done.stderr
    for node in figures['nodes']:
        assert node['exit_code'] == 0 and not node['traceback'], node
        assert node['slope_mb_per_min'] < MAX_SLOPE_MB_PER_MIN, (node, done.stdout)


@pytest.mark.graph
@pytest.mark.slow
def test_short_soak_outputs_arrive_and_drops_are_counted(short_soak):
    done, figures = short_soak
    assert figures['frames'] >= 0.9 * SECONDS * 30, done.stdout
    assert figures['fields'] > 0.3 * figures['frames'], done.stdout  # 2 shared cores saturate
    assert figures['ego_motion'] >= 0.95 * figures['fields'], done.stdout
    assert set(figures['drops']) == {'feature_matcher', 'ego_motion', 'surround_monitor'}
    nodes = {n['name']: n for n in figures['nodes']}
    assert nodes['feature_matcher']['counts']['fields'] == figures['fields']  # all arrived
    # the monitor keeps up as far as the shared cores let it (how far is the soak benchmark's
    # figure, not this test's): every field it took is paired, counted as dropped, or among
    # the image_buffer (10) still waiting for an image at the stop
    monitor = nodes['surround_monitor']['counts']
    dropped = sum(n for key, n in monitor.items() if key.startswith('dropped '))
    assert 0 <= monitor['fields'] - monitor['pairs'] - dropped <= 10, monitor
    assert monitor['pairs'] >= figures['warnings'] > 0.3 * figures['fields'], done.stdout
