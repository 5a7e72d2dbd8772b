"""sim_node: the simulated beam, replaying the reduced FE model at the control rate.

Per sample it publishes the scan tick (/daq/sample_clock) and the sensor charge, holds the
actuator voltage the driver answers with, and, once the loop has answered, the base
acceleration, the true tip displacement and, every ``clock_decimation`` samples, /clock
(every node's sim time). Real-time mode steps on a
wall-clock timer; lockstep mode steps as soon as the loop has answered the current sample
(or after ``lockstep_timeout_s``, counted as a deadline miss), so runs are deterministic;
beside a bag recorder (which acknowledges on /bag_recorder/progress) it stays a few samples
ahead of it, and with ``wait_for_subscribers`` it starts once the recorder is matched, so the
bag misses no sample.
The beam holds the driver's answers through a model of the DAQ's output watchdog: a driver
that stops answering for ``daq_watchdog_periods`` samples, or for as long in wall time
(never less than two lockstep waits, :func:`sim_node.rig_sim.daq_wall_timeout_s`), leaves
0 V on the beam: a dead driver in lockstep within max(daq_watchdog_periods /
sample_rate_hz, 2 lockstep_timeout_s) + lockstep_timeout_s of wall time (3 s at the
defaults). /diagnostics and the log name the node that stopped answering.
"""
import time

from diagnostic_msgs.msg import DiagnosticStatus

from shearpiezo_ros import cdr, topics
from shearpiezo_ros.analysis import LatencyHistogram
from shearpiezo_ros.nodes.common import STOP_ACK_WAIT_S, RateMeter, RigNode, main_for
from shearpiezo_ros.sample_sync import MAX_MISS_FRACTION, MIN_SAMPLES_JUDGED
from sim_node.rig_sim import (DISTURBANCE_DEFAULTS, DISTURBANCE_HELP, DaqOutputWatchdog,
                              SimulatedRig, beam_model, daq_wall_timeout_s, disturbance_spec)


# What sim_node publishes per sample (or every clock_decimation samples)
SAMPLE_TOPICS = (topics.CLOCK, topics.SAMPLE_CLOCK, topics.BASE_ACCELERATION,
                 topics.TIP_DISPLACEMENT_TRUE, topics.SENSOR_CHARGE)
# Topics of the loop that need a publisher and a subscriber before the first sample
LOOP_TOPICS = (topics.SAMPLE_CLOCK, topics.SENSOR_CHARGE, topics.TIP_DISPLACEMENT_TRUE,
               topics.SENSOR_VOLTAGE, topics.ACTUATOR_COMMAND, topics.ACTUATOR_APPLIED)


