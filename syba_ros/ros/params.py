"""
ROS parameters generated from the core's self-describing config dataclasses.

One declaration per ``setting(...)`` field, so `ros2 param describe` shows what the docs show.
See docs/ros_interface.md, "Parameters".
"""
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)

from ..core.config import check, describe_settings, RENAMED, renamed_to

_SCALAR_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
                 float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}
_ARRAY_TYPES = {bool: ParameterType.PARAMETER_BOOL_ARRAY,
                int: ParameterType.PARAMETER_INTEGER_ARRAY,
                float: ParameterType.PARAMETER_DOUBLE_ARRAY,
                str: ParameterType.PARAMETER_STRING_ARRAY}


def parameter_type(default) -> int:
    if isinstance(default, tuple):
        if not default:
            raise ValueError('a tuple setting needs a non-empty default to give its type')
        return _ARRAY_TYPES[type(default[0])]
    return _SCALAR_TYPES[type(default)]


def constraints_text(low, high, choices) -> str:
    """Return the valid values in words (also for docs)."""
    if choices is not None:
        return 'one of: ' + ', '.join(map(str, choices))
    if low is not None and high is not None:
        return f'{low} .. {high}'
    if low is not None:
        return f'>= {low}'
    if high is not None:
        return f'<= {high}'
    return ''


def descriptor(name, default, description, low=None, high=None, choices=None):
    """Return a ParameterDescriptor with the range ROS checks itself when both ends are known."""
    kind = parameter_type(default)
    desc = ParameterDescriptor(name=name, type=kind, description=description,
                               additional_constraints=constraints_text(low, high, choices))
    scalar = default[0] if isinstance(default, tuple) else default
    if low is not None and high is not None and not isinstance(scalar, bool):
        if isinstance(scalar, int):
            desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        elif isinstance(scalar, float):
            desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                            to_value=float(high), step=0.0)]
    return desc


def _python_value(value, default):
    return tuple(value) if isinstance(default, tuple) else value


def _build(config_class, values):
    config = config_class(**values)
    validate = getattr(config, 'validate', None)
    return validate() or config if validate else check(config)


def _warn_unknown_overrides(node):
    """
    Warn once about the params file or -p values for parameters the node does not have.

    rclpy ignores them without a word: a misspelt name then leaves its default in force unseen.
    (rclpy keeps the overrides only in Node._parameter_overrides.) ``qos_overrides.*`` are
    among them: no topic of these nodes takes QoS overrides (their QoS is fixed, see
    docs/ros_interface.md). A parameter that was renamed (``core.config.RENAMED``) is named
    with its successor, so an older params file says what to change.
    """
    unknown = sorted(name for name in getattr(node, '_parameter_overrides', {})
                     if not node.has_parameter(name))
    if unknown:
        qos = ' (the QoS of its topics is fixed)' if any(
            name.startswith('qos_overrides.') for name in unknown) else ''
        renamed = ''.join(f'; {name} is now {renamed_to(name)}' for name in unknown
                          if name in RENAMED)
        node.get_logger().warning(f'ignoring parameters {node.get_name()} does not have: '
                                  f'{", ".join(unknown)} (misspelt? its parameters are in '
                                  f'config/{node.get_name()}.yaml){qos}{renamed}')


class ConfigParameters:
    """
    The parameters of one node: several config dataclasses, each under an optional prefix.

    ``groups`` is a sequence of ``(prefix, ConfigClass)``; prefix '' puts the fields at the top
    level, 'depth' makes them 'depth.<field>'. ``self[ConfigClass]`` is the current config.
    Each field is declared with its description and range (or choices) in the
    ParameterDescriptor. A set request builds the candidate configs and runs their
    ``validate()``; a ValueError rejects the whole request with its text as the reason.
    Accepted values reach the node through ``on_change(self)``.
    """

    def __init__(self, node, groups, on_change=None):
        self.node = node
        self.groups = [(prefix, cls) for prefix, cls in groups]
        self.on_change = on_change
        self._names = {}  # parameter name -> (config class, field name, default)
        for prefix, cls in self.groups:
            for name, default, description, low, high, choices in describe_settings(cls):
                full = f'{prefix}.{name}' if prefix else name
                if full in self._names:
                    raise ValueError(f'parameter {full} is declared twice')
                self._names[full] = (cls, name, default)
                node.declare_parameter(full, list(default) if isinstance(default, tuple)
                                       else default,
                                       descriptor(full, default, description, low, high, choices))
        self.configs = self._configs({})  # raises ValueError on invalid startup values
        _warn_unknown_overrides(node)
        node.add_on_set_parameters_callback(self._check_request)
        node.add_post_set_parameters_callback(self._apply)

    def __getitem__(self, config_class):
        return self.configs[config_class]

    def _configs(self, overrides):
        values = {cls: {} for _, cls in self.groups}
        for full, (cls, name, default) in self._names.items():
            value = overrides[full] if full in overrides else self.node.get_parameter(full).value
            values[cls][name] = _python_value(value, default)
        return {cls: _build(cls, fields) for cls, fields in values.items()}

    def _check_request(self, parameters):
        overrides = {p.name: p.value for p in parameters if p.name in self._names}
        if not overrides:
            return SetParametersResult(successful=True)
        try:
            self._configs(overrides)
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply(self, parameters):
        if not any(p.name in self._names for p in parameters):
            return
        self.configs = self._configs({})
        changed = ', '.join(f'{p.name}={_python_value(p.value, self._names[p.name][2])}'
                            for p in parameters if p.name in self._names)  # not array('d', ...)
        self.node.get_logger().info(f'parameters updated: {changed}')
        if self.on_change is not None:
            self.on_change(self)
