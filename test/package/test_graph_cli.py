"""`shearpiezo graph up` and `shearpiezo demo` on the command line: what they accept, what
they refuse (one line, status 2, before anything starts), and that no argument list makes
their parsers raise a traceback."""
import contextlib
import io
import math
import os
import pathlib
import signal
import subprocess
import sys

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.graph import NO_LOOK
from harness.processes import rig_node_children, wait_until
from shearpiezo_ros import paths, signals
from shearpiezo_ros.cli import graph, main

SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')


def shearpiezo(*args, timeout=120, **kwargs):
    return subprocess.run([SHEARPIEZO, *args], capture_output=True, text=True,
                          timeout=timeout, **kwargs)


def assert_one_line_refusal(run, *words):
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert 'Traceback' not in run.stderr
    for word in words:
        assert word in lines[0]


def parse(argv):
    """(namespace or None, exit status or None, stderr) of the real parser."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            return main.build_parser([argv[0]]).parse_args(argv), None, err.getvalue()
        except SystemExit as exit_:
            return None, exit_.code, err.getvalue()


# -- what graph up and demo accept ---------------------------------------------------------
def test_the_simulated_rig_runs_lockstep_by_default():
    config = yaml.safe_load(paths.config_path('sim_rig.yaml').read_text())
    assert config['sim_node']['ros__parameters']['lockstep'] is True
    args, _, _ = parse(['graph', 'up'])
    assert 'lockstep' not in graph.sim_overrides(args)  # the file's value holds


@pytest.mark.parametrize('flag, lockstep', [('--lockstep', True), ('--realtime', False)])
def test_lockstep_and_realtime_override_the_file(flag, lockstep):
    args, _, _ = parse(['graph', 'up', flag, '--duration', '2'])
    assert graph.sim_overrides(args) == {'duration_s': 2.0, 'lockstep': lockstep}


def test_graph_up_is_strict_about_params_files_unless_told():
    assert parse(['graph', 'up'])[0].strict is True
    assert parse(['graph', 'up', '--no-strict'])[0].strict is False


# -- the parsers never raise a traceback ---------------------------------------------------
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                    st.integers(-10, 10).map(str), st.sampled_from(['', 'x', '1e400', '-0']))
tokens = st.one_of(st.sampled_from(['--duration', '--lockstep', '--realtime', '--composed',
                                    '--no-strict', '--config', '--gain', 'up', '-h', '--']),
                   numbers, st.text(max_size=6))


@settings(max_examples=400, deadline=None)
@given(st.sampled_from([['graph', 'up'], ['graph'], ['demo']]), st.lists(tokens, max_size=6))
def test_no_argument_list_makes_the_parsers_raise(prefix, rest):
    args, status, err = parse(prefix + rest)
    if args is None:
        assert status in (0, 2)
        assert status == 0 or len(err.strip().splitlines()) == 1
        return
    assert math.isfinite(args.duration) and args.duration >= 0
    if prefix == ['demo']:
        assert args.duration > 0 and 0 <= args.gain < 1
    else:
        assert not (args.lockstep and args.realtime)


# -- refusals, as a user sees them ---------------------------------------------------------
@pytest.mark.parametrize('gain', ['1.5', '-1', '1', 'nan', 'x'])
def test_demo_refuses_a_gain_the_controller_refuses(gain):
    assert_one_line_refusal(shearpiezo('demo', '--gain', gain), '--gain')


@pytest.mark.parametrize('duration', ['0', '0.5', '-1', 'inf'])
def test_demo_refuses_a_run_too_short_to_settle(duration):
    run = shearpiezo('demo', '--duration', duration)
    assert_one_line_refusal(run, '--duration')
    assert run.stdout == ''  # refused before the model figures


@pytest.mark.parametrize('duration', ['1e9', '601'])
def test_demo_caps_the_duration_as_the_time_response_does_and_leaves_no_output(
        tmp_path, duration):
    """Found by a new user: --duration 1e9 was accepted, and left an empty out/ behind."""
    run = shearpiezo('demo', '--duration', duration, cwd=tmp_path)
    assert_one_line_refusal(run, '--duration', '600')
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_experiment_leaves_no_empty_directory_behind(tmp_path):
    """The directories `--out a/b` created are removed again when nothing was written."""
    proc = subprocess.Popen([SHEARPIEZO, 'experiment', 'identify', '--model-only', '--out',
                             'a/b'], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    wait_until(lambda: (tmp_path / 'a' / 'b').is_dir() or proc.poll() is not None, 60,
               interval=0.005, what='the output directory created')
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip().splitlines()[-1].endswith('interrupted'), err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('argv, word', [
    (['--duration', 'nan'], '--duration'), (['--duration', '-1'], '--duration'),
    (['--lockstep', '--realtime'], 'not allowed'), (['--config', '/no/such.yaml'], 'no such'),
])
def test_graph_up_refuses_bad_arguments(argv, word):
    assert_one_line_refusal(shearpiezo('graph', 'up', *argv), word)


def test_graph_up_refuses_a_misspelt_node_section_before_starting(tmp_path):
    config = tmp_path / 'f.yaml'
    config.write_text('ppf_controler:\n  ros__parameters:\n    gain: 0.5\n')
    run = shearpiezo('graph', 'up', '--config', str(config))
    assert_one_line_refusal(run, "'ppf_controler'", "did you mean 'ppf_controller'")


def test_graph_up_refuses_a_file_that_is_not_yaml(tmp_path):
    config = tmp_path / 'f.yaml'
    config.write_text('ppf_controller: [1\n')
    assert_one_line_refusal(shearpiezo('graph', 'up', '--config', str(config)), 'not YAML')


def test_composed_graph_refuses_a_parameter_out_of_range_in_one_line(tmp_path):
    config = tmp_path / 'f.yaml'
    config.write_text('ppf_controller:\n  ros__parameters:\n    gain: 1.5\n')
    run = shearpiezo('graph', 'up', '--composed', *NO_LOOK, '--config', str(config))
    assert_one_line_refusal(run, 'ppf_controller', "'gain'", '1.5', '[0.0, 1.0)')


# -- five processes and composed: the same exit status and lines ---------------------------
MODES = {'five processes': (), 'composed': ('--composed',)}


def not_logs(stderr):
    """The lines of stderr that are not the nodes' ROS log."""
    return [line for line in stderr.splitlines() if line and not line.startswith('[')]


