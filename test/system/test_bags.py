"""Recording the five-process graph into a bag: every sample, the parameters, and a
bag-exact offline replay of the controller."""
import json
import os
import signal
import time

import pytest
import yaml

from harness.graph import NO_LOOK, set_accepted, start_graph
from harness.processes import wait_until
from shearpiezo_ros import paths, topics
from shearpiezo_ros.bag import parameters
from shearpiezo_ros.bag.reader import open_bag
from shearpiezo_ros.bag.testing import assert_replay_matches

PER_SAMPLE = (topics.SAMPLE_CLOCK, topics.SENSOR_CHARGE, topics.BASE_ACCELERATION,
              topics.TIP_DISPLACEMENT_TRUE, topics.SENSOR_VOLTAGE, topics.TIP_LASER,
              topics.ACTUATOR_COMMAND, topics.ACTUATOR_APPLIED)
SINE = {'lockstep': True, 'disturbance.mode': 'sine', 'wait_for_subscribers': 'bag_recorder',
        'start_delay_s': 2.0}  # the matching after discovery, generous on a loaded machine

def start_recorder(processes, probe, output, *extra):
    recorder = processes.start('bag_recorder', '--ros-args', '-p', f'output:={output}', *extra)
    wait_until(lambda: any(i.node_name == 'bag_recorder' for i in
                           probe.get_subscriptions_info_by_topic(topics.ACTUATOR_APPLIED.name)),
               60.0, what='the recorder subscribed')
    return recorder

def record_run(processes, probe, output, duration_s, during=None, sim=None):
    """Recorder first, then the graph with sim_node waiting for it (``sim``: more of
    sim_node's parameters); ``during(procs)`` runs while the graph does. Returns the
    recorder's exit code."""
    recorder = start_recorder(processes, probe, output)
    procs = start_graph(processes, probe, sim={**SINE, 'duration_s': duration_s, **(sim or {})},
                        rig={'ppf_controller': {'enabled': True, 'gain': 0.3}})
    if during:
        during(procs)
    procs['sim_node'].wait(timeout=180)
    assert procs['sim_node'].returncode == 0, processes.log(procs['sim_node'])
    code = processes.stop(recorder)
    for proc in procs.values():
        processes.stop(proc)
    return code, processes.log(recorder)

class RunClock:
    """The run's /clock at the probe, subscribed before the graph starts, and sim_node waits
    for the probe as for the recorder (``waited_for``): a probe that matched sim_node only
    after a short run had ended waited 120 s for a clock that never came (three test
    workers on two cores)."""

    def __init__(self, probe):
        self.probe, self.stamps = probe, []
        self.sub = probe.create_subscription(
            topics.CLOCK.type, topics.CLOCK.name,
            lambda m: self.stamps.append(topics.time_ns(m.clock)), topics.CLOCK.qos)

    def waited_for(self):
        """sim_node's parameter: the recorder and this probe."""
        return {'wait_for_subscribers': f"{SINE['wait_for_subscribers']},{self.probe.get_name()}"}

    def wait_for(self, t_ns):
        """Until the run's /clock reaches ``t_ns``: into the run, however late it started."""
        wait_until(lambda: self.stamps and self.stamps[-1] >= t_ns, 120,
                   what=f'{t_ns * 1e-9} s of the run')
        self.probe.destroy_subscription(self.sub)


def change_gain_mid_run(clock):
    def during(procs):
        clock.wait_for(500_000_000)  # the change goes in 0.5 s into the run
        set_accepted(clock.probe, 'ppf_controller', 'gain', '0.5')
    return during

