"""
Configuration fields that describe themselves: one source for defaults, ranges and help.

Every tunable of the core is a dataclass field made with ``setting(...)``, whose metadata
``check``, the ROS parameter descriptors and the docs tables all read.
See docs/ros_interface.md, "Parameters".
"""
import dataclasses
import math


# settings that were renamed: (the node that has the successor, its name, what it is), so an
# older params file or command line says what to change
RENAMED = {'max_width': ('feature_matcher', 'max_pixels',
                         'a pixel count (518400 = 960x540; 0 = the size of the frames)')}


def renamed_to(name: str) -> str:
    """Return what took the place of a renamed setting ``name``, in words."""
    node, successor, what = RENAMED[name]
    return f"{node}'s {successor}, {what}"


def setting(default, description, low=None, high=None, choices=None):
    """
    Return a dataclass field with its description and valid values.

    Its metadata (a description, an inclusive range or a list of choices) serves three readers:
    ``check(config)`` validates values with a one-line reason, the ROS layer turns it into
    parameter descriptors, and the docs tables are written from it. Cross-field rules stay in
    each config's ``validate()``. Lists become tuples.
    """
    if isinstance(default, list):
        default = tuple(default)
    metadata = {'description': description, 'low': low, 'high': high, 'choices': choices}
    return dataclasses.field(default=default, metadata=metadata)


def describe_settings(config_class):
    """(name, default, description, low, high, choices) for every field of a config class."""
    rows = []
    for f in dataclasses.fields(config_class):
        m = f.metadata
        rows.append((f.name, f.default, m.get('description', ''), m.get('low'), m.get('high'),
                     m.get('choices')))
    return rows


def _check_value(name, value, low, high, choices):
    values = value if isinstance(value, (tuple, list)) else (value,)
    for item in values:
        if isinstance(item, float) and not math.isfinite(item):
            raise ValueError(f'{name} must be finite, got {item}')
        if choices is not None and item not in choices:
            raise ValueError(f'{name} must be one of {", ".join(map(str, choices))}, got {item!r}')
        if low is not None and item < low:
            raise ValueError(f'{name} must be >= {low}, got {item}')
        if high is not None and item > high:
            raise ValueError(f'{name} must be <= {high}, got {item}')


def check(config):
    """Raise ValueError naming the first field whose value is out of its range or choices."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        expected = type(f.default)
        if expected is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if expected in (int, float, bool, str) and type(value) is not expected:
            raise ValueError(f'{f.name} must be {expected.__name__}, got {type(value).__name__} '
                             f'{value!r}')
        _check_value(f.name, value, f.metadata.get('low'), f.metadata.get('high'),
                     f.metadata.get('choices'))
    return config


def part_of(config, config_class):
    """
    Return the ``config_class`` made of a flat config's values for that class's fields.

    The flat configs of the pipelines inherit the configs of their stages.
    """
    names = [f.name for f in dataclasses.fields(config_class)]
    return config_class(**{name: getattr(config, name) for name in names})
