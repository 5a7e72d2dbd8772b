"""sim_node's two clocks, seen from outside: /daq/sample_clock ticks every sample (the
driver counts its watchdog periods by it), /clock every ``clock_decimation`` samples."""
from rclpy.qos import QoSProfile, ReliabilityPolicy

from harness.graph import start_graph
from harness.processes import wait_until
from shearpiezo_ros import topics
from shearpiezo_ros.param_client import ParameterClient

# Deep enough that the probe, spinning in the test process, never drops a tick when it
# falls behind sim_node in lockstep.
ALL_TICKS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)


def test_sample_clock_every_sample_and_ros_clock_every_decimation(processes, probe_node):
    stamps = {topics.CLOCK.name: [], topics.SAMPLE_CLOCK.name: []}
    subs = [probe_node.create_subscription(
        t.type, t.name, lambda m, rows=stamps[t.name]: rows.append(topics.time_ns(m.clock)),
        ALL_TICKS)
        for t in (topics.CLOCK, topics.SAMPLE_CLOCK)]
    # sim_node waits for the loop, not for the probe: hold its start until the probe's
    # readers have matched (discovery can take seconds on a loaded machine), then release
    procs = start_graph(processes, probe_node, sim={
        'lockstep': True, 'duration_s': 0.25, 'clock_decimation': 4, 'start_delay_s': 60.0})
    wait_until(lambda: all(sub.get_publisher_count() for sub in subs), 30.0,
               what='the probe matched to both clocks')
    with ParameterClient('sim_node', node=probe_node) as client:
        assert client.set('start_delay_s', '0.5') == (True, '')
    procs['sim_node'].wait(timeout=60)
    assert procs['sim_node'].returncode == 0, processes.log(procs['sim_node'])
    period_ns = 500_000
    wait_until(lambda: 499 * period_ns in stamps[topics.SAMPLE_CLOCK.name]
               and 496 * period_ns in stamps[topics.CLOCK.name], 10.0,
               what='the last ticks of both clocks at the probe')
    for sub in subs:
        probe_node.destroy_subscription(sub)
    samples = sorted(stamps[topics.SAMPLE_CLOCK.name])
    clock = sorted(stamps[topics.CLOCK.name])
    # The probe may match sim_node a few samples late; from then on nothing is skipped.
    seen = f'scan ticks {samples[:3]}..{samples[-3:]} ({len(samples)}), ' \
           f'/clock {clock[:3]}..{clock[-3:]} ({len(clock)})'
    assert samples[-1] == 499 * period_ns and len(samples) > 450, seen
    assert samples == list(range(samples[0], samples[-1] + 1, period_ns)), seen
    assert clock[-1] == 496 * period_ns, seen
    assert clock == list(range(clock[0], clock[-1] + 1, 4 * period_ns)), seen
    assert clock[0] % (4 * period_ns) == 0, seen
