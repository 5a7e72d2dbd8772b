"""Live safety: a dead controller, driver or clock, a restarted clock and a command stamped
for no sample leave the actuator at 0 V; the e-stop latches."""
import time

from diagnostic_msgs.msg import DiagnosticStatus
from harness.graph import RIG_NODES, ros_args, start_graph
from harness.probe import Recording
from harness.processes import wait_until
from shearpiezo_ros import paths, topics
from shearpiezo_ros.param_client import ParameterClient
from std_srvs.srv import Trigger

SIM = {'lockstep': True, 'lockstep_timeout_s': 0.005, 'disturbance.mode': 'sine',
       'disturbance.amplitude_m_per_s2': 5.0}
PPF = {'enabled': True, 'gain': 0.5}
WATCHDOG_PERIODS = 20
PERIOD_NS = 500_000  # 2 kHz
# 400 periods at 2 kHz: 0.2 s of wall time. At 50 (25 ms) a loaded machine stalled the driver
# that long before the kill (load 5-8 beside the suite), and the DAQ latched its trip then.
DAQ_WATCHDOG_PERIODS = 400


def test_killing_the_controller_ramps_the_actuator_to_zero(processes, probe_node):
    recording = Recording(probe_node, (topics.ACTUATOR_APPLIED, topics.ACTUATOR_COMMAND))
    procs = start_graph(processes, probe_node, sim=SIM, rig={'ppf_controller': PPF})
    applied = recording.rows[topics.ACTUATOR_APPLIED.name]
    wait_until(lambda: len(applied) > 1000 and abs(applied[-1][1]) > 1.0, 60,
               what='the actuator driven')
    processes.kill(procs['ppf_controller'])
    commands = recording.rows[topics.ACTUATOR_COMMAND.name]
    # The probe may lag the graph: let the commands the controller sent before it died
    # arrive (no new ones can come), so the last one is really the last.
    counts = []
    wait_until(lambda: counts.append(len(commands)) or counts[-6:] == [counts[-1]] * 6, 30,
               interval=0.05, what='the last commands at the probe')
    last_command = max(stamp for stamp, _ in commands)
    wait_until(lambda: max(applied)[0] > last_command + 3 * WATCHDOG_PERIODS * PERIOD_NS, 60,
               what='samples after the kill')
    recording.close()
    after = sorted(s for s in applied if s[0] > last_command)
    at_rest = [v for s, v in after if s > last_command + 2 * WATCHDOG_PERIODS * PERIOD_NS]
    assert at_rest and all(v == 0.0 for v in at_rest), after[:60]


def call(probe, service):
    client = probe.create_client(service.type, service.name)
    assert client.wait_for_service(timeout_sec=10)
    future = client.call_async(Trigger.Request())
    wait_until(future.done, 10, what=f'{service.name} answered')
    probe.destroy_client(client)
    return future.result()


def at_rest_since(applied, what, samples=300, timeout=60):
    """Wait until the newest ``samples`` applied voltages (by stamp) are all 0 V; the stamp
    of the first of them. By stamps, not by the count at the call: the probe may lag the
    graph by hundreds of samples, which were applied before the call was answered."""
    def rest():
        newest = sorted(applied)[-samples:]
        return newest[0][0] if len(newest) == samples and not any(v for _, v in newest) else None
    wait_until(lambda: rest() is not None, timeout, what=what)
    return rest()


def held_at_zero_after(applied, since, samples=400, timeout=60):
    """Wait for ``samples`` more samples after ``since``; True if all of them are 0 V."""
    wait_until(lambda: sum(s > since for s, _ in applied) > samples, timeout,
               what='samples after reaching 0 V')
    return all(v == 0.0 for s, v in list(applied) if s >= since)


def test_emergency_stop_latches_until_rearmed(processes, probe_node):
    _, recording, applied = driven(processes, probe_node)
    assert call(probe_node, topics.EMERGENCY_STOP).success
    rest = at_rest_since(applied, 'the e-stop bringing 0 V')
    assert held_at_zero_after(applied, rest), 'the e-stop did not hold 0 V'
    assert call(probe_node, topics.ARM).success
    wait_until(lambda: any(v != 0.0 for s, v in list(applied) if s > rest), 60,
               what='re-arming releasing the latch')
    recording.close()


