"""Parse parameter values typed on a command line, like ``ros2 param set`` (no rclpy here).

The text is read as YAML (``true``, ``0.5``, ``3``, ``[1, 2]``, ``sine``); when the
parameter's declared type is known, an integer given for a double is widened (``g 1`` means
1.0), which ``ros2 param set`` refuses with a type error. Anything else that does not match
the declared type is an error naming the parameter and both types.
"""
import math

import yaml

# rcl_interfaces/msg/ParameterType names, by the Python type each holds.
TYPE_NAMES = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}


def parse(name, text, declared=None):
    """Return the Python value of ``text`` for parameter ``name``.

    Parameters
    ----------
    name : str
        The parameter's name (for error messages).
    text : str
        The value as typed.
    declared : str or None
        The declared type name ('bool', 'integer', 'double', 'string', 'double_array',
        ...), or None when unknown.
    """
    try:
        value = yaml.safe_load(text) if text.strip() else text
    except yaml.YAMLError:
        value = text
    if value is None or isinstance(value, (dict,)):
        value = text
    if declared is None:
        return value
    return _coerce(name, value, text, declared)


def _coerce(name, value, text, declared):
    if declared == 'string':
        return text
    if declared == 'double' and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if declared == 'double' and isinstance(value, str) and value.strip().lower() in (
            'nan', '.nan', 'inf', '+inf', '-inf'):
        return float(value.strip().lstrip('.'))
    if declared.endswith('_array'):
        return _coerce_array(name, value, declared)
    if TYPE_NAMES.get(type(value)) != declared:
        raise ValueError(f"parameter '{name}' is {declared}; '{text}' is "
                         f'{TYPE_NAMES.get(type(value), type(value).__name__)}')
    return value


def _coerce_array(name, value, declared):
    element = declared[:-len('_array')]
    if not isinstance(value, list):
        raise ValueError(f"parameter '{name}' is {declared}; give a list like [1, 2]")
    return [_coerce(name, item, str(item), element) for item in value]


def describe(value):
    """Text for ``param get``, in the words ``ros2 param get`` uses."""
    kind = {bool: 'Boolean', int: 'Integer', float: 'Double', str: 'String'}.get(
        type(value), 'Array')
    shown = repr(value) if isinstance(value, float) and not math.isfinite(value) else value
    return f'{kind} value is: {shown}'
