"""sim_node: the simulated beam, replaying the reduced FE model at the control rate.

Publishes /clock and, per sample, the base acceleration, the sensor charge and the true tip
displacement; holds the actuator voltage the driver answers with. Real-time mode steps on a
wall-clock timer; lockstep mode steps as soon as the loop has answered the current sample
(or after ``lockstep_timeout_s``, counted as a deadline miss), so runs are deterministic.
"""
import collections
import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from shearpiezo_ros import model_defaults, topics
from shearpiezo_ros.nodes.common import RateMeter, RigNode, main_for
from sim_node.disturbance import DisturbanceSpec
from sim_node.rig_sim import SimulatedRig

# ROS parameter 'disturbance.<field>' <-> DisturbanceSpec field; 0 has a meaning for two.
DISTURBANCE_DEFAULTS = {
    'mode': 'off', 'amplitude_m_per_s2': 1.0, 'frequency_hz': 0.0, 'f0_hz': 1.0,
    'f1_hz': 1000.0, 'duration_s': 10.0, 'sweep': 'linear', 'rms_m_per_s2': 1.0, 'seed': 0,
    'start_s': 0.0, 'stop_s': 0.0}
DISTURBANCE_HELP = {
    'mode': "'off', 'sine', 'chirp' or 'noise'", 'amplitude_m_per_s2': 'sine/chirp peak',
    'frequency_hz': 'sine frequency [Hz] (0: the model\'s f1)', 'f0_hz': 'chirp start [Hz]',
    'f1_hz': 'chirp end [Hz]', 'duration_s': 'chirp sweep time [s]',
    'sweep': "'linear' or 'log'", 'rms_m_per_s2': 'white-noise rms', 'seed': 'noise seed',
    'start_s': 'switch-on time [s]', 'stop_s': 'switch-off time [s] (0: never)'}


# Topics of the loop that need a publisher and a subscriber before the first sample
LOOP_TOPICS = (topics.SENSOR_CHARGE, topics.TIP_DISPLACEMENT_TRUE, topics.SENSOR_VOLTAGE,
               topics.ACTUATOR_COMMAND, topics.ACTUATOR_APPLIED)


