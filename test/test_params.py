"""
The nodes' parameters: descriptors, params files, updates and their checks.

Parameters: declared from the core configs with descriptors, params files equal to the
defaults, invalid updates rejected with the config's reason, valid ones reaching the core.
"""
import os
from pathlib import Path
import random

from helpers import load_tool
import pytest
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.parameter import Parameter
from syba_ros.core.config import describe_settings
import yaml

REPO = Path(__file__).resolve().parents[1]
reference = load_tool('write_reference')


@pytest.fixture
def context():
    os.environ['ROS_DOMAIN_ID'] = str(random.randint(120, 200))
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    yield context
    rclpy.try_shutdown(context=context)


def make(node_name, context, **kwargs):
    module = __import__(f'syba_ros.nodes.{node_name}', fromlist=['main'])
    classes = {'feature_matcher': 'FeatureMatcherNode', 'ego_motion': 'EgoMotionNode',
               'surround_monitor': 'SurroundMonitorNode'}
    return getattr(module, classes[node_name])(context=context, **kwargs)


@pytest.mark.parametrize('node_name', reference.NODES)
def test_params_file_holds_every_parameter_at_its_default(node_name):
    loaded = yaml.safe_load((REPO / 'config' / f'{node_name}.yaml').read_text())
    flat = {}

    def walk(prefix, values):
        for key, value in values.items():
            name = f'{prefix}.{key}' if prefix else key
            walk(name, value) if isinstance(value, dict) else flat.__setitem__(name, value)

    walk('', loaded['/**']['ros__parameters'])
    expected = {name: list(default) if isinstance(default, tuple) else default
                for name, default, _, _ in reference.parameter_rows(node_name)}
    assert flat == expected
    assert {k: type(v) for k, v in flat.items()} == {k: type(v) for k, v in expected.items()}


@pytest.mark.parametrize('document', reference.DOCUMENTS)
def test_docs_tables_are_current(document):
    text = (REPO / document).read_text()
    assert reference.with_tables(text) == text, 'run: python tools/write_reference.py'
    for node_name in reference.NODES:
        assert f'<!-- params:{node_name} -->' in text


@pytest.mark.parametrize('document', reference.SETTINGS_DOCUMENTS)
def test_stage_docs_settings_tables_are_current(document):
    """The stage docs' per-class tables are written from the config classes too."""
    text = (REPO / document).read_text()
    assert text.count('<!-- settings:') >= 2
    assert reference.with_tables(text) == text, 'run: python tools/write_reference.py'


@pytest.mark.parametrize('node_name', reference.NODES)
@pytest.mark.graph
def test_every_parameter_has_a_descriptor_with_its_range(node_name, context):
    node = make(node_name, context)
    try:
        for name, default, description, valid in reference.parameter_rows(node_name):
            descriptor = node.describe_parameter(name)
            assert descriptor.description == description
            assert descriptor.additional_constraints == valid
            assert node.get_parameter(name).value == (list(default) if isinstance(default, tuple)
                                                      else default)
        _, cls = next(g for g in __import__(f'syba_ros.nodes.{node_name}', fromlist=['x'])
                      .PARAMETER_GROUPS if g[0] == '')
        for name, default, _, low, high, _ in describe_settings(cls):
            descriptor = node.describe_parameter(name)
            if type(default) is float and low is not None and high is not None:
                assert descriptor.type == ParameterType.PARAMETER_DOUBLE
                assert (descriptor.floating_point_range[0].from_value,
                        descriptor.floating_point_range[0].to_value) == (low, high)
            if type(default) is int and low is not None and high is not None:
                assert (descriptor.integer_range[0].from_value,
                        descriptor.integer_range[0].to_value) == (low, high)
    finally:
        node.destroy_node()


@pytest.mark.parametrize('name, value, reason', [
    ('refine_window', 8, 'refine_window must be odd, got 8'),
    ('max_keypoints', 0, 'out of range'),
    ('detector', 'nope', 'detector must be one of'),
    ('max_ratio', 'high', 'Wrong parameter type'),
    ('image_transport', 'theora', 'image_transport must be one of raw, compressed'),
])
@pytest.mark.graph
def test_feature_matcher_rejects_invalid_updates_with_a_reason(context, name, value, reason):
    node = make('feature_matcher', context)
    try:
        before = node.get_parameter(name).value
        [result] = node.set_parameters([Parameter(name, value=value)])
        assert not result.successful and reason in result.reason
        assert node.get_parameter(name).value == before
    finally:
        node.destroy_node()


@pytest.mark.graph
def test_valid_updates_reach_the_core_and_the_subscription(context):
    node = make('feature_matcher', context)
    try:
        results = node.set_parameters([Parameter('max_keypoints', value=500),
                                       Parameter('image_transport', value='compressed')])
        assert all(r.successful for r in results)
        assert node.estimator.config.max_keypoints == 500
        assert node.camera.subscription.topic_name == '/image/compressed'
    finally:
        node.destroy_node()


@pytest.mark.graph
def test_cross_field_rules_reject_atomically(context):
    node = make('ego_motion', context)
    try:
        result = node.set_parameters_atomically([Parameter('history_pairs', value=2),
                                                 Parameter('min_history', value=3)])
        assert not result.successful and 'min_history' in result.reason
        [ok] = node.set_parameters([Parameter('depth.thresholds_px', value=[1.0, 4.0, 9.0])])
        assert ok.successful and node.params.configs[
            __import__('syba_ros.core.depth', fromlist=['x']).DepthConfig].thresholds_px == (
                1.0, 4.0, 9.0)
        [bad] = node.set_parameters([Parameter('depth.thresholds_px', value=[5.0, 1.0])])
        assert not bad.successful and bad.reason
    finally:
        node.destroy_node()


