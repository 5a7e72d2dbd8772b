"""``shearpiezo param list|get|set`` as a user runs it: the installed executable, as a
subprocess, against the live graph (separate processes on loopback).

The words are ``ros2 param``'s; every failure is one line on stderr and exit status 1.
"""
import math
import os
import subprocess
import sys

import pytest

from harness.graph import RIG_NODES, start_graph
from harness.processes import ProcessGroup, wait_until
from shearpiezo_ros import model_defaults, ppf as ppf_core, topics
from shearpiezo_ros.param_client import ParameterClient

SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')
PPF = '/ppf_controller'
# A low control rate in real time (not lockstep, which runs as fast as the loop answers and
# would keep two cores busy through every discovery wait of the module): a loaded machine
# keeps up, so requests do not queue behind samples.
RATE_HZ = 200.0


@pytest.fixture(scope='module')
def graph(tmp_path_factory, module_probe):
    """The whole graph, shared by this module's tests (each leaves the values it found)."""
    group = ProcessGroup(tmp_path_factory.mktemp('param_cli'))
    try:
        rate = {'sample_rate_hz': RATE_HZ}
        start_graph(group, module_probe, sim={**rate, 'lockstep': False},
                    rig={name: rate for name in RIG_NODES})
        yield group
    finally:
        group.stop_all()


@pytest.fixture(scope='module')
def ppf(graph):
    """A client in this process (its own context, spun while it waits), to read what the
    CLI did without the CLI."""
    with ParameterClient(PPF, timeout_s=20.0) as client:
        yield client


def param(*args, timeout_s=30):
    """Run ``shearpiezo param *args --timeout timeout_s``; never a traceback, whatever the
    outcome. (The long wait is for a loaded machine; a node found answers at once.)"""
    done = subprocess.run([SHEARPIEZO, 'param', *args, '--timeout', str(timeout_s)],
                          capture_output=True, text=True, timeout=timeout_s + 60)
    assert 'Traceback' not in done.stderr, done.stderr
    return done


def assert_failed(done, line):
    """Exit status 1, nothing on stdout, exactly ``line`` on stderr."""
    assert (done.returncode, done.stdout, done.stderr) == (1, '', line + '\n')


def test_list_prints_the_names_as_ros2_param_list_does(ppf):
    done = param('list', PPF)
    assert (done.returncode, done.stderr) == (0, '')
    assert done.stdout.splitlines() == [f'  {name}' for name in ppf.list()]
    assert {'  gain', '  damping', '  frequency_hz', '  h0'} <= set(done.stdout.splitlines())


@pytest.mark.parametrize('name, label', [('gain', 'Double value is:'),
                                         ('enabled', 'Boolean value is:'),
                                         ('state_decimation', 'Integer value is:'),
                                         ('model_file', 'String value is:')])
def test_get_prints_the_type_and_value_as_ros2_param_get_does(ppf, name, label):
    done = param('get', 'ppf_controller', name)  # the leading '/' is optional
    assert (done.returncode, done.stdout, done.stderr) == (0, f'{label} {ppf.get(name)}\n', '')


def test_set_accepted_changes_the_value(ppf):
    before = ppf.get('gain')
    try:
        done = param('set', PPF, 'gain', '0.45')
        assert (done.returncode, done.stdout, done.stderr) == (0, 'Set parameter successful\n', '')
        assert ppf.get('gain') == 0.45
        assert param('get', PPF, 'gain').stdout == 'Double value is: 0.45\n'
    finally:
        ppf.set('gain', before)


@pytest.mark.parametrize('text', ['1e9', '1.0e9'])
def test_an_exponent_without_dot_or_sign_is_a_number(ppf, text):
    # Refused for the Nyquist frequency, not for its type: the text was read as a number.
    assert_failed(param('set', PPF, 'frequency_hz', text), 'Setting parameter failed: '
                  f'frequency_hz must be below the Nyquist frequency {RATE_HZ / 2} Hz, '
                  'got 1000000000.0')


@pytest.mark.parametrize('name, text', [('gain', '1.0'), ('gain', '1.2'), ('damping', '0'),
                                        ('damping', '-1'), ('frequency_hz', 'nan'),
                                        ('frequency_hz', '-5'), ('h0', 'inf'),
                                        ('state_decimation', '0')])
def test_set_refused_prints_the_reason_naming_the_parameter_and_changes_nothing(ppf, name, text):
    before = ppf.get(name)
    done = param('set', PPF, name, text)
    assert done.returncode == 1 and done.stdout == '' and done.stderr.count('\n') == 1
    assert done.stderr.startswith('Setting parameter failed: ') and name in done.stderr
    assert ppf.get(name) == before


def test_set_of_an_undeclared_parameter_names_it(graph):
    assert_failed(param('set', PPF, 'no_such_gain', '0.1'), "Setting parameter failed: "
                  "parameter 'no_such_gain' is not declared on /ppf_controller")


