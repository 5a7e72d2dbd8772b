"""``shearpiezo rig loop`` as a user runs it: the installed executable, its loop process
beside it, the rig nodes answering ``shearpiezo param`` and their services during the run,
every sample in the bag, and each side's death leaving 0 V.

Runs are short: what is asserted is behaviour (every sample recorded, a change acting at
its logged sample, the ramp at the slew limit), not timing, which bench/bench_loop.py
measures beside the machine's floor.
"""
import collections
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from harness import probe
from harness.commands import run_as_typed, user_environment
from harness.processes import stat, wait_until
from shearpiezo_ros import paths, topics
from shearpiezo_ros.bag import CHUNK_COMPRESSIONS, parameters
from shearpiezo_ros.bag.compression import MCAP_NAME
from shearpiezo_ros.bag.reader import open_bag
from shearpiezo_ros.param_client import ParameterClient
from shearpiezo_ros.nodes.rig_loop import LOOP_SILENCE_S
from shearpiezo_ros.rig.loop import DAQ_WATCHDOG_FAULT

BIN = pathlib.Path(sys.executable).parent
RATE_HZ = 10000.0
SLEW_V_PER_S = 1e5  # config/sim_rig.yaml
STALL_HOLD_S = 0.5  # the DAQ's hold of the stalled-loop test
PER_SAMPLE = ('/daq/sample_clock', '/beam/base_acceleration', '/beam/sensor_charge',
              '/beam/tip_displacement', '/sensor/voltage', '/laser/tip_displacement',
              '/controller/actuator_command', '/actuator/applied_voltage')


@pytest.fixture
def driven_config(tmp_path):
    """The simulated rig with the PPF closed and a disturbance that drives the actuator.
    Its DAQ holds the last answer 2 s, not the 0.1 s that 1000 periods are at 10 kHz: on
    the suite's loaded 2-core machine a loop process stalled that long lets the DAQ's own
    watchdog zero the output and fault the driver, as the real DAQ would (tested with its
    own hold in test/shearpiezo_ros/rig), and these tests need the driver armed."""
    config = yaml.safe_load(paths.config_path('sim_rig.yaml').read_text())
    config['ppf_controller']['ros__parameters'].update(enabled=True, gain=0.3)
    config['sim_node']['ros__parameters']['disturbance'].update(amplitude_m_per_s2=20.0)
    config['sim_node']['ros__parameters']['daq_watchdog_periods'] = round(2.0 * RATE_HZ)
    path = tmp_path / 'driven.yaml'
    path.write_text(yaml.safe_dump(config))
    return path


def rig_loop(*args, timeout=120):
    return subprocess.run([str(BIN / 'shearpiezo'), 'rig', 'loop', *map(str, args)],
                          capture_output=True, text=True, timeout=timeout,
                          env=user_environment())


STARTED = []  # what start_rig_loop started, killed when the test ends however it ends


@pytest.fixture(autouse=True)
def no_orphans():
    yield
    while STARTED:
        proc = STARTED.pop()
        if proc.poll() is None:
            for sig in (signal.SIGCONT, signal.SIGKILL):  # a stopped one too
                os.killpg(proc.pid, sig)
            proc.wait()


