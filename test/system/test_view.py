"""``shearpiezo view`` against the live graph (``shearpiezo graph up``), seen by a client of
the Foxglove WebSocket protocol: what Foxglove would see and do.

The bytes on the channels are the graph's own (every sample the bridge forwards is the one the
graph published, bit for bit); parameters are the nodes' (set through their services, refused
with their reasons, changes made elsewhere pushed); the e-stop is the driver's.
"""
import os
import re
import sys
import time

import pytest

from harness.foxglove_client import FoxgloveClient
from harness.graph import NO_LOOK
from harness.probe import Recording
from harness.processes import wait_until
from shearpiezo_ros import cdr, topics
from shearpiezo_ros.param_client import ParameterClient

SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')
GAIN = '/ppf_controller.gain'
START_TIMEOUT_S = 120
STARTED = re.compile(r'serving the rig on ws://([\d.]+):(\d+) ')


class View:
    """A running ``shearpiezo view`` (stdout read line by line in the test's thread)."""

    def __init__(self, group, *options):
        self.proc = group.start('shearpiezo', 'view', '--port', '0', *options)
        self.url = None
        wait_until(lambda: self._started() or self.proc.poll() is not None, START_TIMEOUT_S,
                   what='shearpiezo view serving')
        assert self.url, group.log(self.proc)

    def _started(self):
        match = STARTED.search(self.proc.log_path.read_text())
        if match:
            self.url = f'ws://{match[1]}:{match[2]}'
        return match

    def client(self, **options):
        """A client of this view; ``options`` as :class:`FoxgloveClient` takes them."""
        return FoxgloveClient(self.url, timeout_s=60.0, **options)


@pytest.fixture(scope='module')
def rig(tmp_path_factory, module_probe):
    """The graph and a view of it with the applied voltage at full rate (to see the e-stop's
    ramp)."""
    from harness.processes import ProcessGroup
    group = ProcessGroup(tmp_path_factory.mktemp('view'))
    try:
        group.start('shearpiezo', 'graph', 'up', *NO_LOOK)
        yield View(group, '--topic-rate', f'{topics.ACTUATOR_APPLIED.name}=0')
    finally:
        group.stop_all()


@pytest.fixture
def recording(rig, probe_node):
    """What the graph publishes, recorded by the probe for one test: in Python, at the
    lockstep graph's full rate, a recording held through the module took a third of a core
    from the graph and the other test workers."""
    recorded = Recording(probe_node, (topics.TIP_LASER, topics.ACTUATOR_APPLIED))
    yield recorded
    recorded.close()


def parameters(client, names, timeout_s=60):
    """{name: value} of ``names``, once the view knows them all (it fetches a node's
    parameters when it sees the node appear)."""
    client.until(lambda: set(names) <= set(client.get_parameters(names)), timeout_s,
                 f'the parameters {names}')
    return client.get_parameters(names)


def scalars(client, subscription):
    """(stamp ns, x) of every message received on ``subscription``, decoded from its CDR."""
    return [cdr.unpack_scalar(data)[:2] for _, data in client.data.get(subscription, [])]


def test_channels_carry_the_graphs_samples_as_published(rig, recording):
    view = rig
    # The probe matches the graph's publishers late under load (0.8 s of simulated time,
    # when the view had sent all it was waited for before then): compare from its start.
    wait_until(lambda: all(recording.rows.values()), 120, what='the probe recording')
    with view.client() as client:
        assert client.channels[topics.TIP_LASER.name]['encoding'] == 'cdr'
        assert client.channels[topics.TIP_LASER.name]['schemaEncoding'] == 'ros2msg'
        assert client.channels[topics.TIP_LASER.name]['schema'].startswith(
            'std_msgs/Header header\ngeometry_msgs/Vector3 vector\n====')
        laser = client.subscribe(topics.TIP_LASER.name)
        applied = client.subscribe(topics.ACTUATOR_APPLIED.name)
        client.until(lambda: len(client.data.get(laser, [])) > 50
                     and len(client.data.get(applied, [])) > 200, 120, 'samples of both')
        limits = parameters(client, ['/actuator_driver.voltage_limit_v',
                                     '/tip_laser.measuring_range_m'])
    for subscription, topic in ((laser, topics.TIP_LASER), (applied, topics.ACTUATOR_APPLIED)):
        received = dict(scalars(client, subscription))
        rows = recording.rows[topic.name]  # the probe may lag the graph: let it catch up
        wait_until(lambda: rows and max(rows)[0] >= max(received), 60, what='the probe')
        published = dict(rows)
        # the probe matched the graph later than the view, or lost a few in a lag
        later = {s for s in received if s >= min(published)}
        shared = later & set(published)
        assert len(shared) > 0.9 * len(later) > 0, (topic.name, len(shared), len(later))
        assert all(received[s] == published[s] for s in shared), topic.name
    laser_m = [x for _, x in scalars(client, laser)]
    assert max(map(abs, laser_m)) < limits['/tip_laser.measuring_range_m'] / 2
    assert max(map(abs, laser_m)) > 1e-6  # the 1 m/s^2 sine moves the tip
    assert all(abs(v) <= limits['/actuator_driver.voltage_limit_v']
               for _, v in scalars(client, applied))