def test_set_of_a_read_only_parameter_is_refused(ppf):
    assert_failed(param('set', PPF, 'output_limit_v', '100'),
                  'Setting parameter failed: Trying to set a read-only parameter: output_limit_v.')
    assert ppf.get('output_limit_v') == 200.0


def test_set_of_a_value_of_the_wrong_type_names_the_parameter(graph):
    assert_failed(param('set', PPF, 'gain', 'abc'),
                  "Setting parameter failed: parameter 'gain' is double; 'abc' is string")
    assert_failed(param('set', PPF, 'enabled', '1'),
                  "Setting parameter failed: parameter 'enabled' is bool; '1' is integer")


def test_get_of_an_undeclared_parameter_is_one_line(graph):
    assert_failed(param('get', PPF, 'no_such_gain'),
                  "Parameter not set: /ppf_controller has no parameter 'no_such_gain'")


@pytest.mark.parametrize('argv', [('list', '/no_such_node'), ('get', '/no_such_node', 'gain'),
                                  ('set', '/no_such_node', 'gain', '0.5')])
def test_an_absent_node_is_one_line_and_exit_status_1(graph, argv):
    assert_failed(param(*argv, timeout_s=1), 'Node not found: /no_such_node (waited 1 s)')


def test_an_invalid_node_name_is_a_usage_error(graph):
    done = param('get', 'ppf controller', 'gain')
    assert (done.returncode, done.stdout) == (2, '') and done.stderr.count('\n') == 1
    assert "'ppf controller' is not a node name" in done.stderr


@pytest.mark.parametrize('name, index', [('frequency_hz', 0), ('h0', 1)])
def test_zero_at_runtime_takes_the_models_value_and_get_shows_it(ppf, probe_node, name, index):
    model_value = model_defaults.first_mode_and_h0('beam_model.npz')[index]
    before = ppf.get(name)
    in_force = {}
    sub = probe_node.create_subscription(
        topics.DIAGNOSTICS.type, topics.DIAGNOSTICS.name,
        lambda array: in_force.update({s.name: {kv.key: kv.value for kv in s.values}
                                       for s in array.status}), topics.DIAGNOSTICS.qos)
    try:
        assert param('set', PPF, name, str(0.9 * model_value)).returncode == 0
        assert ppf.get(name) == 0.9 * model_value
        done = param('set', PPF, name, '0')
        assert (done.returncode, done.stdout) == (0, 'Set parameter successful\n'), done.stderr
        assert param('get', PPF, name).stdout == f'Double value is: {model_value}\n'
        # ... and the controller runs with it (its diagnostics report the tuning in force)
        wait_until(lambda: float(in_force.get(PPF, {}).get(name, 'nan')) == model_value, 10.0,
                   what=f'{name} = {model_value} in the diagnostics of {PPF}')
    finally:
        probe_node.destroy_subscription(sub)
        ppf.set(name, before)


def test_an_h0_far_from_the_models_is_refused_naming_the_range(ppf):
    """h0 = 1e9 would scale the command by 1e-14 and PPF would stop acting, silently."""
    model_h0 = model_defaults.first_mode_and_h0('beam_model.npz')[1]
    low, high = ppf_core.h0_range(model_h0)
    before = ppf.get('h0')
    for text in ('1e9', str(-model_h0), str(low * 1.001), str(high * 0.999)):
        done = param('set', PPF, 'h0', text)
        assert done.returncode == 1 and done.stderr.startswith(
            f'Setting parameter failed: h0 = {float(text)!r} V/V is outside '
            f'[{low:.6g}, {high:.6g}]'), done.stderr
        assert ppf.get('h0') == before
    try:
        for edge in (low, high):
            assert param('set', PPF, 'h0', repr(edge)).returncode == 0
            assert ppf.get('h0') == edge
    finally:
        ppf.set('h0', before)


@pytest.mark.parametrize('node, name', [(PPF, 'gain'), (PPF, 'damping'),
                                        ('/actuator_driver', 'voltage_limit_v'),
                                        ('/actuator_driver', 'slew_rate_v_per_s')])
def test_the_declared_range_is_what_set_accepts(graph, node, name):
    """Both ends of the descriptor's range are accepted, the next doubles outside refused
    (a range that says Max 1.0 where 1.0 is refused misleads every tool that reads it)."""
    from rcl_interfaces.srv import DescribeParameters
    with ParameterClient(node, timeout_s=20.0) as client:
        described = client._call(DescribeParameters, 'describe_parameters',
                                 DescribeParameters.Request(names=[name])).descriptors[0]
        ends = described.floating_point_range[0]
        before = client.get(name)
        try:
            for inside, outside in ((ends.from_value, -math.inf), (ends.to_value, math.inf)):
                assert client.set(name, inside) == (True, '')
                refused, reason = client.set(name, math.nextafter(inside, outside))
                assert not refused and name in reason, reason
        finally:
            client.set(name, before)