def start_rig_loop(*args):
    """``shearpiezo rig loop args`` in the background; ``--ros-timeout 5`` unless ``args``
    set it: the ROS side shares the loaded machine's second core, and a silence of over
    the default 1 s faults the driver as designed (the tests of that watch set 0.5 s)."""
    args = args if '--ros-timeout' in args else (*args, '--ros-timeout', 5)
    proc = subprocess.Popen([str(BIN / 'shearpiezo'), 'rig', 'loop', *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=user_environment(), start_new_session=True)
    STARTED.append(proc)
    return proc


def applied(bag_path):
    return open_bag(bag_path).scalars('/actuator/applied_voltage').value


def wait_for_nodes(probe_node):
    """The rig nodes answer parameter calls: the ROS side is spinning."""
    with ParameterClient('ppf_controller', timeout_s=60.0, node=probe_node) as client:
        client.get('gain')


def assert_ramps_to_zero(volts, k):
    """From sample ``k`` on, |V| falls at the slew limit to 0 V and stays there."""
    step_v = SLEW_V_PER_S / RATE_HZ
    held = abs(volts[k - 1])
    assert np.abs(volts[:k]).max() > 1.0, 'the actuator was not driven before it was stopped'
    after = np.abs(volts[k - 1:])
    assert np.all(np.diff(after) <= 0.0) and np.all(np.diff(after) >= -step_v)
    at_zero = np.nonzero(after == 0.0)[0]
    assert len(at_zero) and at_zero[0] <= np.ceil(held / step_v) + 1
    assert np.all(after[at_zero[0]:] == 0.0)


def wait_until_live(probe_node, predicate, what):
    """Until the live (decimated) /actuator/applied_voltage shows ``predicate(volts)``."""
    heard = []
    sub = probe_node.create_subscription(
        topics.ACTUATOR_APPLIED.type, topics.ACTUATOR_APPLIED.name,
        lambda message: heard.append(predicate(message.vector.x)), topics.ACTUATOR_APPLIED.qos)
    try:
        wait_until(lambda: any(heard), 60, what=what)
    finally:
        probe_node.destroy_subscription(sub)


def wait_until_driven(probe_node):
    wait_until_live(probe_node, lambda volts: abs(volts) > 1.0, 'the actuator driven')


def loop_process_of(proc):
    """The pid of the loop's process (the ROS side's child), once it runs."""
    children = pathlib.Path(f'/proc/{proc.pid}/task/{proc.pid}/children')

    def found():
        for pid in children.read_text().split():
            command = pathlib.Path(f'/proc/{pid}/cmdline').read_bytes()
            if b'shearpiezo_ros.rig.loop_process' in command:
                return int(pid)
        return None
    wait_until(found, 60, what='the loop process started')
    return found()


def ended(pid):
    """The process is gone, or a zombie its stopped parent has not reaped."""
    state = stat(pid)
    return state is None or state[0] == 'Z'


@pytest.mark.parametrize('chunk_compression', CHUNK_COMPRESSIONS)
def test_a_run_records_every_sample_and_the_bag_replays_bit_for_bit(tmp_path, driven_config,
                                                                    chunk_compression):
    bag = tmp_path / 'run'
    result = rig_loop('--config', driven_config, '--duration', 1, '--as-fast-as-possible',
                      '--record', bag, '--json', '--chunk-compression', chunk_compression)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary['samples'] == 10000 and summary['bag'] == str(bag)
    assert summary['bag_messages']['/controller/actuator_command'] == 10000
    counts = collections.Counter()
    with open(next(bag.glob('*.mcap')), 'rb') as f:  # a reader that is not ours
        reader = make_reader(f)
        assert {c.compression for c in reader.get_summary().chunk_indexes} == \
            {MCAP_NAME[chunk_compression]}
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] += 1
    assert all(counts[name] == 10000 for name in PER_SAMPLE), counts
    assert counts['/clock'] == 1000 and counts['/rig/parameter_log'] >= 4
    assert np.abs(applied(bag)).max() > 1.0  # the loop was closed and driving
    replay = run_as_typed(f'shearpiezo bag replay {bag}', tmp_path)
    assert replay.returncode == 0 and 'bit-identical' in replay.stdout, replay.stdout


def test_a_paced_run_takes_its_duration_and_reports_its_timing(tmp_path):
    result = rig_loop('--duration', 0.5, '--json')
    assert result.returncode == 0 or 'NOT REAL TIME' in result.stderr, result.stderr
    summary = json.loads(result.stdout)
    assert summary['samples'] == 5000 and summary['rate_hz'] == RATE_HZ and summary['paced']
    assert summary['wall_s'] >= 0.5 * 0.999  # absolute deadlines: never ahead of time
    for key in ('wake_late_us', 'write_latency_us'):
        assert set(summary[key]) == {'p50', 'p99', 'max'}
    assert 0 <= summary['deadline_misses'] <= 5000
    assert {'policy', 'priority', 'affinity', 'memory_locked'} <= set(summary['scheduling'])


