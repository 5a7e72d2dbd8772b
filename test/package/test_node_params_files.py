"""What a node started from the installed executable (what ``ros2 run`` runs) does with its
params file: a misspelt name is reported, an integer for a double is the number it is, a
wrong type or range is one line naming node, parameter, value and range; `graph up` refuses
what the nodes would ignore. One line, exit status 2, never a traceback."""
import os
import subprocess
import sys
import time

import pytest

from harness.graph import NO_LOOK
from harness.processes import executable, wait_until
from shearpiezo_ros import paths
from shearpiezo_ros.param_client import ParameterClient

SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')
START_TIMEOUT_S = 120.0


def params_file(tmp_path, node, **params):
    lines = [f'{node}:', '  ros__parameters:'] + [f'    {k}: {v}' for k, v in params.items()]
    path = tmp_path / 'params.yaml'
    path.write_text('\n'.join(lines) + '\n')
    return str(path)


def run_node(name, *args, timeout=START_TIMEOUT_S, cwd=None):
    return subprocess.run([str(executable(name)), *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def assert_one_line(run, *words):
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in run.stderr, run.stderr
    for word in words:
        assert word in lines[0], lines[0]


@pytest.mark.parametrize('node, params, words', [
    ('ppf_controller', {'gain': 1.5}, ("'gain'", '1.5', '[0.0, 1.0)')),
    ('actuator_driver', {'voltage_limit_v': 400}, ("'voltage_limit_v'", '400', '(0.0, 320.0]')),
    ('ppf_controller', {'gain': 'high'}, ("'gain'", 'double', "'high'")),
    ('tip_laser', {'seed': 1.5}, ("'seed'", 'integer', '1.5')),
    ('sim_node', {'lockstep': 'maybe'}, ("'lockstep'", 'bool', "'maybe'")),
])
def test_a_wrong_value_is_one_line_naming_node_parameter_and_range(tmp_path, node, params, words):
    run = run_node(node, '--ros-args', '--params-file', params_file(tmp_path, node, **params))
    assert_one_line(run, f'{node}: error:', *words)


def test_a_clear_start_up_failure_of_the_core_is_one_line(tmp_path):
    run = run_node('sim_node', '--ros-args', '--params-file',
                   params_file(tmp_path, 'sim_node', model_file='/no/such/model.npz'))
    assert_one_line(run, 'sim_node: error:', 'model.npz')


def test_a_file_that_is_not_yaml_is_one_line(tmp_path):
    path = tmp_path / 'params.yaml'
    path.write_text('ppf_controller: [1\n')
    assert_one_line(run_node('ppf_controller', '--ros-args', '--params-file', str(path)),
                    'ppf_controller: error:', 'not YAML')


@pytest.mark.parametrize('params, words', [
    (('ppf_controller', {'gian': 0.5}), ("'gian'", "did you mean 'gain'")),
    (('ppf_controler', {'gain': 0.5}), ("'ppf_controler'", "did you mean 'ppf_controller'")),
])
def test_strict_refuses_what_the_node_would_ignore(tmp_path, params, words):
    node, entries = params
    run = run_node('ppf_controller', '--strict', '--ros-args', '--params-file',
                   params_file(tmp_path, node, **entries))
    assert_one_line(run, 'ppf_controller: error:', *words)


def test_without_strict_a_misspelt_parameter_is_a_warning_and_the_node_runs(
        tmp_path, processes, probe_node):
    proc = processes.start('ppf_controller', '--ros-args', '--params-file',
                           params_file(tmp_path, 'ppf_controller', gian=0.5, damping=0.4))
    with ParameterClient('ppf_controller', timeout_s=START_TIMEOUT_S, node=probe_node) as client:
        assert client.get('damping') == 0.4
    log = processes.log(proc)
    assert "ppf_controller: warning: params file" in log and "'gian'" in log, log
    assert processes.stop(proc) == 0


def test_an_integer_for_a_double_is_the_number_it_is(tmp_path, processes, probe_node):
    path = tmp_path / 'params.yaml'
    path.write_text('actuator_driver:\n  ros__parameters:\n    voltage_limit_v: 150\n'
                    'ppf_controller:\n  ros__parameters:\n    gain: 0\n    damping: 1\n')
    procs = [processes.start(name, '--strict', '--ros-args', '--params-file', str(path))
             for name in ('actuator_driver', 'ppf_controller')]
    with ParameterClient('actuator_driver', timeout_s=START_TIMEOUT_S, node=probe_node) as c:
        assert c.get('voltage_limit_v') == 150.0 and isinstance(c.get('voltage_limit_v'), float)
    with ParameterClient('ppf_controller', timeout_s=START_TIMEOUT_S, node=probe_node) as c:
        assert (c.get('gain'), c.get('damping')) == (0.0, 1.0)
    for proc in procs:
        assert processes.stop(proc) == 0, processes.log(proc)


def test_graph_up_refuses_a_misspelt_parameter_and_stops_every_node(tmp_path):
    config = params_file(tmp_path, 'ppf_controller', gian=0.5)
    started = time.monotonic()
    run = subprocess.run([SHEARPIEZO, 'graph', 'up', *NO_LOOK, '--config', config],
                         capture_output=True, text=True, timeout=START_TIMEOUT_S)
    print(f'graph up refused a misspelt parameter in {time.monotonic() - started:.1f} s')
    assert run.returncode == 2  # as the composed graph and the node alone
    assert 'Traceback' not in run.stderr, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr  # the node's reason only
    assert lines[0].startswith('ppf_controller: error:') and "'gian'" in lines[0]
    wait_until(lambda: not any(config in cmdline for cmdline in _cmdlines()), 5.0,
               what='no node of the refused graph left')


def _cmdlines():
    for pid in os.listdir('/proc'):
        if pid.isdigit():
            try:
                with open(f'/proc/{pid}/cmdline', 'rb') as stream:
                    yield stream.read().decode(errors='replace')
            except OSError:
                continue


def test_setting_an_undeclared_parameter_is_refused_with_its_name():
    """What `ros2 param set` prints: the parameter service passes the node's reason on."""
    import rclpy
    from rclpy.parameter import Parameter

    from shearpiezo_ros.nodes.tip_laser import TipLaser
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = TipLaser(context=context)
        result = node.set_parameters_atomically([Parameter('gian', value=0.5)])
        assert not result.successful
        assert result.reason == "parameter 'gian' is not declared on /tip_laser"
        node.destroy_node()
    finally:
        context.try_shutdown()


DUPLICATE_GAIN = 'ppf_controller:\n  ros__parameters:\n    gain: 0.1\n    gain: 0.5\n'


def test_a_parameter_given_twice_stops_the_node_in_one_line(tmp_path):
    path = tmp_path / 'params.yaml'
    path.write_text(DUPLICATE_GAIN)
    run = run_node('ppf_controller', '--ros-args', '--params-file', str(path))
    assert_one_line(run, 'ppf_controller: error:', str(path), "'ppf_controller'", "'gain'",
                    'twice', 'lines 3 and 4')


def test_graph_up_refuses_a_section_given_twice_before_it_starts_a_node(tmp_path):
    config = tmp_path / 'params.yaml'
    config.write_text(DUPLICATE_GAIN.replace('    gain: 0.5\n', '')
                      + 'ppf_controller:\n  ros__parameters:\n    damping: 0.5\n')
    run = subprocess.run([SHEARPIEZO, 'graph', 'up', '--config', str(config)],
                         capture_output=True, text=True, timeout=START_TIMEOUT_S)
    assert run.returncode == 2 and 'Traceback' not in run.stderr, run.stderr
    assert run.stderr.splitlines() == [
        f"shearpiezo graph: error: params file {config}: section 'ppf_controller' is given "
        'twice (lines 1 and 4); give it once'], run.stderr


@pytest.mark.parametrize('content', ['', 'random', 'truncated', 'directory'])
def test_a_bad_model_file_is_one_line_naming_it_and_its_fault(tmp_path, content):
    """What sim_node says of the same file, and not a word about frequency_hz or h0."""
    path = tmp_path / 'model.npz'
    if content == 'directory':
        path.mkdir()
    else:
        whole = (paths.config_path('beam_model.npz')).read_bytes()
        path.write_bytes({'': b'', 'random': bytes(range(256)) * 4,
                          'truncated': whole[:len(whole) // 2]}[content])
    faults = []
    for node in ('ppf_controller', 'sim_node'):
        run = run_node(node, '--ros-args', '-p', f'model_file:={path}')
        assert_one_line(run, f'{node}: error:', str(path))
        faults.append(run.stderr.split(f'{node}: error: ', 1)[1])
    assert faults[0] == faults[1]
    assert 'frequency_hz' not in faults[0] and 'h0' not in faults[0]


@pytest.mark.parametrize('args', [['--frob'], ['-x'], ['extra'], ['--ros-args', '--', '--frob'],
                                  ['--strict', '--strict=yes']])
def test_an_unknown_option_is_refused_in_one_line(args):
    run = run_node('ppf_controller', *args, timeout=60)
    assert_one_line(run, 'ppf_controller: error:', repr(args[-1]), '--strict', '--ros-args')


@pytest.mark.parametrize('node', ['sim_node', 'actuator_driver', 'sensor_acquisition',
                                  'tip_laser', 'bag_recorder', 'bag_player'])
def test_every_node_refuses_an_unknown_option(node, tmp_path):
    """Before it does anything (a recorder that ran would leave a bag in its directory)."""
    assert_one_line(run_node(node, '--frob', timeout=60, cwd=tmp_path), f'{node}: error:',
                    "'--frob'")
    assert list(tmp_path.iterdir()) == []


def test_help_prints_the_usage_and_starts_nothing(tmp_path):
    run = run_node('bag_recorder', '--help', timeout=60, cwd=tmp_path)
    assert (run.returncode, run.stderr) == (0, '')
    assert run.stdout.startswith('usage: bag_recorder [--strict] [--ros-args')
    assert list(tmp_path.iterdir()) == []