# ------------------------------------------------ a bad clock, a bad stamp, a dead node
class Diagnostics:
    """The latest /diagnostics report of each node: ``reports[name] = (level, message,
    {key: value})``."""

    def __init__(self, probe):
        self.reports = {}
        self._probe = probe
        self._sub = probe.create_subscription(
            topics.DIAGNOSTICS.type, topics.DIAGNOSTICS.name, self._keep, topics.DIAGNOSTICS.qos)

    def _keep(self, array):
        for s in array.status:
            self.reports[s.name] = (s.level, s.message, {kv.key: kv.value for kv in s.values})

    def wait_for(self, node, predicate, timeout, what):
        wait_until(lambda: node in self.reports and predicate(*self.reports[node]), timeout,
                   what=f'{what} (last report: {self.reports.get(node)})')
        return self.reports[node]

    def close(self):
        self._probe.destroy_subscription(self._sub)


def driven(processes, probe_node, topics_recorded=(topics.ACTUATOR_APPLIED,), sim=None,
           rig=None):
    """The graph running with the PPF driving the actuator; (procs, recording, applied)."""
    recording = Recording(probe_node, topics_recorded)
    procs = start_graph(processes, probe_node, sim={**SIM, **(sim or {})},
                        rig={'ppf_controller': PPF, **(rig or {})})
    applied = recording.rows[topics.ACTUATOR_APPLIED.name]
    try:
        wait_until(lambda: len(applied) > 1000 and abs(applied[-1][1]) > 1.0, 60,
                   what='the actuator driven')
    except TimeoutError as error:
        raise TimeoutError(f'{error}: {len(applied)} answers, last {applied[-3:]}') from None
    return procs, recording, applied


def newest(rows):
    return max(stamp for stamp, _ in rows)


def test_a_command_stamped_with_wall_clock_time_neither_freezes_the_driver_nor_the_e_stop(
        processes, probe_node):
    """The observed freeze: after one command stamped now, ESTOP held 59.875 V at 0 Hz."""
    _, recording, applied = driven(processes, probe_node)
    publisher = probe_node.create_publisher(
        topics.ACTUATOR_COMMAND.type, topics.ACTUATOR_COMMAND.name, topics.ACTUATOR_COMMAND.qos)
    wait_until(lambda: publisher.get_subscription_count() >= 1, 30,
               what='the probe matched to the driver')
    injected_after = newest(applied)
    topics.ScalarPublisher(publisher).publish(59.875, time.time_ns())
    # by stamps, not by count: the probe may lag the graph by many samples
    wait_until(lambda: newest(applied) > injected_after + 4000 * PERIOD_NS, 60,
               what='the driver ticking on')
    assert call(probe_node, topics.EMERGENCY_STOP).success
    rest = at_rest_since(applied, 'the e-stop bringing 0 V')
    assert held_at_zero_after(applied, rest), 'the e-stop did not hold 0 V'
    recording.close()
    probe_node.destroy_publisher(publisher)