def test_a_gain_set_during_the_run_acts_from_its_logged_sample(tmp_path, driven_config,
                                                               probe_node):
    bag = tmp_path / 'tuned'
    proc = start_rig_loop('--config', driven_config, '--duration', 20, '--record', bag,
                          '--json')
    wait_until_driven(probe_node)  # the loop is running
    set_gain = run_as_typed('shearpiezo param set /ppf_controller gain 0.6', tmp_path)
    assert set_gain.returncode == 0, set_gain.stderr
    proc.send_signal(signal.SIGINT)  # ends the run early: the bag holds what ran
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    summary = json.loads(out)
    (change,) = summary['parameter_changes']
    assert change['node'] == 'ppf_controller' and summary['ended'] == 'stopped'
    logged = [c for c in parameters.changes(open_bag(bag)) if not c.initial]
    assert [(c.node, c.values, c.stamp_ns) for c in logged] == [
        ('/ppf_controller', {'gain': 0.6}, round(change['sample'] * 1e9 / RATE_HZ))]
    replay = run_as_typed(f'shearpiezo bag replay {bag}', tmp_path)
    assert replay.returncode == 0 and 'bit-identical' in replay.stdout, replay.stdout


def test_an_emergency_stop_ramps_to_0_v_at_the_slew_limit(tmp_path, driven_config,
                                                          probe_node):
    bag = tmp_path / 'estop'
    proc = start_rig_loop('--config', driven_config, '--duration', 20, '--record', bag,
                          '--json')
    wait_for_nodes(probe_node)
    client = probe_node.create_client(topics.EMERGENCY_STOP.type, topics.EMERGENCY_STOP.name)
    assert client.wait_for_service(timeout_sec=30)
    wait_until_driven(probe_node)
    answer = client.call(topics.EMERGENCY_STOP.type.Request(), timeout_sec=10)
    assert answer is not None and answer.success, answer
    wait_until_live(probe_node, lambda volts: volts == 0.0, 'the actuator at 0 V')
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    (call,) = json.loads(out)['service_calls']
    assert call['service'] == 'emergency_stop' and call['success'], err
    assert_ramps_to_zero(applied(bag), call['sample'])


def test_killing_the_ros_side_ramps_the_loop_to_0_v_and_ends_it(driven_config, probe_node):
    proc = start_rig_loop('--config', driven_config, '--duration', 60, '--ros-timeout', 0.5)
    loop_pid = loop_process_of(proc)
    wait_until_driven(probe_node)
    os.kill(proc.pid, signal.SIGKILL)  # the ROS side only: its loop is left running
    proc.wait()
    probe.outlived_a_killed_process()
    err = proc.stderr.read()
    wait_until(lambda: ended(loop_pid), 30, what='the loop ended')
    assert 'the ROS side was silent at sample' in err and 'ramped to 0 V' in err, err