class SimNode(RigNode):
    def __init__(self, **kwargs):
        super().__init__('sim_node', **kwargs)
        self.declare('model_file', 'beam_model.npz', 'reduced model (config/ or absolute)',
                     read_only=True)
        self.declare_sample_rate()
        self.declare('lockstep', False, 'step when the loop answers (deterministic)',
                     read_only=True)
        self.declare('lockstep_timeout_s', 1.0, 'wait for an answer before a deadline miss '
                     '(long: a loop slowed by load is waited for; a dead one costs this per '
                     'sample)',
                     bounds=(1e-4, 10.0))
        self.declare('start_delay_s', 0.5, 'wait after the loop is discovered [s]',
                     bounds=(0.0, 60.0))
        self.declare('clock_decimation', 10, 'publish /clock every N samples (node clocks '
                     'then advance in steps of N periods)', read_only=True, bounds=(1, 100000))
        self.declare('daq_watchdog_periods', 1000, 'the DAQ holds the driver\'s last answer '
                     'this many periods at most, then 0 V until the driver answers 0 V',
                     bounds=(1, 10_000_000))
        self.declare('duration_s', 0.0, 'simulated seconds to run, then exit (0: forever)',
                     bounds=(0.0, 1e9))
        self.declare_wait_for_subscribers('the first sample')
        self.declare('damping.zeta1', 0.0, 'modal damping ratio of mode 1 (0: the model '
                     'file\'s); the model is re-discretised with it at start', read_only=True,
                     bounds=(0.0, 0.99))
        for field, default in DISTURBANCE_DEFAULTS.items():
            self.declare(f'disturbance.{field}', default, DISTURBANCE_HELP[field])
        v = self.values()
        self.model = beam_model(v)
        self.rig = SimulatedRig(self.model, v['sample_rate_hz'], self._disturbance_spec(v))
        self.period_ns = round(1e9 / v['sample_rate_hz'])
        self.lockstep = v['lockstep']
        self.clock_decimation = v['clock_decimation']
        self.daq = DaqOutputWatchdog(v['daq_watchdog_periods'])
        self._watch_timer = None
        self.apply(v)
        self._miss_reported = False
        self.answered = False
        self.deadline_misses = 0
        self.latency = LatencyHistogram()  # sample sent -> answer received in time
        self.rate = RateMeter()
        self._sent_at = None
        self._answered_at = None  # the driver's last answer, whatever its sample
        self._answering = topics.ACTUATOR_APPLIED.name  # who answers: named at the start
        self._silence_logged = False
        self._trips_logged = 0
        self._sample = None
        self._observed_k = -1
        self._ready_since = None
        self._held_since, self._held_said = None, False  # by the subscribers, said once
        self.waiting_for = "the loop's nodes"  # until the start (see _graph_ready)
        self.clock_pub = self.publisher(topics.CLOCK)
        self.sample_clock_pub = self.publisher(topics.SAMPLE_CLOCK)
        self.base_pub, self.tip_pub, self.charge_pub = (self.scalar_publisher(t) for t in (
            topics.BASE_ACCELERATION, topics.TIP_DISPLACEMENT_TRUE, topics.SENSOR_CHARGE))
        self.sample_publishers = [p for p in self.publishers
                                  if p.topic_name in {t.name for t in SAMPLE_TOPICS}]
        self.applied_sub = self.subscribe_scalar(topics.ACTUATOR_APPLIED, self._on_applied)
        self.recorded_ns, self.recorder_paced, self._held, self._finishing = 0, False, False, False
        if self.lockstep:
            self.subscribe_clock(topics.RECORDER_PROGRESS, self._on_recorded)
            self._watch_timer = self.steady_timer(_watch_period_s(self.timeout_s),
                                                  self._lockstep_watch)
        else:  # the sample clock starts with the run: waiting, it would poll at its rate
            self._start_timer = self.steady_timer(START_POLL_S, self._start_realtime)
        self.publish_diagnostics_every(1.0, self._status)
        self.accept_runtime_changes()

    def apply(self, values):
        self.rig.disturbance.configure(self._disturbance_spec(values))
        self.duration_s = values['duration_s']
        self.timeout_s = values['lockstep_timeout_s']
        self.start_delay_s = values['start_delay_s']
        self.daq.periods = values['daq_watchdog_periods']
        self.daq.timeout_s = daq_wall_timeout_s(self.daq.periods, self.rig.sample_rate_hz,
                                                self.timeout_s)
        if self._watch_timer is not None:  # a new lockstep_timeout_s is watched for at once
            self._watch_timer.timer_period_ns = round(_watch_period_s(self.timeout_s) * 1e9)

    def _disturbance_spec(self, values):
        return disturbance_spec(values, self.model)

    # -- stepping --------------------------------------------------------------------
    def _graph_ready(self):
        """Every link of the loop discovered (and the ``wait_for_subscribers`` recorders
        matched to every publisher), then ``start_delay_s`` for the matching.

        A sample lost to a late match would be a deadline miss, so lockstep runs start
        only once the whole chain is there.
        """
        links = all(self.count_publishers(t.name) and self.count_subscribers(t.name)
                    for t in LOOP_TOPICS)
        complete = links and self.subscribers_ready(self.sample_publishers)
        # said on /diagnostics until the start: what a user (or a test) sees it wait for
        self.waiting_for = ('start_delay_s' if complete else 'wait_for_subscribers' if links
                            else 'the loop\'s nodes')
        self._say_what_holds_the_start(links and not complete)
        if not complete:
            self._ready_since = None
        elif self._ready_since is None:
            self._ready_since = time.monotonic()
        return complete and time.monotonic() - self._ready_since >= self.start_delay_s

    def _say_what_holds_the_start(self, holding):
        """Once, if the subscribers have held the start for SUBSCRIBERS_PATIENCE_S: which
        recorder matched what, or which publisher is short of the subscribers it sees."""
        if not holding:
            self._held_since = None
        elif self._held_since is None:
            self._held_since = time.monotonic()
        elif not self._held_said and time.monotonic() - self._held_since > SUBSCRIBERS_PATIENCE_S:
            self._held_said = True
            self.get_logger().warn(
                f'waiting {SUBSCRIBERS_PATIENCE_S:g} s for wait_for_subscribers: '
                f'{self.subscribers_detail(self.sample_publishers)}')

    def _publish_sample(self):
        """The loop's inputs at t_k: the scan tick, then the sensor charge."""
        self._sample = self.rig.sample()
        stamp = self._sample.k * self.period_ns
        self.sample_clock_pub.publish(cdr.pack_clock(stamp))
        self._sent_at = time.monotonic()
        self.daq.ask(self._sent_at)
        self.answered = False
        self.charge_pub.publish(self._sample.sensor_charge_c, stamp)

    def _publish_observations(self, sample):
        """What only watchers use (laser, recorders, node clocks), stamped t_k but sent
        off the loop's critical path: in one process callbacks run in arrival order, and
        in separate ones the next sample should leave first."""
        stamp = sample.k * self.period_ns
        if sample.k % self.clock_decimation == 0:
            self.clock_pub.publish(cdr.pack_clock(stamp))
        self.base_pub.publish(sample.base_acceleration_m_per_s2, stamp)
        self.tip_pub.publish(sample.tip_displacement_m, stamp)
        self._observed_k = sample.k

    def _advance(self):
        if not self.answered:
            self.deadline_misses += 1
        served = self._sample
        self.rig.advance(self.daq.output(time.monotonic()))
        self.rate.tick()
        finished = self.duration_s and self.rig.time_s >= self.duration_s
        if not finished:
            self._publish_sample()
        if self._observed_k != served.k:
            self._publish_observations(served)
        if finished:
            self._finish()

    def _finish(self):
        """End the run once an acknowledging recorder has written its last sample."""
        self._finishing = not self._recorded((self.rig.k - 1) * self.period_ns)
        if self._finishing:
            return
        wall_s = time.monotonic() - self._started_at
        self.get_logger().info(
            f'finished: {self.rig.k} samples in {wall_s:.3f} s wall '
            f'({self.rig.k / wall_s:.0f} samples/s), {self.deadline_misses} deadline misses')
        self._report_misses()
        self.finished.set_result(True)

    def _on_applied(self, stamp_ns, applied_v, _):
        self._answered_at = time.monotonic()
        self.daq.write(applied_v)
        if self._sent_at is None or stamp_ns != self.rig.k * self.period_ns:
            return  # a late answer (its sample was already stepped) or before the start
        self.answered = True
        self.latency.add(time.monotonic() - self._sent_at)
        if not self.lockstep:
            self._publish_observations(self._sample)  # in the time left before the tick
        elif not self.finished.done() and not self._finishing:
            self._held = not self._recorded((self.rig.k - RECORDER_WINDOW) * self.period_ns)
            if not self._held:
                self._advance()

    def _recorded(self, stamp_ns):
        """No recorder acknowledges (decided at the start), or it has written every
        per-sample topic up to the sample stamped ``stamp_ns``."""
        return not self.recorder_paced or self.recorded_ns >= stamp_ns

    def _on_recorded(self, stamp_ns):
        self.recorded_ns = max(self.recorded_ns, stamp_ns)
        if self._finishing:
            self._finish()
        elif self._held and self._recorded((self.rig.k - RECORDER_WINDOW) * self.period_ns):
            self._held = False
            self._advance()

    def _start_if_ready(self):
        if self._sent_at is None and self._graph_ready():
            self._started_at = time.monotonic()
            self._answering = ', '.join(sorted({info.node_name for info in
                                                self.get_publishers_info_by_topic(
                                                    topics.ACTUATOR_APPLIED.name)}))
            self.recorder_paced = self.lockstep and \
                self.count_publishers(topics.RECORDER_PROGRESS.name) > 0
            self._publish_sample()
        return self._sent_at is not None

    def _lockstep_watch(self):
        if not self._start_if_ready() or self.finished.done():
            return
        waited_s = time.monotonic() - self._sent_at
        if (self._held or self._finishing) and waited_s > RECORDER_PATIENCE_S:
            self._held = self.recorder_paced = False  # a recorder must not stall the run
            # nor its end: one that stopped acknowledging progress will not acknowledge the
            # last samples either (a dead one stays matched for its DDS lease, 20 s)
            self.finish_ack_wait_s = STOP_ACK_WAIT_S
            self.get_logger().warn(f'the bag recorder has not acknowledged for '
                                   f'{RECORDER_PATIENCE_S} s: going on without waiting for it')
            if self._finishing:
                self._finish()
            else:
                self._advance()
        elif not self._held and not self._finishing and waited_s > self.timeout_s:
            self._advance()

    def _start_realtime(self):
        """Once the graph is ready, sample 0 is out: the sample clock takes over."""
        if self._start_if_ready():
            self._start_timer.cancel()
            self.destroy_timer(self._start_timer)
            self.steady_timer(1.0 / self.rig.sample_rate_hz, self._realtime_tick)

    def _realtime_tick(self):
        if not self.finished.done():
            self._advance()

    # -- diagnostics -----------------------------------------------------------------
    def _too_many_misses(self):
        """Real time only: a lockstep miss is a timeout, and the run stays deterministic."""
        return (not self.lockstep and self.rig.k >= MIN_SAMPLES_JUDGED
                and self.deadline_misses > MAX_MISS_FRACTION * self.rig.k)

    def _report_misses(self):
        """Say once, loudly, that a real-time run is not keeping up."""
        if self._miss_reported or not self._too_many_misses():
            return
        self._miss_reported = True
        self.get_logger().error(
            f'real-time run is not real time: {self.deadline_misses} of {self.rig.k} deadlines '
            f'missed ({100 * self.deadline_misses / self.rig.k:.1f} %, more than '
            f'{100 * MAX_MISS_FRACTION:.0f} %) at {self.rig.k / self._run_wall_s():.0f} '
            f'samples/s for {self.rig.sample_rate_hz:.0f} Hz; use lockstep for results')

    def _run_wall_s(self):
        return max(time.monotonic() - self._started_at, 1e-9)

    def _status(self):
        values = {'rate_hz': f'{self.rate.rate_hz():.1f}', 'sample': self.rig.k,
                  'sim_time_s': f'{self.rig.time_s:.4f}', 'deadline_misses': self.deadline_misses,
                  'deadline_miss_fraction': f'{self.deadline_misses / max(self.rig.k, 1):.4f}',
                  'held_voltage_v': self.rig.held_voltage_v,
                  'daq_watchdog_tripped': self.daq.tripped, 'daq_watchdog_trips': self.daq.trips}
        if self._sent_at is None:
            values['waiting_for'] = self.waiting_for
            if self.waiting_for == 'wait_for_subscribers':
                values['waiting_detail'] = self.subscribers_detail(self.sample_publishers)
        if self.latency.count:
            values.update({f'latency_p{q}_s': f'{self.latency.percentile(q):.6f}'
                           for q in (50, 99)})
        self._report_misses()
        silent_s = self._report_silence()
        warnings = []
        if silent_s is not None:
            values['no_answer_s'] = f'{silent_s:.1f}'
            warnings.append(f'no answer from {self._answering} for {silent_s:.1f} s')
        errors = []  # each one said, not the first only (a driver that cannot keep up trips both)
        if self.daq.tripped:
            errors.append(f'DAQ watchdog: {self._daq_trip()}')
        if self._too_many_misses():
            errors.append(f'not real time: {self.deadline_misses} deadline misses of '
                          f'{self.rig.k}')
        if errors:
            return DiagnosticStatus.ERROR, '; '.join(errors + warnings), values
        level = (DiagnosticStatus.WARN if self.deadline_misses or warnings
                 else DiagnosticStatus.OK)
        return level, '; '.join(warnings + [f'{self.deadline_misses} deadline misses']), values

    def _silent_s(self):
        """Wall time [s] the current sample has waited for the driver since its last answer
        (to whichever sample), or None while nothing is waited for."""
        if self._sent_at is None or self.answered or self.finished.done():
            return None
        return time.monotonic() - (self._answered_at or self._started_at)

    def _daq_trip(self):
        return (f'no answer from {self._answering} for {self.daq.periods} periods or '
                f'{self.daq.timeout_s:g} s, 0 V on the beam')

    def _report_silence(self):
        """How long [s] the driver has been silent, once it is longer than a lockstep
        timeout (else None); said in the log when it starts, when the DAQ watchdog trips
        and when the driver answers again."""
        silent_s = self._silent_s()
        silent = silent_s is not None and silent_s > self.timeout_s
        log = self.get_logger()
        if silent and not self._silence_logged:
            self._silence_logged = True
            log.warn(f'no answer from {self._answering} for {silent_s:.1f} s: the DAQ holds '
                     f'{self.rig.held_voltage_v:g} V, then 0 V after {self.daq.periods} '
                     f'periods or {self.daq.timeout_s:g} s without an answer')
        elif self._silence_logged and self.answered:
            self._silence_logged = False
            log.info(f'{self._answering} answers again')
        if self.daq.trips > self._trips_logged:
            self._trips_logged = self.daq.trips
            log.error(f'DAQ watchdog: {self._daq_trip()}')
        return silent_s if silent else None


