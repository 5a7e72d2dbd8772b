"""Every way of stopping a graph, as a user or a script does it, on the installed tools:
Ctrl-C, SIGTERM and SIGHUP stop every mode cleanly within graph up's bound; a killed `graph
up` takes its nodes with it; start-up interrupted is one line at most; a second graph on the
domain is refused.

Times are measured from the signal until the process and every node it started are gone
(a zombie, dead and waiting for its reaper, counts as gone).
"""
import os
import signal
import subprocess
import sys
import time

import pytest

from harness import probe
from harness.graph import STOP_BOUND_S
from harness.processes import alive, children, rig_node_children, threads_state, wait_until
from shearpiezo_ros import topics
from shearpiezo_ros.param_client import ParameterClient

SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')
START_TIMEOUT_S = 120.0  # a loaded 2-core machine starts five Python processes slowly


class Tool:
    """One run of the installed `shearpiezo`, its output in files, always torn down."""

    def __init__(self, tmp_path, *args, ignore_sigint=False, env=None):
        self.out = open(tmp_path / f'out-{time.monotonic_ns()}.log', 'w+')
        self.err = open(tmp_path / f'err-{time.monotonic_ns()}.log', 'w+')
        # A background job of a script: the shell starts it with SIGINT ignored.
        preexec = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if ignore_sigint else None
        self.proc = subprocess.Popen([SHEARPIEZO, *args], stdout=self.out, stderr=self.err,
                                     preexec_fn=preexec, env=env)
        self.nodes = []

    def wait_for_nodes(self, count=5):
        wait_until(lambda: len(rig_node_children(self.proc.pid)) >= count
                   or self.proc.poll() is not None, START_TIMEOUT_S,
                   what=f'{count} nodes of graph up')
        self.nodes = rig_node_children(self.proc.pid)
        return self.nodes

    def stop_time(self, sig, bound_s=STOP_BOUND_S * 3):
        """Send ``sig``; seconds until the tool and its nodes are gone (None: not within
        ``bound_s``, 3 x the promise, so that a failure says how far off it is)."""
        watched = [self.proc.pid, *self.nodes, *children(self.proc.pid)]
        start = time.monotonic()
        os.kill(self.proc.pid, sig)
        while time.monotonic() - start < bound_s:
            self.proc.poll()
            if not any(alive(pid) for pid in watched):
                took = time.monotonic() - start
                self.proc.wait(5)
                return took
            time.sleep(0.01)
        return None

    def lingering(self):
        """The nodes still running, how (threads' states), and the tool's last output."""
        running = [f'{pid} {threads_state(pid)}' for pid in self.nodes if alive(pid)]
        return f'still running: {running}; its last output: {self.stderr()[-1500:]}'

    def stderr(self):
        self.err.flush()
        self.err.seek(0)
        return self.err.read()

    def close(self):
        """SIGKILL the tool and its nodes; wait until they are gone (they hold the domain's
        claim, which the next test's graph needs)."""
        pids = {self.proc.pid, *self.nodes, *children(self.proc.pid)}
        killed = [pid for pid in pids if alive(pid)]
        for pid in killed:
            os.kill(pid, signal.SIGKILL)
        if killed:
            probe.outlived_a_killed_process()
        self.proc.wait()
        wait_until(lambda: not any(alive(pid) for pid in pids), 10.0, what='teardown')
        self.out.close()
        self.err.close()


@pytest.fixture
def tool(tmp_path):
    started = []

    def start(*args, **kwargs):
        started.append(Tool(tmp_path, *args, **kwargs))
        return started[-1]

    yield start
    for t in started:
        t.close()


@pytest.fixture
def clock(probe_node):
    """A count of /clock messages: sim_node is stepping once it grows."""
    count = []
    sub = probe_node.create_subscription(topics.CLOCK.type, topics.CLOCK.name,
                                         lambda _: count.append(1), topics.CLOCK.qos)
    yield count
    probe_node.destroy_subscription(sub)


def wait_stepping(clock, tool_run):
    wait_until(lambda: len(clock) > 20 or tool_run.proc.poll() is not None, START_TIMEOUT_S,
               what='sim_node stepping')
    assert tool_run.proc.poll() is None, tool_run.stderr()


def assert_quiet(stderr, most_lines=0):
    assert 'Traceback' not in stderr, stderr
    assert len(stderr.strip().splitlines()) <= most_lines, stderr


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_graph_up_stops_every_node_on_a_stop_signal(tool, clock, sig):
    run = tool('graph', 'up')  # lockstep (the default), five processes
    run.wait_for_nodes()
    wait_stepping(clock, run)
    took = run.stop_time(sig)
    print(f'graph up, {signal.Signals(sig).name}: all gone in {took} s')
    assert took is not None and took <= STOP_BOUND_S
    assert run.proc.returncode == 0, run.stderr()
    assert_quiet(run.stderr())


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_busy_composed_lockstep_graph_stops_on_a_stop_signal(tool, clock, sig):
    run = tool('graph', 'up', '--lockstep', '--composed')
    wait_stepping(clock, run)
    took = run.stop_time(sig)
    print(f'graph up --composed --lockstep, {signal.Signals(sig).name}: gone in {took} s')
    assert took is not None and took <= STOP_BOUND_S
    assert_quiet(run.stderr())