def test_bag_of_a_five_process_run_holds_every_sample_and_replays_bit_identical(
        processes, probe_node, tmp_path):
    bag_path = tmp_path / 'run'
    clock = RunClock(probe_node)
    code, log = record_run(processes, probe_node, bag_path, 3.0,
                           during=change_gain_mid_run(clock), sim=clock.waited_for())
    assert code in (0, -signal.SIGINT), log
    bag = open_bag(bag_path)
    assert bag.damage is None and bag.storage == 'mcap' and bag.version == 9
    counts = {name: info.count for name, info in bag.topics.items()}
    for topic in PER_SAMPLE:
        assert counts[topic.name] == 6000, (topic.name, counts)
        stamps = bag.log_times()[topic.name]
        assert stamps[0] == 0 and stamps[-1] == 5999 * 500_000, topic.name  # from the first
    assert counts[topics.CLOCK.name] == 600
    gains = [c for c in parameters.changes(bag) if c.node == '/ppf_controller'
             and not c.initial]
    assert [c.values for c in gains] == [{'gain': 0.5}]
    assert 0 < gains[0].stamp_ns < 5999 * 500_000
    initial = parameters.timeline(bag, '/sim_node').at(0)
    assert initial['lockstep'] is True
    assert initial['wait_for_subscribers'] == clock.waited_for()['wait_for_subscribers']
    replay = assert_replay_matches(bag_path)
    assert len(replay.v_s) == 6000


def test_sim_node_waits_for_the_named_recorder_then_the_bag_starts_at_the_first_sample(
        processes, probe_node, tmp_path):
    # start_delay_s: the matching after discovery, generous on a loaded machine
    reports = []
    sub = probe_node.create_subscription(
        topics.DIAGNOSTICS.type, topics.DIAGNOSTICS.name,
        lambda m: reports.extend({kv.key: kv.value for kv in s.values}
                                 for s in m.status if s.name == '/sim_node'),
        topics.DIAGNOSTICS.qos)
    procs = start_graph(processes, probe_node, sim={**SINE, 'duration_s': 0.5,
                                                    'start_delay_s': 2.0})
    # the whole loop is there, and sim_node says it waits for the recorder, at sample 0
    wait_until(lambda: any(r.get('waiting_for') == 'wait_for_subscribers' for r in reports),
               60, what='sim_node waiting for its recorder')
    probe_node.destroy_subscription(sub)
    assert all(r['sample'] == '0' and 'waiting_for' in r for r in reports), reports
    held = [r['waiting_detail'] for r in reports if r['waiting_for'] == 'wait_for_subscribers']
    assert held and all(d.startswith('bag_recorder is not on the graph') for d in held), held
    assert procs['sim_node'].poll() is None
    assert 'finished' not in processes.log(procs['sim_node'])
    recorder = start_recorder(processes, probe_node, tmp_path / 'late')
    procs['sim_node'].wait(timeout=120)
    processes.stop(recorder)
    stamps = open_bag(tmp_path / 'late').log_times()
    for topic in PER_SAMPLE:
        assert stamps[topic.name].tolist() == [k * 500_000 for k in range(1000)], topic.name


def test_the_recorder_says_how_many_publishers_each_subscription_is_matched_to(
        processes, probe_node, tmp_path):
    """What sim_node's start condition asks: 0 before a publisher exists, 1 after."""
    from std_srvs.srv import Trigger
    recorder = start_recorder(processes, probe_node, tmp_path / 'm', '-p',
                              f'topics:={topics.ACTUATOR_APPLIED.name}')
    client = probe_node.create_client(Trigger, '/bag_recorder/matched')
    assert client.wait_for_service(timeout_sec=30)

    def matched():
        future = client.call_async(Trigger.Request())
        wait_until(future.done, 10, what='the answer')
        return json.loads(future.result().message)
    assert matched() == {topics.ACTUATOR_APPLIED.name: 0}
    publisher = probe_node.create_publisher(topics.ACTUATOR_APPLIED.type,
                                            topics.ACTUATOR_APPLIED.name,
                                            topics.ACTUATOR_APPLIED.qos)
    try:
        wait_until(lambda: matched() == {topics.ACTUATOR_APPLIED.name: 1}, 30,
                   what='the probe matched')
    finally:
        # left on the probe, it was a publisher of the loop's topic that every later
        # run's recorder had to match before sim_node would start
        probe_node.destroy_publisher(publisher)
        probe_node.destroy_client(client)