def test_the_laser_is_decimated_to_the_default_rate(rig, recording):
    view = rig
    laser_rows = recording.rows[topics.TIP_LASER.name]
    wait_until(lambda: laser_rows, 120, what='the probe recording')  # matched before the view
    with view.client() as client:
        laser = client.subscribe(topics.TIP_LASER.name)
        client.until(lambda: len(client.data.get(laser, [])) > 100, 120, 'laser samples')
        times = [t for t, _ in client.data[laser]]
    stamps = [s for s, _ in laser_rows]
    seconds = (times[-1] - times[0]) * 1e-9
    assert (len(times) - 1) / seconds <= 100 * 1.05 + 1 / seconds, (len(times), seconds)
    assert len(stamps) > len(times)  # the graph published more than went out


def test_parameters_get_set_refuse_and_follow_changes_made_elsewhere(rig, probe_node):
    view = rig
    with view.client() as client, ParameterClient('/ppf_controller', 20.0,
                                                  node=probe_node) as node:
        parameters(client, [GAIN, '/sim_node.disturbance.mode'])
        listed = client.get_parameters([])
        assert {'/ppf_controller.damping', '/sim_node.disturbance.mode',
                '/actuator_driver.voltage_limit_v', '/sensor_acquisition.adc_bits',
                '/tip_laser.noise_rms_m'} <= set(listed)
        assert listed[GAIN] == node.get('gain')
        assert client.set_parameters({GAIN: 0.45}) == {GAIN: 0.45}
        assert node.get('gain') == 0.45
        assert client.set_parameters({GAIN: 1.2}) == {GAIN: 0.45}  # refused: unchanged
        client.until(lambda: client.statuses, 20, 'the refusal')
        assert client.statuses[-1]['message'] == (
            f"{GAIN} = 1.2 refused: parameter 'gain' = 1.2: the allowed range is [0.0, 1.0)")
        assert node.get('gain') == 0.45
        client.subscribe_parameters([GAIN])
        client.get_parameters([GAIN])  # answered after the subscription, on one socket
        assert node.set('gain', '0.35') == (True, '')  # as `shearpiezo param set` does
        client.until(lambda: any(p == {'name': GAIN, 'type': 'float64', 'value': 0.35}
                                 for m in client.parameter_values if 'id' not in m
                                 for p in m['parameters']), 30, 'the change pushed')
        assert client.get_parameters([GAIN]) == {GAIN: 0.35}
        assert client.set_parameters({GAIN: 0.3}) == {GAIN: 0.3}


def test_emergency_stop_ramps_the_applied_voltage_to_zero(rig, probe_node):
    view = rig
    with view.client() as client:
        applied = client.subscribe(topics.ACTUATOR_APPLIED.name)
        parameters(client, ['/ppf_controller.enabled'])
        assert client.set_parameters({'/ppf_controller.enabled': True}) == {
            '/ppf_controller.enabled': True}
        client.until(lambda: any(abs(v) > 50 for _, v in scalars(client, applied)[-20:]), 120,
                     'the actuator driven')
        kind, answer = client.call('/actuator_driver/emergency_stop', cdr.CDR_LE + b'\x00')
        assert kind == 'response', answer
        from rclpy.serialization import deserialize_message
        from std_srvs.srv import Trigger
        response = deserialize_message(answer, Trigger.Response)
        assert response.success, response.message
        stop_at = len(client.data[applied])
        client.until(lambda: len(client.data[applied]) > stop_at + 400, 120, 'samples after')
        limits = parameters(client, ['/actuator_driver.slew_rate_v_per_s',
                                     '/actuator_driver.sample_rate_hz'])
        after = sorted(scalars(client, applied))[max(stop_at - 50, 0):]
        assert client.call('/actuator_driver/arm', cdr.CDR_LE + b'\x00')[0] == 'response'
        client.set_parameters({'/ppf_controller.enabled': False})
    rate_hz = limits['/actuator_driver.sample_rate_hz']
    step_v, period_ns = limits['/actuator_driver.slew_rate_v_per_s'] / rate_hz, 1e9 / rate_hz
    # consecutive samples (a best-effort viewer may miss one) never step beyond the slew
    assert all(abs(b - a) <= step_v * (1 + 1e-9) for (s, a), (t, b) in zip(after, after[1:])
               if abs(t - s - period_ns) < 1e3)
    volts = [v for _, v in after]
    assert volts[-300:] == [0.0] * 300, volts[-320:]
    ramp = [v for v in volts if v != 0.0]
    assert ramp and max(map(abs, ramp)) > step_v, 'no ramp seen: the driver was at 0 V'


