"""rig_loop: the rig's closed loop in real time, the four rig nodes' cores called directly.

Two processes. The loop's own (:mod:`shearpiezo_ros.rig.loop_process`, no rclpy) steps the
cores and the simulation backend once per period, paced to absolute deadlines. This one,
the ROS side, builds the four rig nodes (sensor_acquisition, tip_laser, ppf_controller,
actuator_driver) from the params file as the graph does: they keep their names,
parameters, services and diagnostics, but no sample crosses a topic. Accepted parameter
changes and service calls go to the loop through shared memory (:mod:`.rig.handoff`) and
act from the loop's next period (the sample is logged on /rig/parameter_log); the nodes'
diagnostics are the loop's cores'. Every sample is in shared rows; the latest one goes out
on the per-sample topics every ``live_period_s``, and all of them into the bag once the run
is over, off the real-time path. Each side watches the other's heartbeat: a dead or
stopped ROS side makes the loop ramp to 0 V; a dead loop ends this side with an error.
"""
import itertools
import math
import subprocess
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType

from shearpiezo_ros import cdr, topics
from shearpiezo_ros.bag import DEFAULT_CHUNK_COMPRESSION
from shearpiezo_ros.nodes.common import make_executor
from shearpiezo_ros.nodes.graph_nodes import composed
from shearpiezo_ros.rig import handoff
from shearpiezo_ros.rig import loop as rig_loop
from shearpiezo_ros.rig.handoff import LOOP_ALIVE_NS, ROS_ALIVE_NS, SAMPLES_DONE
from shearpiezo_ros.rig.pacing import percentiles_us

DIAGNOSTICS_PERIOD_S = 1.0
HEARTBEAT_S = 0.01  # this side says it is alive, and reads the loop's messages, this often
CALL_TIMEOUT_S = 1.0  # a service call waits this long for the loop's answer
LOOP_START_TIMEOUT_S = 60.0
LOOP_SILENCE_S = 2.0  # a loop whose heartbeat is this old is dead
LIVE_TOPICS = {topics.SENSOR_VOLTAGE: 'sensor_voltage_v', topics.TIP_LASER: 'laser_m',
               topics.ACTUATOR_COMMAND: 'command_v', topics.ACTUATOR_APPLIED: 'applied_v'}


class LoopFailed(RuntimeError):
    """The loop's process ended without finishing its run."""


class LoopLink:
    """What the rig nodes call in loop mode (``RigNode.loop_link``), and what the loop's
    process says back: answers, the samples changes acted from, diagnostics."""

    def __init__(self, shared, period_ns):
        self.shared, self.period_ns = shared, period_ns
        self.statuses = {}
        self.started = self.done = self.failed = None
        self.parameter_logs = {}  # node name -> ParameterLog of sample-stamped nodes
        self.changes = []  # (sample, node) of each change the loop applied
        self.calls = []  # (sample, service, success) of each service call it answered
        self.warnings = []
        self._replies = {}
        self._tokens = itertools.count()

    def apply(self, node, values):
        """An accepted change of ``node``: the loop applies it at its next period."""
        if node in ('ppf_controller', 'actuator_driver'):
            self.shared.to_loop.put(('apply', node, dict(values)))

    def call(self, service):
        """A driver service, answered by the loop: (success, message)."""
        token = next(self._tokens)
        if not self.shared.to_loop.put(('call', service, token)):
            return False, 'the rig loop is not taking calls (its inbox is full)'
        deadline = time.monotonic() + CALL_TIMEOUT_S
        while token not in self._replies and time.monotonic() < deadline:
            self.pump()
            time.sleep(0.0005)
        return self._replies.pop(token, (False, f'the rig loop did not answer within '
                                                f'{CALL_TIMEOUT_S:g} s'))

    def status(self, node):
        """``node``'s diagnostics, of the loop's cores (the latest the loop sent)."""
        return self.statuses.get(node, (1, 'waiting for the rig loop', {}))

    def pump(self):
        """Take what the loop sent."""
        for message in self.shared.from_loop.take():
            kind = message[0]
            if kind == 'reply':
                self._replies[message[1]] = (message[2], message[3])
            elif kind == 'called':
                self.calls.append(message[1:])
            elif kind == 'acted':
                self.changes.append(message[1:])
                if message[2] in self.parameter_logs:
                    self.parameter_logs[message[2]].at_sample(message[1] * self.period_ns)
            elif kind == 'status':
                self.statuses = message[1]
            elif kind == 'warning':
                self.warnings.append(message[1])
                print(f'rig_loop: warning: {message[1]}', file=sys.stderr)
            else:
                setattr(self, kind, message[1])  # started, done, failed


