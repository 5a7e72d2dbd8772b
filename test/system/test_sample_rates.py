"""Every node runs at the scan clock's rate: a node given another ``sample_rate_hz`` than
the stamps of its samples say stops with one line naming both rates (status 2), and
`graph up` refuses such a params file before it starts a node."""
import os
import subprocess
import sys

import pytest

from harness.graph import start_graph
from harness.processes import wait_until
from shearpiezo_ros import paths

SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')
START_TIMEOUT_S = 120.0


@pytest.mark.parametrize('node, topic', [
    ('ppf_controller', '/sensor/voltage'), ('actuator_driver', '/daq/sample_clock'),
    ('sensor_acquisition', '/beam/sensor_charge'), ('tip_laser', '/beam/tip_displacement')])
def test_a_node_at_another_rate_than_the_scan_clock_stops_naming_both(
        processes, probe_node, node, topic):
    procs = start_graph(processes, probe_node, rig={node: {'sample_rate_hz': 1000.0}})
    wait_until(lambda: procs[node].poll() is not None, START_TIMEOUT_S,
               what=f'{node} at 1000 Hz in a 2000 Hz graph to stop')
    log = processes.log(procs[node])
    errors = [line for line in log.splitlines() if 'error' in line.lower()]
    assert procs[node].returncode == 2 and 'Traceback' not in log, log
    assert errors == [f'{node}: error: sample_rate_hz is 1000 Hz, but the samples on {topic} '
                      'come 0.5 ms apart (2000 Hz): every node must run at the rate of the '
                      'scan clock'], log


def test_graph_up_refuses_rates_that_disagree_before_it_starts_a_node(tmp_path):
    shipped = paths.config_path('sim_rig.yaml').read_text()
    config = tmp_path / 'rig.yaml'
    config.write_text(shipped.replace('ppf_controller:\n  ros__parameters:\n',
                                      'ppf_controller:\n  ros__parameters:\n'
                                      '    sample_rate_hz: 1000\n'))
    run = subprocess.run([SHEARPIEZO, 'graph', 'up', '--config', str(config)],
                         capture_output=True, text=True, timeout=START_TIMEOUT_S)
    assert (run.returncode, run.stdout) == (2, ''), run.stderr
    assert run.stderr.splitlines() == [
        f'shearpiezo graph: error: params file {config}: sample_rate_hz disagrees: '
        'ppf_controller 1000 Hz, but the scan clock (sim_node) runs at 2000 Hz; give every '
        'node the same rate'], run.stderr