# An acknowledging recorder (started before the run) paces lockstep: sim_node stays at most
# this many samples ahead of what it has written, well inside the publishers' histories
# (CONTROL_QOS depth 2000) and the recorder's shared-memory queue, so a recorder that stalls
# pauses the run and loses nothing.
RECORDER_WINDOW = 10
# A sample the recorder's DDS reader missed (its process stalled) is sent again at the
# publisher's next heartbeat (Fast DDS: every 3 s): the run waits that long for it, and no
# longer than the driver's scan watchdog allows (scan_timeout_s, 5 s by default): a run held
# past it faults the driver, and a dead recorder would leave the rest of the run uncontrolled.
RECORDER_PATIENCE_S = 4.0
# A real-time run checks that its graph is there this often until it starts; checked at the
# sample rate (2 kHz), a waiting sim_node took a quarter of a core.
START_POLL_S = 0.01
# A start held this long [s] by the subscribers is said once in the log, with what holds it
# (a recorder's match that never came held a run beside a busy loop for 120 s, unsaid).
SUBSCRIBERS_PATIENCE_S = 10.0


def _watch_period_s(lockstep_timeout_s):
    """Period [s] of the lockstep watch: a timeout is noticed within a quarter of it."""
    return min(lockstep_timeout_s / 4, 0.05)


def main(args=None):
    main_for(SimNode, args=args)


if __name__ == '__main__':
    main()