@pytest.mark.graph
def test_params_file_namespace_and_remap(context, tmp_path):
    params = tmp_path / 'fm.yaml'
    params.write_text('/**:\n  ros__parameters:\n    max_keypoints: 321\n    detector: fast\n')
    node = make('feature_matcher', context, namespace='car1', cli_args=[
        '--ros-args', '--params-file', str(params), '-r', 'image:=/cam/front'])
    try:
        assert node.estimator.config.max_keypoints == 321
        assert node.estimator.config.detector == 'fast'
        assert node.camera.subscription.topic_name == '/cam/front'
        assert node.field_publisher.topic_name == '/car1/motion_field'
        assert node.debug_publisher.topic_name == '/car1/feature_matcher/debug/image'
    finally:
        node.destroy_node()


@pytest.mark.graph
def test_invalid_startup_value_is_refused(context):
    with pytest.raises(ValueError, match='refine_window must be odd'):
        make('feature_matcher', context,
             parameter_overrides=[Parameter('refine_window', value=8)])


@pytest.mark.graph
def test_a_misspelt_parameter_is_named_not_silently_ignored(context, tmp_path, capfd):
    """
    A misspelt parameter is named not silently ignored.

    rclpy ignores an override for a parameter a node does not declare: the default stays
    in force and nothing says so. The node warns, naming it; its known parameters apply.
    """
    params = tmp_path / 'fm.yaml'
    params.write_text('feature_matcher:\n  ros__parameters:\n    serch_radius: 50.0\n'
                      '    max_keypoints: 321\n    use_sim_time: false\n')
    node = make('feature_matcher', context, cli_args=['--ros-args', '--params-file', str(params)])
    try:
        assert node.estimator.config.search_radius == 80.0
        assert node.estimator.config.max_keypoints == 321
    finally:
        node.destroy_node()
    err = capfd.readouterr().err
    assert 'ignoring parameters feature_matcher does not have: serch_radius' in err, err
    assert 'max_keypoints' not in err and 'use_sim_time' not in err and ' is now ' not in err


@pytest.mark.graph
def test_a_renamed_parameter_is_named_with_its_successor(context, capfd):
    """An older params file's max_width is ignored, and the warning names max_pixels."""
    node = make('feature_matcher', context,
                parameter_overrides=[Parameter('max_width', value=1280)])
    try:
        assert node.estimator.config.max_pixels == 518400
    finally:
        node.destroy_node()
    err = capfd.readouterr().err
    assert 'does not have: max_width' in err, err
    assert "max_width is now feature_matcher's max_pixels" in err, err


@pytest.mark.graph
def test_a_qos_override_is_named_as_ignored(context, capfd):
    """
    A qos override is named as ignored.

    No topic takes QoS overrides, so rclpy declares no qos_overrides.* parameter: setting
    one changed nothing and said nothing.
    """
    node = make('feature_matcher', context, parameter_overrides=[
        Parameter('qos_overrides./image.subscription.reliability', value='reliable')])
    node.destroy_node()
    err = capfd.readouterr().err
    assert ('ignoring parameters feature_matcher does not have: '
            'qos_overrides./image.subscription.reliability') in err, err
    assert 'the QoS of its topics is fixed' in err


@pytest.mark.graph
def test_an_updated_list_is_logged_as_a_list(context, capfd):
    """A double array comes from rclpy as array('d', [...]): the log line shows the values."""
    node = make('ego_motion', context)
    try:
        result = node.set_parameters([Parameter('depth.thresholds_px', value=[3.0, 6.0, 12.0])])
        assert result[0].successful, result[0].reason
    finally:
        node.destroy_node()
    err = capfd.readouterr().err
    assert 'parameters updated: depth.thresholds_px=(3.0, 6.0, 12.0)' in err, err


@pytest.mark.graph
def test_skip_repeated_and_repeated_ratio_switch_at_runtime(context):
    """
    Skip repeated and repeated ratio switch at runtime.

    A parameter update reaches the running matcher without losing its frame: with
    skip_repeated on a repeated frame is counted and gives no field; set off, the next repeat
    is paired; repeated_ratio out of range is refused.
    """
    from types import SimpleNamespace

    from std_msgs.msg import Header

    from conftest import shifted, textured_scene

    scene = textured_scene()
    node = make('feature_matcher', context)
    published = []
    node.field_publisher.publish = published.append
    try:
        def send(k, step):
            header = Header(frame_id='camera')
            header.stamp.sec, header.stamp.nanosec = divmod(10**10 + k * 10**8, 10**9)
            node._on_image(SimpleNamespace(header=header), shifted(scene, 3 * step, 0))

        for k, step in enumerate([0, 1, 2, 3, 3]):
            send(k, step)
        assert (len(published), node.counts.handled['repeated frames']) == (3, 1)
        [off] = node.set_parameters([Parameter('skip_repeated', value=False)])
        assert off.successful and node.estimator.config.skip_repeated is False
        send(5, 3)  # frame 3 once more: paired now, a field of no motion
        assert (len(published), node.counts.handled['repeated frames']) == (4, 1)
        assert published[-1].width > 100  # one point per vector
        assert not +node.counts.restarts, node.counts.summary()
        [bad] = node.set_parameters([Parameter('repeated_ratio', value=2.0)])
        assert not bad.successful and node.get_parameter('repeated_ratio').value == 0.1
    finally:
        node.destroy_node()
