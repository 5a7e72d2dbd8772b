"""How `shearpiezo bag record` ends beside the composed lockstep graph: after --duration
seconds of sample time, when the graph ends, when no sample came for a while, or at Ctrl-C;
each time at once, with a complete bag that holds whole samples only."""
import os
import re
import signal
import subprocess
import time

import pytest

from harness.graph import set_accepted, start_graph
from harness.processes import wait_until
from shearpiezo_ros import topics
from shearpiezo_ros.bag.reader import open_bag
from system.test_bags import PER_SAMPLE, SINE, graph_up

PERIOD_NS = 500_000  # 2 kHz


def record(processes, probe, path, *options):
    """`shearpiezo bag record -o path options`, once it has subscribed."""
    recorder = processes.start('shearpiezo', 'bag', 'record', '-o', str(path), *options)
    wait_until(lambda: any(i.node_name == 'bag_recorder' for i in
                           probe.get_subscriptions_info_by_topic(topics.ACTUATOR_APPLIED.name)),
               60.0, what='the recorder subscribed')
    return recorder


def exited_within(proc, timeout):
    """The seconds ``proc`` took to exit on its own (None if it did not within timeout)."""
    started = time.monotonic()
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        return None
    return time.monotonic() - started


def per_sample_stamps(path):
    """{topic: stamps [ns]} of the per-sample topics of the closed bag at ``path``."""
    bag = open_bag(path)
    assert bag.damage is None and bag.version == 9, bag.damage
    times = bag.log_times()
    return {t.name: times[t.name].tolist() for t in PER_SAMPLE}, bag


def assert_whole_samples_from_the_first(path, n):
    """Every per-sample topic holds samples 0 ... n-1, each once, nothing after."""
    stamps, bag = per_sample_stamps(path)
    expected = [k * PERIOD_NS for k in range(n)]
    assert stamps == {name: expected for name in stamps}, \
        {name: (len(s), s[-1:]) for name, s in stamps.items()}
    assert bag.log_times()[topics.CLOCK.name].tolist() == expected[::10]
    return bag


@pytest.mark.parametrize('duration_s', [0.001, 1.0])
def test_record_duration_holds_that_much_sample_time_and_closes_at_once(
        processes, probe_node, tmp_path, duration_s):
    """2 kHz: --duration 1 is samples 0 ... 1999 (it held 5500 and more, for 10 s after the
    end), --duration 0.001 two samples; the graph, released, goes on to its own end."""
    path = tmp_path / 'run'
    recorder = record(processes, probe_node, path, '--duration', str(duration_s))
    graph = graph_up(processes, tmp_path, 3.0, '--composed')
    recorder.wait(timeout=180)
    exited = time.time()
    log = processes.log(recorder)
    assert recorder.returncode == 0, log
    assert_whole_samples_from_the_first(path, round(duration_s * 2000))
    stopping = re.search(r'\[INFO\] \[([0-9.]+)\] \[bag_recorder\]: stopping: '
                         f'{re.escape(str(duration_s))} s of sample time recorded', log)
    assert stopping, log
    assert exited - float(stopping[1]) < 2.0, log  # the log's stamps: the system clock
    graph.wait(timeout=180)
    graph_log = processes.log(graph)
    assert graph.returncode == 0 and 'finished: 6000 samples' in graph_log, graph_log
    assert 'not acknowledged' not in graph_log, graph_log  # the recorder let it go


def test_a_parameter_change_stamped_by_a_node_clock_does_not_move_the_sample_clock(
        processes, probe_node, tmp_path):
    """sim_node is the clock and runs on the wall clock, so its parameter log stamps a
    change with the time of day: that is no sample time (it ended or froze the duration)."""
    path = tmp_path / 'run'
    recorder = record(processes, probe_node, path, '--duration', '0.5')
    procs = start_graph(processes, probe_node, sim={**SINE, 'duration_s': 1.0})
    set_accepted(probe_node, 'sim_node', 'disturbance.amplitude_m_per_s2', '2.0')
    recorder.wait(timeout=180)
    log = processes.log(recorder)
    assert recorder.returncode == 0 and 'stopping: 0.5 s of sample time recorded' in log, log
    assert_whole_samples_from_the_first(path, 1000)
    procs['sim_node'].wait(timeout=180)