def graph_up(processes, tmp_path, duration_s, *options, sim=None):
    """`shearpiezo graph up --lockstep` (or ``options``: '--composed', '--realtime') with
    sim_node waiting for the recorder (``sim``: more of sim_node's parameters), as the
    README shows a recorded run."""
    config = yaml.safe_load(paths.config_path('sim_rig.yaml').read_text())
    for name, value in {**SINE, **(sim or {})}.items():
        if name != 'lockstep':  # into the file's nesting: a dotted key beside it is a repeat
            *groups, key = name.split('.')
            section = config['sim_node']['ros__parameters']
            for group in groups:
                section = section.setdefault(group, {})
            section[key] = value
    config_path = tmp_path / 'graph.yaml'
    config_path.write_text(yaml.safe_dump(config))
    mode = [] if '--realtime' in options else ['--lockstep']
    return processes.start('shearpiezo', 'graph', 'up', *mode, *NO_LOOK, '--duration',
                           str(duration_s), '--config', str(config_path), *options)


@pytest.mark.parametrize('composed', [False, True], ids=['five processes', 'composed'])
def test_a_recorder_that_stalls_pauses_the_lockstep_run_and_misses_no_sample(
        processes, probe_node, tmp_path, composed):
    """SIGSTOP for a second, as a loaded machine may stall the recorder: the publishers'
    histories hold 100 samples, so a run that went on would lose the samples of the stall
    (or all of them, at the composed graph's rate); sim_node waits for the recorder's
    acknowledgements instead."""
    recorder = start_recorder(processes, probe_node, tmp_path / 'run')
    clock = RunClock(probe_node)
    graph = graph_up(processes, tmp_path, 3.0, *(['--composed'] if composed else []),
                     sim=clock.waited_for())
    clock.wait_for(500_000_000)
    os.kill(recorder.pid, signal.SIGSTOP)
    time.sleep(1.0)  # the stall
    os.kill(recorder.pid, signal.SIGCONT)
    graph.wait(timeout=180)
    log = processes.log(graph)
    assert graph.returncode == 0 and 'finished: 6000 samples' in log, log
    assert 'not acknowledged' not in log, log
    processes.stop(recorder)
    counts = {name: info.count for name, info in open_bag(tmp_path / 'run').topics.items()}
    assert {t.name: counts.get(t.name) for t in PER_SAMPLE} == {t.name: 6000 for t in PER_SAMPLE}


def test_a_recorder_that_dies_mid_run_does_not_stall_the_lockstep_run(
        processes, probe_node, tmp_path):
    recorder = start_recorder(processes, probe_node, tmp_path / 'run')
    graph = graph_up(processes, tmp_path, 3.0)
    mcap = tmp_path / 'run' / 'run.mcap'
    wait_until(lambda: mcap.stat().st_size > 1e6, 120, what='the first chunk')  # running
    processes.kill(recorder)
    graph.wait(timeout=120)
    log = processes.log(graph)
    assert graph.returncode == 0 and 'finished: 6000 samples' in log, log
    assert 'the bag recorder has not acknowledged for 4.0 s: going on without waiting' in log
    # the run went on under control, and ended promptly: sim_node no longer waits at its end
    # for the dead recorder's acknowledgements (it waited 10 s, and the driver, still up,
    # faulted on its 5 s scan watchdog after the run)
    assert 'no scan tick' not in log, log


def test_a_real_time_run_starts_beside_an_acknowledging_recorder(
        processes, probe_node, tmp_path):
    """Only lockstep waits for the recorder's acknowledgements; real time keeps its pace."""
    recorder = start_recorder(processes, probe_node, tmp_path / 'run')
    graph = graph_up(processes, tmp_path, 0.5, '--realtime', '--composed')
    graph.wait(timeout=120)
    assert graph.returncode == 0 and 'finished: 1000 samples' in processes.log(graph), \
        processes.log(graph)
    processes.stop(recorder)
