"""Tests of shearpiezo_ros.param_values: parameter values typed on a command line."""
import math

import pytest
from hypothesis import given, strategies as st

from shearpiezo_ros import param_values
from shearpiezo_ros.param_values import INT64, TYPE_NAMES, describe, parse

SCALARS = ('bool', 'integer', 'double', 'string')
DECLARED = SCALARS + tuple(f'{t}_array' for t in SCALARS)
PYTHON_TYPE = {name: kind for kind, name in TYPE_NAMES.items()}


@pytest.mark.parametrize('text, value', [('1e9', 1e9), ('1.0e9', 1e9), ('-2E-3', -2e-3),
                                         ('.5e3', 500.0), ('1.5e+3', 1500.0), ('3', 3.0),
                                         ('0.25', 0.25), ('1e400', math.inf)])
def test_exponent_numbers_are_doubles_where_yaml_1_1_reads_strings(text, value):
    assert parse('voltage_limit_v', text, 'double') == value
    assert parse('voltage_limit_v', text) == value  # also with the type unknown


def test_an_integer_is_widened_for_a_double_but_not_the_other_way():
    assert parse('gain', '1', 'double') == 1.0 and type(parse('gain', '1', 'double')) is float
    with pytest.raises(ValueError, match="parameter 'state_decimation' is integer; '1e3' is double"):
        parse('state_decimation', '1e3', 'integer')


@pytest.mark.parametrize('text', ['nan', 'NaN', '.nan', 'inf', '-inf', '+inf', '.inf', '-.inf'])
def test_non_finite_words_are_doubles(text):
    value = parse('frequency_hz', text, 'double')
    assert isinstance(value, float) and not math.isfinite(value)


@pytest.mark.parametrize('name, text, declared, message', [
    ('gain', 'abc', 'double', "parameter 'gain' is double; 'abc' is string"),
    ('enabled', '1', 'bool', "parameter 'enabled' is bool; '1' is integer"),
    ('seed', '9' * 20, 'integer', "parameter 'seed' is integer; '" + '9' * 20
     + "' is outside the 64-bit integer range"),
    ('gain', '1' + '0' * 400, 'double', 'is outside the range of a double'),
    ('gain', '~', 'double', "'~' is null"),
    ('gain', '{a: 1}', 'double', "'{a: 1}' is a mapping"),
    ('gains', '[1, a]', 'double_array', "'[1, a]' is a list whose element 'a' is string"),
    ('gains', '3', 'double_array', "parameter 'gains' is double_array; '3' is integer; give a list"),
    ('gain', '[' * 3000, 'double', "parameter 'gain' is double;"),  # too deep for YAML
])
def test_a_bad_value_is_one_line_naming_the_parameter(name, text, declared, message):
    with pytest.raises(ValueError) as error:
        parse(name, text, declared)
    assert message in str(error.value) and '\n' not in str(error.value)


def test_arrays_take_their_element_type():
    assert parse('gains', '[1, 2.5]', 'double_array') == [1.0, 2.5]
    assert parse('names', '[a, 1]', 'string_array') == ['a', '1']
    assert parse('flags', '[true, false]', 'bool_array') == [True, False]
    assert parse('counts', '[]', 'integer_array') == []


def test_a_string_parameter_takes_the_text_as_typed():
    assert parse('mode', '1e9', 'string') == '1e9'
    assert parse('mode', 'sine', 'string') == 'sine'


def test_an_unknown_type_gives_the_text_when_it_is_no_parameter_value():
    assert parse('x', '2020-01-01') == '2020-01-01'
    assert parse('x', '[1, a]') == '[1, a]'  # a mixed list is no ParameterValue
    assert parse('x', 'true') is True


@pytest.mark.parametrize('type_name, value, text', [
    ('double', 0.5, 'Double value is: 0.5'), ('integer', 20, 'Integer value is: 20'),
    ('bool', True, 'Boolean value is: True'), ('string', 'sine', 'String value is: sine'),
    ('double_array', [1.0, 2.0], 'Double values are: [1.0, 2.0]'),
    ('string_array', ['a'], "String values are: ['a']")])
def test_describe_uses_the_words_of_ros2_param_get(type_name, value, text):
    assert describe(type_name, value) == text


# ------------------------------------------------------------------ properties
names = st.text(min_size=1, max_size=20)
texts = st.one_of(st.text(max_size=40),
                  st.from_regex(r'\A[-+]?[0-9_.]{0,8}([eE][-+]?[0-9]{1,4})?\Z'),
                  st.sampled_from(['[1, 2]', '[a, 1]', '[[1]]', '{a: 1}', 'null', '~', 'yes',
                                   '.nan', '-.inf', '0x1f', '1:30', '!!binary aGk=',
                                   '!!python/object:os.system', '2020-01-01', '"', '[', '&a']))


def _has_type(value, declared):
    if declared.endswith('_array'):
        element = PYTHON_TYPE[declared[:-len('_array')]]
        return isinstance(value, list) and all(type(v) is element for v in value)
    return type(value) is PYTHON_TYPE[declared]


@given(names, texts, st.sampled_from(DECLARED))
def test_any_text_gives_the_declared_type_or_one_line_naming_the_parameter(name, text, declared):
    try:
        value = parse(name, text, declared)
    except ValueError as error:
        message = str(error)
        assert message.startswith(f'parameter {name!r} is {declared}; ') and '\n' not in message
        return
    assert _has_type(value, declared)
    if declared == 'integer':
        assert INT64[0] <= value <= INT64[1]


@given(names, texts)
def test_any_text_of_unknown_type_gives_a_parameter_value(name, text):
    value = parse(name, text)
    kinds = {type(v) for v in value} if isinstance(value, list) else {type(value)}
    assert len(kinds) == 1 and kinds <= set(TYPE_NAMES)


@given(st.floats(allow_nan=False))
def test_every_double_survives_its_text_forms(x):
    for text in (repr(x), f'{x:e}', f'{x:E}', str(x)):
        assert parse('h0', text, 'double') == float(text)


@given(st.integers(*INT64))
def test_every_int64_survives_its_text(i):
    assert parse('seed', str(i), 'integer') == i
    assert parse('gain', str(i), 'double') == float(i)


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@given(finite, finite, st.booleans(), st.booleans(), finite)
def test_the_declared_range_of_bounds_holds_exactly_the_allowed_values(a, b, low_open, high_open,
                                                                     value):
    low, high = sorted((a, b))
    bounds = param_values.Bounds(low, high, low_open, high_open)
    from_value, to_value = bounds.declared()
    if from_value <= to_value:  # else nothing is allowed (an open end on an empty range)
        assert from_value in bounds and to_value in bounds
    assert (value in bounds) == (from_value <= value <= to_value)


def test_bounds_show_their_open_ends():
    assert str(param_values.Bounds(0.0, 1.0, high_open=True)) == '[0.0, 1.0)'
    assert str(param_values.Bounds(0.0, 10.0, low_open=True)) == '(0.0, 10.0]'
