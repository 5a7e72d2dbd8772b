"""rig_loop: the rig's closed loop in real time, the four rig nodes' cores called directly.

The four rig nodes (sensor_acquisition, tip_laser, ppf_controller, actuator_driver) are
built from the params file as in the graph, keep their names, parameters, services and
diagnostics, and spin in a ROS thread; but no sample crosses a topic. The loop
(:mod:`shearpiezo_ros.rig.loop`) runs in the main thread and steps the cores itself, paced to
absolute deadlines; the nodes hand it accepted parameter changes and service calls through
its inbox (taken at the next period, so a change acts from a stated sample, logged on
/rig/parameter_log) and report the loop's cores on /diagnostics. The simulation backend
steps sim_node's rig inside the loop. Every sample is kept in preallocated rows and written
as a bag once the run is over, off the real-time path.

The ROS thread shares the loop's process and so its interpreter lock: the switch interval
is cut to :data:`SWITCH_INTERVAL_S` so that a ROS callback hands the lock over within a
fraction of a period (the README's bench table gives the misses this costs). A ROS thread
that stops answering (a callback that hangs) is noticed by its heartbeat: the loop latches
an e-stop and ramps to 0 V within ``ros_timeout_s``.
"""
import collections
import json
import sys
import threading
import time

import numpy as np
import rclpy

from shearpiezo_ros import topics
from shearpiezo_ros.bag.store import parameter_event
from shearpiezo_ros.nodes.common import RateMeter, make_executor
from shearpiezo_ros.nodes.graph_nodes import composed
from shearpiezo_ros.ppf import SwitchedPPF
from shearpiezo_ros.rig import loop as rig_loop
from shearpiezo_ros.rig.cores import ppf_status
from sim_node.loop_backend import SimulationBackend

SWITCH_INTERVAL_S = 2e-5
HEARTBEAT_S = 0.01  # the ROS thread says it is alive this often
CALL_TIMEOUT_S = 1.0  # a service call waits this long for the loop's answer


class LoopLink:
    """What the rig nodes call in loop mode (``RigNode.loop_link``)."""

    def __init__(self, loop):
        self.loop = loop
        self._rates = collections.defaultdict(RateMeter)
        self.alive_ns = time.monotonic_ns()

    def apply(self, node, values):
        """An accepted change of ``node``: the loop applies it at its next period."""
        if node in ('ppf_controller', 'actuator_driver'):
            self.loop.inbox.put(('apply', node, dict(values)))

    def call(self, service):
        """A driver service, answered by the loop: (success, message)."""
        answered, answer = threading.Event(), []

        def reply(success, message):
            answer.append((success, message))
            answered.set()
        self.loop.inbox.put(('call', service, reply))
        if not answered.wait(CALL_TIMEOUT_S):
            return False, f'the rig loop did not answer within {CALL_TIMEOUT_S:g} s'
        return answer[0]

    def status(self, node):
        """``node``'s diagnostics, of the loop's cores."""
        rate = self._rates[node]
        rate.count = self.loop.k
        rate_hz = rate.rate_hz()
        loop = self.loop
        if node == 'ppf_controller':
            return ppf_status(loop.ppf, rate_hz)
        core = {'sensor_acquisition': loop.acquisition, 'tip_laser': loop.laser,
                'actuator_driver': loop.driver}[node]
        return core.status(rate_hz)


class RosThread:
    """The rig nodes spun in a thread beside the loop, with a heartbeat the loop watches
    and the sample each accepted ppf_controller change acted from put on its log."""

    def __init__(self, nodes, host, link, period_ns):
        self.link, self.period_ns = link, period_ns
        self.executor = make_executor(nodes[0].get_parameter('executor').value)
        for node in nodes:
            node.loop_link = link
            self.executor.add_node(node)
        self.executor.add_node(host.node)
        self._logged = 0
        self._ppf = next(n for n in nodes if n.get_name() == 'ppf_controller')
        host.node.create_timer(HEARTBEAT_S, self._beat)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, name='ros', daemon=True)

    def _beat(self):
        self.link.alive_ns = time.monotonic_ns()
        changes = self.link.loop.changes
        while self._logged < len(changes):
            k, node, _ = changes[self._logged]
            self._logged += 1
            if node == 'ppf_controller':
                self._ppf.parameter_log.at_sample(k * self.period_ns)

    def _spin(self):
        while not self._stop.is_set() and rclpy.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def start(self):
        self.thread.start()

    def stop(self):
        self._beat()
        self._stop.set()
        self.thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)


class Host:
    """The ROS side's own node: keeps /rig/parameter_log for the bag, and publishes the
    loop's latest sample on the per-sample topics every ``live_decimation`` samples."""

    def __init__(self, loop, live_period_s):
        self.node = rclpy.create_node('rig_loop')
        self.loop, self.events = loop, []
        self.node.create_subscription(topics.PARAMETER_LOG.type, topics.PARAMETER_LOG.name,
                                      self._keep, topics.PARAMETER_LOG.qos, raw=True)
        self._live = {t: topics.ScalarPublisher(self.node.create_publisher(t.type, t.name,
                                                                           t.qos))
                      for t in LIVE_TOPICS}
        self.rows = None
        if live_period_s:
            self.node.create_timer(live_period_s, self._publish_latest)

    def _keep(self, data):
        sec, nanosec = int.from_bytes(data[4:8], 'little'), int.from_bytes(data[8:12], 'little')
        self.events.append((sec * 1_000_000_000 + nanosec, bytes(data)))

    def _publish_latest(self):
        k = self.loop.k
        if self.rows is None or not 0 < k <= len(self.rows):
            return
        row = self.rows[k - 1]
        stamp = int(row[rig_loop.COLUMN['stamp_ns']])
        for topic, column in LIVE_TOPICS.items():
            self._live[topic].publish(float(row[rig_loop.COLUMN[column]]), stamp)