class SimNode(RigNode):
    def __init__(self, **kwargs):
        super().__init__('sim_node', **kwargs)
        self.declare('model_file', 'beam_model.npz', 'reduced model (config/ or absolute)',
                     read_only=True)
        self.declare('sample_rate_hz', 2000.0, 'control rate [Hz]', read_only=True,
                     bounds=(1.0, 100000.0))
        self.declare('lockstep', False, 'step when the loop answers (deterministic)',
                     read_only=True)
        self.declare('lockstep_timeout_s', 0.05, 'wait for an answer before a deadline miss',
                     bounds=(1e-4, 10.0))
        self.declare('start_delay_s', 0.5, 'wait after the loop is discovered [s]',
                     bounds=(0.0, 60.0))
        self.declare('duration_s', 0.0, 'simulated seconds to run, then exit (0: forever)',
                     bounds=(0.0, 1e9))
        for field, default in DISTURBANCE_DEFAULTS.items():
            self.declare(f'disturbance.{field}', default, DISTURBANCE_HELP[field])
        v = self.values()
        self.model = _load(v['model_file'])
        self.rig = SimulatedRig(self.model, v['sample_rate_hz'], self._disturbance_spec(v))
        self.period_ns = round(1e9 / v['sample_rate_hz'])
        self.latest_answer_v = 0.0
        self.answered = False
        self.deadline_misses = 0
        self.latencies_s = collections.deque(maxlen=20000)
        self.rate = RateMeter()
        self._sent_at = None
        self._ready_since = None
        self.pubs = {t.name: self.publisher(t) for t in (
            topics.CLOCK, topics.BASE_ACCELERATION, topics.SENSOR_CHARGE,
            topics.TIP_DISPLACEMENT_TRUE)}
        self.applied_sub = self.subscribe(topics.ACTUATOR_APPLIED, self._on_applied)
        if v['lockstep']:
            self.steady_timer(v['lockstep_timeout_s'] / 4, self._lockstep_watch)
        else:
            self.steady_timer(1.0 / v['sample_rate_hz'], self._realtime_tick)
        self.publish_diagnostics_every(1.0, self._status)
        self.accept_runtime_changes()

    def apply(self, values):
        self.rig.disturbance.configure(self._disturbance_spec(values))

    def _disturbance_spec(self, values):
        fields = {f: values[f'disturbance.{f}'] for f in DISTURBANCE_DEFAULTS}
        fields['frequency_hz'] = fields['frequency_hz'] or float(self.model.frequencies_hz[0])
        fields['stop_s'] = fields['stop_s'] or math.inf
        return DisturbanceSpec.from_dict(fields)

    # -- stepping --------------------------------------------------------------------
    def _graph_ready(self):
        """Every link of the loop discovered, then ``start_delay_s`` for the matching.

        A sample lost to a late match would be a deadline miss and would shift the laser's
        noise stream, so lockstep runs start only once the whole chain is there.
        """
        complete = all(self.count_publishers(t.name) and self.count_subscribers(t.name)
                       for t in LOOP_TOPICS)
        if not complete:
            self._ready_since = None
        elif self._ready_since is None:
            self._ready_since = time.monotonic()
        delay = self.get_parameter('start_delay_s').value
        return complete and time.monotonic() - self._ready_since >= delay

    def _publish_sample(self):
        sample = self.rig.sample()
        stamp = Time(nanoseconds=sample.k * self.period_ns).to_msg()
        self.pubs[topics.CLOCK.name].publish(Clock(clock=stamp))
        self.pubs[topics.BASE_ACCELERATION.name].publish(
            topics.scalar(sample.base_acceleration_m_per_s2, stamp))
        self.pubs[topics.TIP_DISPLACEMENT_TRUE.name].publish(
            topics.scalar(sample.tip_displacement_m, stamp))
        self._sent_at = time.monotonic()
        self.answered = False
        self.pubs[topics.SENSOR_CHARGE.name].publish(topics.scalar(sample.sensor_charge_c, stamp))

    def _advance(self):
        if not self.answered:
            self.deadline_misses += 1
        self.rig.advance(self.latest_answer_v)
        self.rate.tick()
        duration = self.get_parameter('duration_s').value
        if duration and self.rig.time_s >= duration:
            self.finished = True
            return
        self._publish_sample()

    def _on_applied(self, msg):
        self.latest_answer_v = msg.vector.x
        if self._sent_at is None or topics.stamp_ns(msg) != self.rig.k * self.period_ns:
            return  # a late answer (its sample was already stepped) or before the start
        self.answered = True
        self.latencies_s.append(time.monotonic() - self._sent_at)
        if self.get_parameter('lockstep').value and not self.finished:
            self._advance()

    def _start_if_ready(self):
        if self._sent_at is None and self._graph_ready():
            self._publish_sample()
        return self._sent_at is not None

    def _lockstep_watch(self):
        if self._start_if_ready() and not self.finished and \
                time.monotonic() - self._sent_at > self.get_parameter('lockstep_timeout_s').value:
            self._advance()

    def _realtime_tick(self):
        if self._start_if_ready() and not self.finished:
            self._advance()

    # -- diagnostics -----------------------------------------------------------------
    def _status(self):
        values = {'rate_hz': f'{self.rate.rate_hz():.1f}', 'sample': self.rig.k,
                  'sim_time_s': f'{self.rig.time_s:.4f}', 'deadline_misses': self.deadline_misses}
        values.update(latency_percentiles(self.latencies_s))
        level = DiagnosticStatus.WARN if self.deadline_misses else DiagnosticStatus.OK
        return level, f'{self.deadline_misses} deadline misses', values


def latency_percentiles(latencies_s):
    """p50 and p99 of the sample-to-answer latency [s] as diagnostics entries."""
    if not latencies_s:
        return {}
    ordered = sorted(latencies_s)
    return {f'latency_p{p}_s': f'{ordered[min(len(ordered) - 1, len(ordered) * p // 100)]:.6f}'
            for p in (50, 99)}


def _load(model_file):
    from sim_node.model.model_file import load_reduced_model
    return load_reduced_model(model_defaults.model_path(model_file))


def main(args=None):
    main_for(SimNode, args=args)


if __name__ == '__main__':
    main()