def test_sim_node_restarted_under_a_running_driver_latches_a_fault_at_0_v(
        processes, probe_node):
    """The observed freeze: sim_node restarted, ARMED at 199.95 V, no watchdog."""
    diagnostics = Diagnostics(probe_node)
    # a long scan timeout: what catches the restart here is the clock going back
    procs, recording, applied = driven(processes, probe_node,
                                       rig={'actuator_driver': {'scan_timeout_s': 600.0}})
    processes.kill(procs['sim_node'])
    mark, before = len(applied), max(stamp for stamp, _ in applied)
    procs['sim_node'] = processes.start('sim_node', *ros_args(
        paths.config_path('sim_rig.yaml'), 'sim_node', SIM, processes.log_dir))
    # the new clock's samples (its stamps start again from 0) are answered, at 0 V; what
    # the probe receives of the old clock after the kill is stamped later than `before`
    new = lambda: [v for stamp, v in applied[mark:] if stamp < before]  # noqa: E731
    wait_until(lambda: len(new()) > 400, 60, what='samples of the restarted sim_node answered')
    level, message, values = diagnostics.wait_for(
        '/actuator_driver', lambda level, message, values: values['state'] == 'FAULT', 30,
        what='the fault reported')
    assert level == DiagnosticStatus.ERROR and 'scan clock went back' in message
    assert all(v == 0.0 for v in new()[10:]), 'the fault did not ramp to 0 V'
    mark = len(applied)  # every sample from here on was applied after the fault, at 0 V
    assert call(probe_node, topics.ARM).success
    wait_until(lambda: any(v != 0.0 for _, v in applied[mark:]), 60,
               what='re-arming clearing the fault')
    recording.close()
    # ARMED again: no fault in force on /diagnostics, the last one kept beside it
    level, message, values = diagnostics.wait_for(
        '/actuator_driver', lambda level, message, values: values['state'] == 'ARMED', 30,
        what='the re-armed driver reported')
    diagnostics.close()
    assert level == DiagnosticStatus.OK and message == 'armed', message
    assert values['fault_reason'] == '', values
    assert 'scan clock went back' in values['last_fault_reason'], values


def test_a_dead_scan_clock_ramps_the_driver_to_0_v_within_the_scan_timeout(
        processes, probe_node):
    diagnostics = Diagnostics(probe_node)
    procs, recording, applied = driven(processes, probe_node,
                                       rig={'actuator_driver': {'scan_timeout_s': 2.0}})
    processes.kill(procs['sim_node'])
    level, message, values = diagnostics.wait_for(
        '/actuator_driver', lambda level, message, values: values['scan_clock_lost'] == 'True',
        30, what='the lost scan clock reported')
    assert level == DiagnosticStatus.ERROR and values['state'] == 'FAULT', message
    assert float(values['applied_v']) == 0.0
    assert 'no scan tick for 2.0 s' in message
    wait_until(lambda: applied[-1][1] == 0.0, 10, what='the ramp to 0 V at the probe')
    recording.close()
    diagnostics.close()


def daq_holding(diagnostics, probe_node, applied):
    """sim_node's report once its DAQ holds the driver's answers. A stall of the driver
    longer than the watchdog (a loaded machine) trips the DAQ as the hardware would, and only
    an update of exactly 0 V releases it, which a driven actuator may not give for a long
    time at a slow sample rate: an e-stop brings that 0 V, and re-arming drives again."""
    _, _, values = diagnostics.wait_for('/sim_node', lambda *_: True, 30,
                                        what='a report of sim_node')
    if values['daq_watchdog_tripped'] == 'True':
        assert call(probe_node, topics.EMERGENCY_STOP).success
        at_rest_since(applied, 'the e-stop bringing 0 V')
        mark = len(applied)
        assert call(probe_node, topics.ARM).success
        wait_until(lambda: any(abs(v) > 1.0 for _, v in applied[mark:]), 60,
                   what='the actuator driven again')
    return diagnostics.wait_for(
        '/sim_node', lambda level, message, values: values['daq_watchdog_tripped'] == 'False',
        30, what='the DAQ holding the driver\'s answers')[2]


def test_killing_the_driver_leaves_0_v_on_the_beam_within_the_daq_watchdog(
        processes, probe_node):
    diagnostics = Diagnostics(probe_node)
    procs, recording, applied = driven(processes, probe_node,
                                       sim={'daq_watchdog_periods': DAQ_WATCHDOG_PERIODS})
    trips_before = int(daq_holding(diagnostics, probe_node, applied)['daq_watchdog_trips'])
    processes.kill(procs['actuator_driver'])
    recording.close()
    # lockstep: each sample without an answer waits lockstep_timeout_s
    level, message, values = diagnostics.wait_for(
        '/sim_node', lambda level, message, values: values['daq_watchdog_tripped'] == 'True',
        30 + DAQ_WATCHDOG_PERIODS * SIM['lockstep_timeout_s'], what='the DAQ watchdog tripped')
    diagnostics.close()
    assert level == DiagnosticStatus.ERROR and 'DAQ watchdog' in message
    assert float(values['held_voltage_v']) == 0.0
    assert int(values['daq_watchdog_trips']) == trips_before + 1