def test_demo_stops_on_ctrl_c_with_one_line(tool, clock):
    run = tool('demo', '--duration', '600')  # the longest it takes
    wait_stepping(clock, run)
    took = run.stop_time(signal.SIGINT)
    print(f'demo, SIGINT: gone in {took} s')
    assert took is not None and took <= STOP_BOUND_S
    assert run.proc.returncode == 130
    assert_quiet(run.stderr(), most_lines=1)


@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGHUP])
def test_the_nodes_die_with_graph_up_and_leave_no_file(tool, clock, sig, tmp_path):
    temp = tmp_path / 'tmp'  # its own: a graph of another test (a parallel worker) has files
    temp.mkdir()
    run = tool('graph', 'up', env={**os.environ, 'TMPDIR': str(temp)})
    nodes = run.wait_for_nodes()
    wait_stepping(clock, run)
    took = run.stop_time(sig)
    print(f'graph up, {signal.Signals(sig).name}: its nodes gone in {took} s')
    assert took is not None and took <= STOP_BOUND_S, run.lingering()
    assert not list(temp.glob('shearpiezo_overrides_*'))


def test_a_second_graph_on_the_domain_is_refused(tool, clock):
    first = tool('graph', 'up')
    nodes = first.wait_for_nodes()
    wait_stepping(clock, first)
    for args in (('graph', 'up'), ('graph', 'up', '--composed')):
        second = subprocess.run([SHEARPIEZO, *args], capture_output=True, text=True, timeout=60)
        assert second.returncode == 2
        assert_quiet(second.stderr, most_lines=1)
        assert 'already running on ROS_DOMAIN_ID' in second.stderr
    assert first.proc.poll() is None and rig_node_children(first.proc.pid) == nodes


def test_graph_up_refuses_to_mix_with_rig_nodes_started_by_hand(tool, processes, probe_node):
    reporting = []
    sub = probe_node.create_subscription(  # a live report (a killed node's name lingers)
        topics.DIAGNOSTICS.type, topics.DIAGNOSTICS.name,
        lambda m: reporting.extend(s.name for s in m.status), topics.DIAGNOSTICS.qos)
    processes.start('tip_laser')
    wait_until(lambda: '/tip_laser' in reporting, START_TIMEOUT_S, what='tip_laser reporting')
    probe_node.destroy_subscription(sub)
    run = tool('graph', 'up')
    assert run.proc.wait(60) == 2
    assert_quiet(run.stderr(), most_lines=1)
    assert '(tip_laser)' in run.stderr()
    assert children(run.proc.pid) == []


def test_graph_up_refuses_a_rig_node_seen_only_on_dds(tool, probe_node):
    """A node of another machine holds no claim on this one: graph up finds it by DDS
    discovery, given the time (on this loaded machine it once took more than the default
    3 s, in a suite run)."""
    import rclpy
    other = rclpy.create_node('tip_laser', context=probe_node.context,
                              start_parameter_services=False)
    try:
        run = tool('graph', 'up', '--discovery-wait', '60')
        assert run.proc.wait(90) == 2
        assert_quiet(run.stderr(), most_lines=1)
        assert '(tip_laser)' in run.stderr()
    finally:
        other.destroy_node()


@pytest.mark.parametrize('sig, ignore_sigint', [(signal.SIGINT, False), (signal.SIGTERM, True),
                                                (signal.SIGINT, True)])
def test_a_stop_during_start_up_is_one_line_and_stops_every_node(tool, sig, ignore_sigint):
    run = tool('graph', 'up', ignore_sigint=ignore_sigint)
    run.wait_for_nodes()  # started: they are importing rclpy, or waiting for the go
    took = run.stop_time(sig)
    print(f'graph up, {signal.Signals(sig).name} during start-up: all gone in {took} s')
    assert took is not None and took <= STOP_BOUND_S
    assert_quiet(run.stderr(), most_lines=1)


def test_a_node_started_with_sigint_ignored_still_stops_on_sigint(tool, processes, probe_node):
    # A name of its own: a ppf_controller of an earlier test may linger in the probe's
    # graph (until its lease ends), and a SIGINT sent before this one is up would be lost.
    name = f'ppf_controller_sigint_ignored_{os.getpid()}'
    proc = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), 'ppf_controller'),
                             '--ros-args', '-r', f'__node:={name}'],
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        # Spinning, not just created: only a spinning executor answers a parameter call.
        with ParameterClient(name, timeout_s=START_TIMEOUT_S, node=probe_node) as client:
            client.get('gain')
        proc.send_signal(signal.SIGINT)
        assert proc.wait(STOP_BOUND_S) == 0
        assert_quiet(proc.stderr.read())
    finally:
        proc.kill()
        proc.wait()


def test_a_node_that_crashes_says_where_and_dies_of_the_signal(processes, probe_node):
    name = f'ppf_controller_crashing_{os.getpid()}'
    proc = processes.start('ppf_controller', '--ros-args', '-r', f'__node:={name}')
    with ParameterClient(name, timeout_s=START_TIMEOUT_S, node=probe_node) as client:
        client.get('gain')  # spinning
    os.kill(proc.pid, signal.SIGSEGV)  # as a crash in the middleware would
    assert proc.wait(STOP_BOUND_S) == -signal.SIGSEGV
    probe.outlived_a_killed_process()
    log = processes.log(proc)
    assert 'Fatal Python error: Segmentation fault' in log and 'File "' in log, log