LIVE_TOPICS = {topics.SENSOR_VOLTAGE: 'sensor_voltage_v', topics.TIP_LASER: 'laser_m',
               topics.ACTUATOR_COMMAND: 'command_v', topics.ACTUATOR_APPLIED: 'applied_v'}


def run(config, rate_hz, duration_s, record=None, pace=True, ros_timeout_s=0.5,
        live_period_s=0.05, scheduling=None, overwrite=False):
    """Build the rig nodes from the params file ``config`` at ``rate_hz``, run the loop
    for ``duration_s`` [s] (paced, or as fast as possible), ramp to 0 V, write the bag to
    ``record`` (a new directory, or None) and return the run's summary (a dict)."""
    from shearpiezo_ros.rig.pacing import Pacer
    from shearpiezo_ros.rig.scheduling import apply_scheduling
    samples = round(duration_s * rate_hz)
    with composed(config, sim_overrides={'lockstep': True},
                  ros_args=['-p', f'sample_rate_hz:={float(rate_hz)}']) as nodes:
        by_name = {node.get_name(): node for node in nodes}
        sim = by_name.pop('sim_node')
        values = {name: by_name[name].values() for name in rig_loop.RIG_NODES}
        sim_values = sim.values()
        sim.destroy_node()  # its rig is stepped by the loop
        loop = rig_loop.RigLoop(SimulationBackend(sim_values, rate_hz), values)
        link = LoopLink(loop)
        host = Host(loop, live_period_s)
        ros = RosThread(list(by_name.values()), host, link, loop.period_ns)
        rows = np.zeros((samples, len(rig_loop.COLUMNS)))
        host.rows = rows
        granted = apply_scheduling(**(scheduling or {}))
        watch = _heartbeat_watch(loop, link, ros_timeout_s)
        ros.start()
        started = time.monotonic()
        cpu = time.process_time()
        rig_loop.run(loop, samples, Pacer(rate_hz) if pace else None, rows, watch)
        wall_s, cpu_s = time.monotonic() - started, time.process_time() - cpu
        ramp = rig_loop.ramp_to_zero(loop)
        loop.backend.close()
        ros.stop()
        counts = None
        if record is not None:
            counts = write_bag(record, rows, sim_values['clock_decimation'], host.events,
                               overwrite)
        host.node.destroy_node()
    return summary(rows, loop, rate_hz, wall_s, cpu_s, pace, ramp, record, counts,
                   granted)


def _heartbeat_watch(loop, link, timeout_s):
    """Before each period: a ROS thread silent for ``timeout_s`` latches the e-stop."""
    timeout_ns, latched = round(timeout_s * 1e9), []

    def watch():
        if not latched and time.monotonic_ns() - link.alive_ns > timeout_ns:
            latched.append(True)
            loop.driver.core.fault(f'the ROS thread has not answered for {timeout_s:g} s')
    return watch


def write_bag(path, rows, clock_decimation, events, overwrite):
    from shearpiezo_ros.rig.recording import write_loop_bag
    return write_loop_bag(path, rows, clock_decimation, sorted(events), overwrite)


def summary(rows, loop, rate_hz, wall_s, cpu_s, paced, ramp, record, counts, granted):
    """The run's figures (what ``shearpiezo rig loop --json`` prints)."""
    period_ns = loop.period_ns
    late = rows[:, rig_loop.COLUMN['wake_late_ns']]
    written = late + rows[:, rig_loop.COLUMN['write_latency_ns']]
    misses = rig_loop.misses(rows, period_ns) if paced else 0
    return {
        'rate_hz': rate_hz, 'samples': len(rows), 'paced': paced,
        'deadline_misses': misses, 'miss_fraction': misses / max(len(rows), 1),
        'wake_late_us': _percentiles_us(late), 'write_latency_us': _percentiles_us(written),
        'wall_s': wall_s, 'samples_per_s': len(rows) / max(wall_s, 1e-9),
        'loop_cpu_fraction': cpu_s / max(wall_s, 1e-9),
        'ramp_to_zero_periods': ramp, 'parameter_changes': [
            {'sample': k, 'node': node} for k, node, _ in loop.changes],
        'driver_state': loop.driver.safety.state.name,
        'bag': None if record is None else str(record), 'bag_messages': counts,
        'scheduling': granted.as_dict(),
    }


def _percentiles_us(values_ns):
    if not len(values_ns):
        return {'p50': None, 'p99': None, 'max': None}
    p50, p99, top = np.percentile(values_ns, [50, 99, 100]) / 1e3
    return {'p50': float(p50), 'p99': float(p99), 'max': float(top)}