def test_a_dead_driver_in_lockstep_is_named_and_0_v_is_on_the_beam_within_seconds(
        processes, probe_node):
    """Found by a new user: at the defaults (lockstep_timeout_s 1 s, 1000 DAQ periods)
    sim_node stepped once a second, so the DAQ held the last voltage for 17 minutes and
    /diagnostics said only 'N deadline misses'. Now the wall clock trips the DAQ within
    max(1000 / 2 kHz, 2 x 1 s) + 1 s = 3 s, and the silent node is named; a
    lockstep_timeout_s set at runtime takes effect at once."""
    diagnostics = Diagnostics(probe_node)
    procs, recording, applied = driven(processes, probe_node,
                                       sim={'lockstep_timeout_s': 1.0,
                                            'daq_watchdog_periods': 1000})
    processes.kill(procs['actuator_driver'])
    killed_at = time.monotonic()
    recording.close()
    level, message, values = diagnostics.wait_for(
        '/sim_node', lambda level, message, values: values['daq_watchdog_tripped'] == 'True',
        30, what='the DAQ watchdog tripped on wall-clock time')
    print(f'DAQ watchdog tripped {time.monotonic() - killed_at:.1f} s after the kill '
          f'(seen on /diagnostics)')
    assert level == DiagnosticStatus.ERROR and float(values['held_voltage_v']) == 0.0
    assert 'no answer from actuator_driver for' in message, message
    assert float(values['no_answer_s']) > 1.0
    log = lambda: processes.log(procs['sim_node'])  # noqa: E731
    wait_until(lambda: 'DAQ watchdog: no answer from actuator_driver' in log(), 10,
               what='the trip in the log')
    assert '[WARN]' in log() and 'no answer from actuator_driver for' in log()
    # a shorter timeout set now: the dead driver costs 2 ms a sample, not the old 50 ms
    with ParameterClient('sim_node', timeout_s=30.0, node=probe_node) as client:
        assert client.set('lockstep_timeout_s', 0.002) == (True, '')
    diagnostics.wait_for('/sim_node', lambda level, message, values:
                         float(values['rate_hz']) > 100.0, 30,
                         what='sim_node stepping at the new timeout')
    diagnostics.close()


def test_a_rejected_voltage_limit_names_the_ros_parameter(processes, probe_node):
    """The reason `ros2 param set` shows names the parameter, not the core's field."""
    processes.start('actuator_driver')
    # the client resends a request whose reply was lost to a just-discovered client
    with ParameterClient('actuator_driver', timeout_s=30.0, node=probe_node) as client:
        successful, reason = client.set('voltage_limit_v', 0.0)
    assert not successful
    assert 'voltage_limit_v' in reason and 'user_limit_v' not in reason, reason


def test_a_real_time_run_that_misses_deadlines_says_so_once(processes, probe_node):
    """20 kHz real time is far beyond this graph in Python: most deadlines are missed."""
    diagnostics = Diagnostics(probe_node)
    rate = {'sample_rate_hz': 20000.0}
    # 10 000 samples: at the graph's 1-3 k samples/s here, several of sim_node's 1 s
    # diagnostics and thousands of late samples, each a chance to say it again (1 s of
    # samples took 16-32 s of both cores).
    procs = start_graph(processes, probe_node, rig={n: rate for n in RIG_NODES},
                        sim={**rate, 'lockstep': False, 'duration_s': 0.5})
    level, message, values = diagnostics.wait_for(
        '/sim_node', lambda level, message, values: level == DiagnosticStatus.ERROR, 60,
        what='an ERROR report from sim_node')
    diagnostics.close()
    assert 'not real time' in message and float(values['deadline_miss_fraction']) > 0.01
    procs['sim_node'].wait(timeout=300)
    lines = [line for line in processes.log(procs['sim_node']).splitlines()
             if 'real-time run is not real time' in line]
    assert len(lines) == 1 and lines[0].startswith('[ERROR]'), lines