class Host:
    """This side's own node: its heartbeat, the loop's messages, /rig/parameter_log kept
    for the bag, and the latest sample on the per-sample topics every ``live_period_s``."""

    def __init__(self, link, live_period_s, paced):
        self.link, self.shared = link, link.shared
        self.node = rclpy.create_node('rig_loop')
        self.misses = rig_loop.MissCount(link.period_ns) if paced else None
        self._said_not_real_time = False
        self._diagnostics = self.node.create_publisher(
            topics.DIAGNOSTICS.type, topics.DIAGNOSTICS.name, topics.DIAGNOSTICS.qos)
        self.events = []
        self.node.create_subscription(topics.PARAMETER_LOG.type, topics.PARAMETER_LOG.name,
                                      self._keep, topics.PARAMETER_LOG.qos, raw=True)
        # steady timers: a params file's use_sim_time would wait for a /clock nobody sends
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.node.create_timer(HEARTBEAT_S, self.beat, clock=steady)
        if live_period_s:
            self._live = {t: topics.ScalarPublisher(self.node.create_publisher(
                t.type, t.name, t.qos)) for t in LIVE_TOPICS}
            self.node.create_timer(live_period_s, self._publish_latest, clock=steady)
        self.node.create_timer(DIAGNOSTICS_PERIOD_S, self._report_timing, clock=steady)

    def beat(self):
        self.shared.words[ROS_ALIVE_NS] = time.monotonic_ns()
        self.link.pump()

    def _report_timing(self):
        """The loop's deadline misses on /diagnostics; above MAX_MISS_FRACTION said loudly,
        once, in the log too."""
        done = int(self.shared.words[SAMPLES_DONE])
        status = DiagnosticStatus(name=self.node.get_fully_qualified_name(),
                                  hardware_id='shearpiezo_rig', level=DiagnosticStatus.OK,
                                  message=f'{done} samples, not paced')
        if self.misses is not None:
            self.misses.update(self.shared.rows, done)
            misses = self.misses.misses
            status.message = (f'{misses} deadline misses in {done} samples '
                              f'({100 * misses / max(done, 1):.2f} %)')
            status.level = DiagnosticStatus.WARN if misses else DiagnosticStatus.OK
            if self.misses.too_many:
                status.level = DiagnosticStatus.ERROR
                status.message = f'not real time: {status.message}'
                if not self._said_not_real_time:
                    self._said_not_real_time = True
                    self.node.get_logger().error(status.message)
        status.values = [KeyValue(key='samples', value=str(done)),
                         KeyValue(key='deadline_misses', value=str(
                             self.misses.misses if self.misses else 0))]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def _keep(self, data):
        # a ParameterEvent begins with its stamp, laid out as a Clock message is
        self.events.append((cdr.unpack_clock(data), bytes(data)))

    def _publish_latest(self):
        done = int(self.shared.words[SAMPLES_DONE])
        if not 0 < done <= self.shared.samples:
            return
        row = self.shared.rows[done - 1]
        stamp = int(row[rig_loop.COLUMN['stamp_ns']])
        for topic, column in LIVE_TOPICS.items():
            self._live[topic].publish(float(row[rig_loop.COLUMN[column]]), stamp)


def run(config, rate_hz, duration_s, record=None, pace=True, ros_timeout_s=1.0,
        live_period_s=0.05, scheduling=None, overwrite=False, ros_args=(),
        chunk_compression=DEFAULT_CHUNK_COMPRESSION):
    """Build the rig nodes from the params file ``config`` at ``rate_hz``, run the loop in
    its own process for ``duration_s`` [s] (paced, or as fast as possible), write the bag
    to ``record`` (a new directory, or None; its chunks compressed as ``chunk_compression``
    says) and return the run's summary (a dict).
    A stop signal ends the run early (one during start-up, as soon as it has started): the
    loop ramps to 0 V and the bag holds the samples run so far (``summary['ended']`` says
    so). ``ros_args``: more ROS arguments for the nodes, after the params file's."""
    from shearpiezo_ros import signals
    samples = round(duration_s * rate_hz)
    shared = handoff.Shared.create(samples)
    stops = []
    # from here on a stop signal is noted, never raised: an executor must not be left
    # running by an exception at exit
    previous = signals.install(lambda signum, _frame: stops.append(signum))
    try:
        with composed(config, ros_args=[*ros_args, '-p',
                                        f'sample_rate_hz:={float(rate_hz)}']) as nodes:
            run_ = Run(shared, stops, rate_hz, pace, record, overwrite, chunk_compression)
            return run_.with_nodes(nodes, {'ros_timeout_s': ros_timeout_s,
                                           'scheduling': scheduling or {}}, live_period_s)
    finally:
        signals.restore(previous)
        shared.close()