def test_a_bad_value_is_one_line_and_status_2_in_both_modes(tmp_path):
    """Found by a new user: five processes said it in two lines and exited 1."""
    config = tmp_path / 'f.yaml'
    config.write_text('ppf_controller:\n  ros__parameters:\n    gain: 1.5\n')
    runs = {mode: shearpiezo('graph', 'up', *flags, *NO_LOOK, '--config', str(config))
            for mode, flags in MODES.items()}
    for run in runs.values():
        assert_one_line_refusal(run, 'ppf_controller', "'gain'", '1.5', '[0.0, 1.0)')
    assert len({run.stderr for run in runs.values()}) == 1, runs


@pytest.mark.parametrize('domain, words', [('abc', ('ROS_DOMAIN_ID', 'integral')),
                                           ('300', ('domainId', '232'))])
def test_a_bad_ros_domain_id_is_one_line_and_status_2_in_both_modes(domain, words):
    """Found by a hostile user: ROS_DOMAIN_ID=abc was rcl's RCLError traceback."""
    env = {**os.environ, 'ROS_DOMAIN_ID': domain}
    for flags in MODES.values():
        assert_one_line_refusal(shearpiezo('graph', 'up', *flags, env=env), *words)


def caught(pid, *signums):
    """The process ``pid`` has handlers for ``signums`` (it is past its imports)."""
    try:
        status = pathlib.Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return False
    mask = int(next(line.split()[1] for line in status.splitlines()
                    if line.startswith('SigCgt:')), 16)
    return all(mask & (1 << (signum - 1)) for signum in signums)


@pytest.mark.parametrize('mode', list(MODES))
def test_interrupting_start_up_is_one_line_and_status_130_in_both_modes(mode):
    """Found by a new user: five processes ended 0 without a word, composed 130."""
    proc = subprocess.Popen([SHEARPIEZO, 'graph', 'up', *MODES[mode]], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    # graph up's own handlers are in place and its nodes started (five processes): from
    # then on it is starting (discovery alone waits 3 s before a node is released)
    nodes = 0 if mode == 'composed' else 5
    wait_until(lambda: caught(proc.pid, signal.SIGTERM, signal.SIGHUP)
               and len(rig_node_children(proc.pid)) == nodes, 60, interval=0.005,
               what='graph up past its imports, its nodes started')
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert (proc.returncode, not_logs(err)) == (130, ['shearpiezo graph: interrupted']), err


def test_no_strict_warns_once_in_both_modes(tmp_path):
    config = yaml.safe_load(paths.config_path('sim_rig.yaml').read_text())
    config['ppf_controler'] = {'ros__parameters': {'gain': 0.5}}
    config['ppf_controller']['ros__parameters']['gian'] = 0.5
    path = tmp_path / 'f.yaml'
    path.write_text(yaml.safe_dump(config))
    warnings = {}
    for mode, flags in MODES.items():
        run = shearpiezo('graph', 'up', *flags, *NO_LOOK, '--no-strict', '--duration', '0.05',
                         '--config', str(path), timeout=300)
        assert run.returncode == 0, run.stderr
        warnings[mode] = sorted(not_logs(run.stderr))
    assert warnings['five processes'] == warnings['composed']
    assert len(warnings['composed']) == 2, warnings
    assert warnings['composed'][0].startswith('ppf_controller: warning: ') and \
        "has no parameter 'gian'" in warnings['composed'][0]
    assert warnings['composed'][1].startswith('shearpiezo graph: warning: ') and \
        "section 'ppf_controler'" in warnings['composed'][1]


# -- discovery stays on this machine -------------------------------------------------------
def test_discovery_defaults_to_localhost_unless_the_user_chose():
    environ = {}
    signals.keep_discovery_local(environ)
    assert environ == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    for chosen in ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}, {'ROS_LOCALHOST_ONLY': '0'}):
        environ = dict(chosen)
        signals.keep_discovery_local(environ)
        assert environ == chosen
