"""``shearpiezo view`` without the graph: stopping it, its bad options, a taken port, and
serving the rig loop. A file of its own, so a ROS domain of its own: in test_view.py's domain,
after these tests, the module's graph started deaf twice in three-worker runs (its sim_node and
driver never heard each other; see README, the Fast DDS shared-memory defect).
"""
import os
import signal
import subprocess
import time

import pytest

from shearpiezo_ros import cdr, topics
from system.test_view import GAIN, SHEARPIEZO, View, parameters, scalars


def test_ctrl_c_stops_the_view_within_2_s_with_status_0(processes):
    view = View(processes)
    with view.client() as client:
        client.subscribe(topics.TIP_LASER.name)
        started = time.monotonic()
        os.killpg(view.proc.pid, signal.SIGINT)
        view.proc.wait(5)
    took = time.monotonic() - started
    log = processes.log(view.proc)
    assert view.proc.returncode == 0 and took < 2.0, (view.proc.returncode, took, log)
    assert 'Traceback' not in log and log.count('\n') <= 3, log


@pytest.mark.parametrize('options, field', [
    (['--port', '70000'], "'70000' is not a TCP port"),
    (['--port', 'http'], "'http' is not a TCP port"),
    (['--host', 'no.such.host.invalid'], "'no.such.host.invalid' is not an IP address"),
    (['--rate-hz', '-1'], "'-1' is not a rate"),
    (['--topic-rate', '/no/such=5'], "'/no/such' is not a topic of the rig"),
    (['--topic-rate', '/sensor/voltage=fast'], "the rate must be a number"),
    (['--timeout', '0'], '--timeout'),
])
def test_bad_options_are_one_line_and_status_2(options, field):
    done = subprocess.run([SHEARPIEZO, 'view', *options], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and done.stdout == '', done
    assert len(done.stderr.splitlines()) == 1 and field in done.stderr, done.stderr


def test_a_taken_port_is_one_line_and_status_1(processes):
    view = View(processes)
    port = view.url.rsplit(':', 1)[1]
    done = subprocess.run([SHEARPIEZO, 'view', '--port', port], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 1, done
    assert len(done.stderr.splitlines()) == 1 and f'cannot listen on 127.0.0.1:{port}' in \
        done.stderr, done.stderr


def test_the_view_serves_the_rig_loop(processes):
    loop = processes.start('shearpiezo', 'rig', 'loop', '--rate-hz', '2000', '--duration',
                           '60', '--live-period', '0.01')
    view = View(processes)
    with view.client() as client:
        laser = client.subscribe(topics.TIP_LASER.name)
        client.until(lambda: len(client.data.get(laser, [])) > 20, 120, 'live laser samples')
        parameters(client, [GAIN])
        assert client.set_parameters({GAIN: 0.4}) == {GAIN: 0.4}, client.statuses
        kind, answer = client.call('/actuator_driver/emergency_stop', cdr.CDR_LE + b'\x00')
        assert kind == 'response', answer
    samples = scalars(client, laser)
    # Sample 0 is stamped 0 s: a view that subscribes before the loop's first sample gets
    # it (first seen once this file ran on its own, earlier in the suite). An unstamped
    # stream would be all 0 s: the distinct stamps below.
    assert all(stamp >= 0 and abs(z) < 5e-3 for stamp, z in samples), samples
    assert len({stamp for stamp, _ in samples}) > 20  # the loop's samples, live
    assert loop.poll() is None, processes.log(loop)