class Run:
    """One run of the loop beside the nodes (what :func:`run` builds)."""

    def __init__(self, shared, stops, rate_hz, pace, record, overwrite, chunk_compression):
        self.shared, self.stops, self.rate_hz, self.pace = shared, stops, rate_hz, pace
        self.record, self.overwrite = record, overwrite
        self.chunk_compression = chunk_compression

    def with_nodes(self, nodes, options, live_period_s):
        """Spin ``nodes`` (the composed graph's) beside the loop's process until it is done;
        the summary."""
        by_name = {node.get_name(): node for node in nodes}
        sim = by_name.pop('sim_node')
        start = {'rate_hz': float(self.rate_hz), 'pace': self.pace, **options,
                 'sim_values': sim.values(),
                 'values': {name: by_name[name].values() for name in rig_loop.RIG_NODES}}
        self.clock_decimation = sim.values()['clock_decimation']
        sim.destroy_node()  # its rig is stepped inside the loop
        self.link = link = LoopLink(self.shared, round(1e9 / self.rate_hz))
        self.host = Host(link, live_period_s, self.pace)
        executor = make_executor(nodes[0].get_parameter('executor').value)
        process = None
        try:
            for node in by_name.values():
                node.loop_link = link
                if node.SAMPLE_STAMPED_PARAMETERS:
                    link.parameter_logs[node.get_name()] = node.parameter_log
                executor.add_node(node)
            executor.add_node(self.host.node)
            self.host.beat()
            process = subprocess.Popen([sys.executable, '-m',
                                        'shearpiezo_ros.rig.loop_process', self.shared.name,
                                        str(self.shared.samples)])
            self.shared.to_loop.put(('start', start))
            try:
                _spin_until_done(executor, link, process, self.shared, self.stops)
            except LoopFailed as failed:  # what the loop ran is kept before it is said
                failed.bag = self.finish()['bag']
                raise
            self.host.beat()
            return self.finish()
        finally:
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
            executor.shutdown(timeout_sec=1.0)
            self.host.node.destroy_node()

    def finish(self):
        """Write the samples run so far to the bag (if asked) and summarise the run."""
        shared = self.shared
        rows = shared.rows[:int(shared.words[SAMPLES_DONE])]
        counts = None
        if self.record is not None:
            from shearpiezo_ros.rig.recording import write_loop_bag
            # by stamp, in arrival order at a stamp: initial values before a change at 0
            events = sorted(self.host.events, key=lambda event: event[0])
            counts = write_loop_bag(self.record, rows, self.clock_decimation, events,
                                    self.overwrite, self.chunk_compression)
        return summary(rows, self.link, self.rate_hz, self.pace, self.record, counts,
                       shared.samples, self.stops)


def _spin_until_done(executor, link, process, shared, stops):
    """Spin the nodes until the loop is done; a stop signal asks it to end early."""
    asked_stop = False
    begun = time.monotonic()
    while link.done is None:
        executor.spin_once(timeout_sec=HEARTBEAT_S)
        if stops and not asked_stop:
            asked_stop = shared.to_loop.put(('stop',))
        if link.failed is not None:
            raise LoopFailed(f'the rig loop failed: {link.failed}')
        exited = process.poll()
        link.pump()
        if link.done is None and exited is not None:
            raise LoopFailed(f'the rig loop exited with status {exited} at sample '
                             f'{int(shared.words[SAMPLES_DONE])}')
        alive_ns = int(shared.words[LOOP_ALIVE_NS])
        if link.started is None and time.monotonic() - begun > LOOP_START_TIMEOUT_S:
            raise LoopFailed(f'the rig loop did not start within {LOOP_START_TIMEOUT_S:g} s')
        if link.started is not None and alive_ns and \
                time.monotonic_ns() - alive_ns > LOOP_SILENCE_S * 1e9:
            raise LoopFailed(f'the rig loop has not run a period for {LOOP_SILENCE_S:g} s '
                             f'(at sample {int(shared.words[SAMPLES_DONE])})')


def summary(rows, link, rate_hz, paced, record, counts, samples, stops):
    """The run's figures (what ``shearpiezo rig loop --json`` prints)."""
    done = link.done or {'wall_s': math.nan, 'cpu_s': math.nan, 'ramp_to_zero_periods': None,
                         'driver_state': None, 'driver_faults': None, 'last_fault': None,
                         'ros_lost': None}
    period_ns = round(1e9 / rate_hz)
    late = rows[:, rig_loop.COLUMN['wake_late_ns']]
    written = late + rows[:, rig_loop.COLUMN['write_latency_ns']]
    misses = rig_loop.misses(rows, period_ns) if paced else 0
    return {
        'rate_hz': rate_hz, 'samples': len(rows), 'samples_asked': samples, 'paced': paced,
        'ended': ('loop died' if link.done is None else 'duration' if len(rows) == samples
                  else 'ROS side lost' if done['ros_lost'] is not None else 'stopped'),
        'deadline_misses': misses, 'miss_fraction': misses / max(len(rows), 1),
        'wake_late_us': percentiles_us(late), 'write_latency_us': percentiles_us(written),
        'wall_s': done['wall_s'], 'samples_per_s': len(rows) / max(done['wall_s'], 1e-9),
        'loop_cpu_fraction': done['cpu_s'] / max(done['wall_s'], 1e-9),
        'ramp_to_zero_periods': done['ramp_to_zero_periods'],
        'driver_state': done['driver_state'], 'driver_faults': done['driver_faults'],
        'last_fault': done['last_fault'], 'ros_side_lost': done['ros_lost'],
        'parameter_changes': [{'sample': k, 'node': node} for k, node in link.changes],
        'service_calls': [{'sample': k, 'service': service, 'success': success}
                          for k, service, success in link.calls],
        'bag': None if record is None else str(record), 'bag_messages': counts,
        'scheduling': link.started, 'warnings': link.warnings,
        'stop_signal': stops[0] if stops else None,
    }