def test_a_client_gone_mid_stream_leaves_the_view_serving_the_next(rig):
    view = rig
    first = view.client()
    laser = first.subscribe(topics.TIP_LASER.name)
    first.until(lambda: len(first.data.get(laser, [])) > 10, 120, 'laser samples')
    first.ws.socket.close()  # gone without a goodbye, mid-stream
    with view.client() as second:
        laser = second.subscribe(topics.TIP_LASER.name)
        second.until(lambda: len(second.data.get(laser, [])) > 10, 120, 'samples again')
    wait_until(lambda: view.proc.log_path.read_text().count('disconnected') >= 2, 30,
               what='both clients seen gone')
    assert view.proc.poll() is None
    assert 'Traceback' not in view.proc.log_path.read_text()


SPEED_WINDOW_S = 3.0  # wall time of /clock over which the graph's speed is measured
# The stuck client makes the view forward every topic at full rate (its cost in CPU on two
# shared cores slows the lockstep graph a little); a client that held the graph or the other
# client back would stop them.
SLOWED_AT_MOST = 3.0
# What the stuck client's reading thread may take off its socket ahead of the test, once it
# reads again: handed over 16 at a time (the websockets default), reading back the 68 000
# messages queued for it took 21 s; it stops reading all the same.
STUCK_MAX_QUEUE = 4096
# Its socket's receive buffer: the kernel's own grew to megabytes, which the view filled for
# 10 s before its queue for the client did (the drop to see).
STUCK_RECEIVE_BYTES = 1 << 16


def clocks(client, subscription):
    """(the view's wall time ns, sim time ns) of each /clock ``client`` received."""
    return [(log_time, cdr.unpack_clock(data))
            for log_time, data in client.data.get(subscription, [])]


def speed(client, subscription, start, what):
    """Simulated seconds per wall second of the graph, from the /clock messages ``client``
    receives from index ``start`` on, once they span SPEED_WINDOW_S of the view's time."""
    data = client.data.setdefault(subscription, [])
    client.until(lambda: len(data) > start + 1
                 and (data[-1][0] - data[start][0]) * 1e-9 >= SPEED_WINDOW_S, 120, what)
    (wall0, sim0), *_, (wall1, sim1) = clocks(client, subscription)[start:]
    return (sim1 - sim0) / (wall1 - wall0)


def address(client):
    """'host:port' of the client's end, as the view names a client."""
    return '{}:{}'.format(*client.ws.socket.getsockname()[:2])


def test_a_client_that_stops_reading_is_dropped_for_and_slows_no_one(rig, processes):
    """On the module's graph, a view of its own at full rate: one client reads /clock, the
    other subscribes every channel and stops reading."""
    view = View(processes, '--rate-hz', '0')  # every message of every topic
    log = view.proc.log_path.read_text
    with view.client() as good, view.client(keepalive=False, max_queue=STUCK_MAX_QUEUE,
                                            receive_buffer_bytes=STUCK_RECEIVE_BYTES) as stuck:
        clock = good.subscribe(topics.CLOCK.name)
        alone = speed(good, clock, 0, 'the graph\'s speed with one client')
        watched = {topic: stuck.subscribe(topic) for topic in stuck.channels}
        # `stuck` is not read from here on: its socket fills, then the view's queue for it
        stuck_at = time.monotonic()
        reported = f'client {address(stuck)} is too slow'
        good.until(lambda: reported in log(), 120, 'the view dropping for the stuck client')
        stuck_s = time.monotonic() - stuck_at
        beside = speed(good, clock, len(good.data[clock]) - 1,
                       'the graph\'s speed beside the stuck client')
        last = clocks(good, clock)[-1][1]
        # what the stuck client missed of /clock: it reads again what was queued for it
        stuck_clock = watched.pop(topics.CLOCK.name)
        stuck.unsubscribe(watched.values())
        stuck.until(lambda: stuck.data.get(stuck_clock) and cdr.unpack_clock(
            stuck.data[stuck_clock][-1][1]) >= last, 120, 'the stuck client reading again')
    print(f'graph speed: {alone:.3f} sim s per s with one client, {beside:.3f} beside the '
          f'stuck one (reported {stuck_s:.1f} s after it stopped reading)')
    assert beside > alone / SLOWED_AT_MOST, (alone, beside)
    assert 'is too slow' not in log().replace(reported, ''), log()  # the good one never
    sent = {stamp for _, stamp in clocks(good, clock)}
    got = {stamp for _, stamp in clocks(stuck, stuck_clock) if stamp <= last}
    meant = {stamp for stamp in sent if min(got) < stamp < last}
    print(f'/clock to the stuck client: {len(meant - got)} of {len(meant)} dropped; '
          f'{log().count("is too slow")} report(s)')
    assert meant - got and got <= sent  # dropped for the stuck client, not for the good one
    assert view.proc.poll() is None and 'Traceback' not in log(), log()
