"""Live safety: a dead controller leaves the actuator at 0 V; the e-stop latches."""
from harness.graph import start_graph
from harness.probe import Recording
from harness.processes import wait_until
from shearpiezo_ros import topics
from std_srvs.srv import Trigger

SIM = {'lockstep': True, 'lockstep_timeout_s': 0.005, 'disturbance.mode': 'sine',
       'disturbance.amplitude_m_per_s2': 5.0}
PPF = {'enabled': True, 'gain': 0.5}
WATCHDOG_PERIODS = 20
PERIOD_NS = 500_000  # 2 kHz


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


def test_emergency_stop_latches_until_rearmed(processes, probe_node):
    recording = Recording(probe_node, (topics.ACTUATOR_APPLIED,))
    start_graph(processes, probe_node, sim=SIM, rig={'ppf_controller': PPF})
    applied = recording.rows[topics.ACTUATOR_APPLIED.name]
    wait_until(lambda: len(applied) > 1000, 60, what='the loop running')
    assert call(probe_node, topics.EMERGENCY_STOP).success
    mark = len(applied)
    wait_until(lambda: len(applied) > mark + 400, 60, what='samples after the e-stop')
    assert all(v == 0.0 for _, v in applied[-300:]), 'the e-stop did not hold 0 V'
    assert call(probe_node, topics.ARM).success
    mark = len(applied)
    wait_until(lambda: len(applied) > mark + 400, 60, what='samples after re-arming')
    assert any(v != 0.0 for _, v in applied[-300:]), 're-arming did not release the latch'
    recording.close()