def test_stopping_the_ros_side_ramps_to_0_v_and_the_bag_shows_it(tmp_path, driven_config,
                                                                 probe_node):
    bag = tmp_path / 'stalled'
    proc = start_rig_loop('--config', driven_config, '--duration', 60, '--ros-timeout', 0.5,
                          '--record', bag, '--json')
    wait_until_driven(probe_node)
    os.kill(proc.pid, signal.SIGSTOP)
    loop_pid = loop_process_of(proc)
    wait_until(lambda: ended(loop_pid), 30, what='the loop ended while the ROS side was stopped')
    os.kill(proc.pid, signal.SIGCONT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, err
    summary = json.loads(out)
    assert summary['ended'] == 'ROS side lost' and summary['ros_side_lost'] is not None
    assert summary['driver_faults'] >= 1 and 'the ROS side has not answered' in \
        summary['last_fault']
    assert_ramps_to_zero(applied(bag), summary['ros_side_lost'])


def test_a_loop_stalled_past_the_daqs_hold_faults_to_0_v_and_says_so(tmp_path, driven_config,
                                                                     probe_node):
    """The loop's process stopped longer than the DAQ's hold (0.5 s here) but shorter than
    the ROS side's 2 s for a dead loop: the DAQ's watchdog zeroes the output, the loop finds
    it expired, latches the driver's fault and stays at 0 V; the run goes on to its end and
    says the fault in its summary and in one line."""
    config = yaml.safe_load(driven_config.read_text())
    config['sim_node']['ros__parameters']['daq_watchdog_periods'] = round(STALL_HOLD_S * RATE_HZ)
    stalling = tmp_path / 'stalling.yaml'
    stalling.write_text(yaml.safe_dump(config))
    bag = tmp_path / 'stalled_loop'
    proc = start_rig_loop('--config', stalling, '--duration', 8, '--record', bag, '--json')
    loop_pid = loop_process_of(proc)
    wait_until_driven(probe_node)
    os.kill(loop_pid, signal.SIGSTOP)
    wait_until(lambda: (stat(loop_pid) or ('',))[0] == 'T', 10, interval=0.005,
               what='the loop process stopped')
    stopped = time.monotonic()
    # The stall is the stimulus: held from the moment the kernel stopped the loop until
    # twice the DAQ's hold has passed, then checked to be shorter than a dead loop's.
    wait_until(lambda: time.monotonic() - stopped > 2 * STALL_HOLD_S, 10, interval=0.01,
               what="twice the DAQ's hold passed")
    os.kill(loop_pid, signal.SIGCONT)
    stall_s = time.monotonic() - stopped
    assert stall_s < LOOP_SILENCE_S, f'the test itself stalled {stall_s:.2f} s'
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = json.loads(out)
    assert summary['ended'] == 'duration' and summary['driver_faults'] >= 1, summary
    assert summary['last_fault'] == DAQ_WATCHDOG_FAULT
    assert f'the driver latched {summary["driver_faults"]} fault(s) during the run' in err
    volts = applied(bag)
    assert np.abs(volts).max() > 1.0 and np.all(volts[-int(RATE_HZ):] == 0.0)


def test_a_run_without_a_fault_says_none(tmp_path):
    proc = rig_loop('--duration', 0.2, '--json')
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary['driver_faults'] == 0 and summary['last_fault'] == ''
    assert 'latched' not in proc.stderr


def test_killing_the_loop_keeps_the_samples_run_and_says_it(tmp_path, driven_config,
                                                            probe_node):
    bag = tmp_path / 'cut'
    proc = start_rig_loop('--config', driven_config, '--duration', 60, '--record', bag)
    loop_pid = loop_process_of(proc)
    wait_until_driven(probe_node)
    os.kill(loop_pid, signal.SIGKILL)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    # one line says it; under the suite's load the loop may also have said it missed
    # more than 1 % of its deadlines
    lines = [line for line in err.strip().splitlines() if 'not real time' not in line]
    assert len(lines) == 1, err
    (line,) = lines
    assert 'the rig loop exited with status -9 at sample' in line and str(bag) in line
    assert len(applied(bag)) > 0


@pytest.mark.parametrize('args, says', [
    (['--rate-hz', '0'], "argument --rate-hz: must be > 0"),
    (['--rate-hz', 'fast'], "'fast' is not a number of Hz"),
    (['--duration', '-1'], 'argument --duration: must be > 0'),
    (['--duration', '1e6'], 'samples; at most 3600000 are held'),
    (['--cpus', 'x'], "'x' is not a comma-separated list of CPU numbers"),
    (['--config', '/nonexistent.yaml'], '/nonexistent.yaml'),
    (['--bogus'], 'unrecognized arguments: --bogus'),
])
def test_bad_input_is_one_line_and_status_2(args, says):
    result = rig_loop(*args, '--duration', 0.01) if '--duration' not in args else rig_loop(*args)
    assert result.returncode == 2 and result.stdout == '', result
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith('shearpiezo rig') and 'error:' in line and says in line, line


def test_an_existing_bag_is_refused_before_the_run(tmp_path):
    (tmp_path / 'taken').mkdir()
    result = rig_loop('--duration', 0.01, '--record', tmp_path / 'taken')
    assert result.returncode == 2 and 'exists' in result.stderr, result.stderr


def test_the_nodes_report_the_loops_cores_and_the_loop_its_misses_on_diagnostics(
        driven_config, probe_node):
    from diagnostic_msgs.msg import DiagnosticArray
    reports = {}

    def keep(array):
        for status in array.status:
            reports[status.name] = {kv.key: kv.value for kv in status.values}
    sub = probe_node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, keep,
                                         topics.DIAGNOSTICS.qos)
    proc = start_rig_loop('--config', driven_config, '--duration', 60)
    try:
        # each node reports once a second, at a phase of its own
        wait_until(lambda: float(reports.get('/actuator_driver', {}).get('rate_hz', 0)) > 1000
                   and int(reports.get('/sensor_acquisition', {}).get('samples', 0)) > 1000
                   and int(reports.get('/rig_loop', {}).get('samples', 0)) > 1000, 60,
                   what='the loop stepping the cores and counting its misses')
        assert reports['/actuator_driver']['state'] == 'ARMED', reports['/actuator_driver']
        assert 'deadline_misses' in reports['/rig_loop']
    finally:
        probe_node.destroy_subscription(sub)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
    assert proc.returncode == 130
