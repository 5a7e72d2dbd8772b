"""Every node of the running graph reports on /diagnostics what an operator watches."""
from harness.graph import start_graph
from harness.processes import wait_until
from shearpiezo_ros import topics

EXPECTED_KEYS = {
    '/sim_node': {'rate_hz', 'deadline_misses', 'latency_p50_s', 'latency_p99_s'},
    '/actuator_driver': {'rate_hz', 'state', 'watchdog_tripped', 'voltage_limited_samples',
                         'slew_limited_samples'},
    '/sensor_acquisition': {'rate_hz', 'clipped_samples'},
    '/ppf_controller': {'rate_hz', 'saturated_samples', 'gain'},
    '/tip_laser': {'rate_hz', 'out_of_range_readings'},
}


def test_each_node_reports_rate_and_its_limits(processes, probe_node):
    latest = {}

    def keep(array):
        for status in array.status:
            latest[status.name] = {kv.key: kv.value for kv in status.values}

    sub = probe_node.create_subscription(topics.DIAGNOSTICS.type, topics.DIAGNOSTICS.name,
                                         keep, topics.DIAGNOSTICS.qos)
    start_graph(processes, probe_node, sim={'lockstep': True},
                rig={'ppf_controller': {'enabled': True}})
    # a report taken after the loop has run for a while: sim_node has latencies by then
    wait_until(lambda: set(EXPECTED_KEYS) <= set(latest)
               and 'latency_p50_s' in latest['/sim_node'], 30.0,
               what=f'reports from every node (have {sorted(latest)})')
    probe_node.destroy_subscription(sub)
    for name, keys in EXPECTED_KEYS.items():
        assert keys <= set(latest[name]), (name, sorted(latest[name]))
    assert float(latest['/sim_node']['rate_hz']) > 0
    assert latest['/actuator_driver']['state'] == 'ARMED'