def test_a_recorder_closes_on_its_own_when_the_graph_ends_before_its_duration(
        processes, probe_node, tmp_path):
    """Recorder --duration 1, graph --duration 1: the last sample is at 0.9995 s, so the
    duration is never reached (the recorder waited until Ctrl-C); the graph's end is."""
    path = tmp_path / 'run'
    recorder = record(processes, probe_node, path, '--duration', '1')
    graph = graph_up(processes, tmp_path, 1.0, '--composed')
    graph.wait(timeout=180)
    assert graph.returncode == 0 and 'finished: 2000 samples' in processes.log(graph)
    took_s = exited_within(recorder, 20.0)
    log = processes.log(recorder)
    assert took_s is not None and recorder.returncode == 0, log
    assert 'stopping: the graph has ended (no publisher left on ' in log, log
    assert_whole_samples_from_the_first(path, 2000)


def test_a_recorder_closes_on_its_own_after_no_sample_for_its_timeout(
        processes, probe_node, tmp_path):
    """A graph that stops sending without leaving (SIGSTOP, as a hung or killed graph
    looks until DDS drops it): the recorder closes --no-sample-timeout seconds later."""
    path = tmp_path / 'run'
    recorder = record(processes, probe_node, path, '--no-sample-timeout', '2')
    graph = graph_up(processes, tmp_path, 60.0, '--composed')
    mcap = path / 'run.mcap'
    wait_until(lambda: mcap.exists() and mcap.stat().st_size > 1e6, 120, what='a chunk')
    os.killpg(graph.pid, signal.SIGSTOP)
    try:
        took_s = exited_within(recorder, 30.0)
    finally:
        os.killpg(graph.pid, signal.SIGCONT)
    log = processes.log(recorder)
    assert took_s is not None and recorder.returncode == 0, log
    assert 1.5 <= took_s < 6.0, (took_s, log)
    assert 'stopping: no sample for 2.0 s' in log, log
    stamps, _ = per_sample_stamps(path)
    for name, seen in stamps.items():  # from the first, none missing, to where it stopped
        assert seen == [k * PERIOD_NS for k in range(len(seen))] and len(seen) > 1000, name


def test_ctrl_c_stops_the_recording_at_once_with_whole_samples_and_says_what_it_wrote(
        processes, probe_node, tmp_path):
    """It took 11.25 s and recorded on past the Ctrl-C: now the bag ends at the sample the
    signal came in, whole on every per-sample topic, closed within 2 s."""
    path = tmp_path / 'run'
    recorder = record(processes, probe_node, path)
    graph_up(processes, tmp_path, 60.0, '--composed')
    mcap = path / 'run.mcap'
    wait_until(lambda: mcap.exists() and mcap.stat().st_size > 1e6, 120, what='a chunk')
    os.killpg(recorder.pid, signal.SIGINT)
    took_s = exited_within(recorder, 30.0)
    log = processes.log(recorder)
    assert took_s is not None and took_s < 2.0 and recorder.returncode == 0, (took_s, log)
    stamps, bag = per_sample_stamps(path)
    n = len(stamps[topics.SAMPLE_CLOCK.name])
    assert n > 1000 and stamps == {name: [k * PERIOD_NS for k in range(n)] for name in stamps}
    assert f'stopping: stopped by a signal at sample time {(n - 1) * PERIOD_NS * 1e-9:.6f} s' \
        in log, log
    total = sum(info.count for info in bag.topics.values())
    assert f'closed {path}: {total} messages on ' in log, log
