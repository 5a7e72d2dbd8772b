"""Tests of shearpiezo_ros.param_client without a graph: node names and request building."""
import pytest
from hypothesis import given, strategies as st

from shearpiezo_ros.param_client import _TYPE_NAMES, _parameter_message, absolute_node_name


@pytest.mark.parametrize('given_name, full', [('ppf_controller', '/ppf_controller'),
                                              ('/ppf_controller', '/ppf_controller'),
                                              ('/rig/ppf_controller', '/rig/ppf_controller')])
def test_node_names_are_made_absolute(given_name, full):
    assert absolute_node_name(given_name) == full


@given(st.text(max_size=30))
def test_any_node_name_is_a_ros_name_or_one_line_naming_it(name):
    try:
        full = absolute_node_name(name)
    except ValueError as error:
        assert str(error).startswith(f'{name!r} is not a node name (') and '\n' not in str(error)
    else:
        assert full.startswith('/') and full.rstrip('/').endswith(name.strip('/'))


def test_the_request_carries_the_declared_type():
    message = _parameter_message('gain', '1', 'double')
    assert message.value.type == next(k for k, v in _TYPE_NAMES.items() if v == 'double')
    assert message.value.double_value == 1.0
    assert list(_parameter_message('gains', '[]', 'double_array').value.double_array_value) == []


@given(st.text(min_size=1, max_size=20), st.text(max_size=40),
       st.sampled_from(sorted(set(_TYPE_NAMES.values())) + ['not set']))
def test_any_text_gives_a_request_or_one_line_naming_the_parameter(name, text, declared):
    try:
        message = _parameter_message(name, text, declared)
    except ValueError as error:
        assert str(error).startswith(f'parameter {name!r} is ') and '\n' not in str(error)
    else:
        assert message.name == name
