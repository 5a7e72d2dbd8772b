"""Running an experiment on the live node graph: composed in one process, lockstep.

The one module of the experiments package that imports rclpy. A :class:`Run` says what to
drive; :func:`run` builds the rig's nodes (sim_node, sensor_acquisition, tip_laser,
actuator_driver) with the run's overrides, puts either an excitation node (identification:
it answers every /sensor/voltage sample with the chirp, in place of the PPF) or the PPF
controller with its command relayed through the excitation node (which adds an injected
voltage) in front of the driver, spins until sim_node's duration ends and returns the
signals recorded in the run's bag.

The signals are recorded by a bag_recorder node composed in the same executor, and the
analyses read them back from that bag (:func:`read_bag`), as they would read a bag of the
rig. sim_node's ``damping.zeta1`` sets the structural damping of mode 1.
"""
import dataclasses
import math
import os
import signal
import tempfile
import threading

import numpy as np
import rclpy.logging
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from shearpiezo_ros import paths, topics
from shearpiezo_ros.nodes import common, graph_nodes

# What the analyses read back from a run's bag (every scalar of the loop but the true tip
# displacement and the sensor charge, which a rig cannot measure).
RECORDED = (topics.BASE_ACCELERATION, topics.SENSOR_VOLTAGE, topics.TIP_LASER,
            topics.ACTUATOR_COMMAND, topics.ACTUATOR_APPLIED)
# The bag holds these and every node's parameters (the parameter log: what ran, and each
# change stamped with the sample it acts from). Recording every topic of the graph costs
# a third more wall time per run; these are what the analyses and a reader need.
BAG_TOPICS = (*RECORDED, topics.PARAMETER_LOG)
RECORDER_NAME = 'experiment_recorder'
# Their info lines (start, finish, bag closed) would break into the progress bar; warnings
# and errors still show.
QUIET_LOGGERS = ('sim_node', RECORDER_NAME)
STEADY = Clock(clock_type=ClockType.STEADY_TIME)


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of the graph.

    Attributes
    ----------
    duration_s : float
        Simulated seconds.
    sample_rate_hz : float
        The graph's sample rate (every node's read-only ``sample_rate_hz``).
    zeta1 : float or None
        Damping ratio of mode 1 (None: the model file's).
    disturbance : dict
        sim_node's ``disturbance.<field>`` values (without the prefix).
    excitation_v : ndarray or None
        Voltage added at the actuator command for sample k (0 after its end).
    ppf : dict or None
        ppf_controller parameters; None runs without it (open loop, the excitation alone).
    switches : tuple of (float, dict)
        (time [s], ppf parameters) set in-process on the first sample at or after the time.
    bag : shearpiezo_ros.experiments.outputs.BagOut or None
        Where the run's bag goes and how it is compressed; it is written beside its place
        and moved there only once the run completed. None: the bag is scratch (not
        compressed), deleted once read back.
    on_loop : bool or REAL_TIME
        True: run on the rig loop (:mod:`.loop_runner`, the same samples bit for bit) as
        fast as the cores go instead of the graph; :data:`.real_time.REAL_TIME`: on the
        loop paced to the sample rate.
    before_start : callable or None
        ``before_start(node)``, called in a thread once the graph is up and before the
        first sample (the loop starts only after it returns); ``node`` is an rclpy node
        the graph's executor spins (for service clients, e.g. ParameterClient(node=...)).
    """

    duration_s: float
    sample_rate_hz: float = 2000.0
    zeta1: float = None
    disturbance: dict = dataclasses.field(default_factory=dict)
    excitation_v: np.ndarray = None
    ppf: dict = None
    switches: tuple = ()
    before_start: object = None
    bag: object = None
    on_loop: object = False


class ExcitationNode(Node):
    """Answers each sample with the PPF command (if relaying) plus the excitation of the
    sample, stamped with the sample's stamp, as ppf_controller answers.

    Its command publisher is created only when :meth:`open` is called: sim_node starts its
    lockstep only when every link of the loop has a publisher, so until then the graph is
    up and waits (what ``Run.before_start`` uses).
    """

    def __init__(self, excitation_v, sample_rate_hz, relay, **kwargs):
        super().__init__('experiment_excitation', **kwargs)
        self.finished = Future()  # never done: runs as long as the graph
        self._u = np.zeros(0) if excitation_v is None else np.asarray(excitation_v, float)
        self._period_ns = 1e9 / sample_rate_hz
        self._relay = relay
        self._publisher = None
        self._opened = threading.Event()
        self._signals_wrapped = False
        source = topics.EXPERIMENT_PPF_COMMAND if relay else topics.SENSOR_VOLTAGE
        self.create_subscription(source.type, source.name,
                                 topics.scalar_callback(self._on_sample), source.qos, raw=True)
        self._poll = self.create_timer(0.02, self._open_when_asked, clock=STEADY)

    def open(self):
        """Let the loop start (thread-safe: the publisher is made in the executor)."""
        self._opened.set()

    def _stop_on_signals(self):
        """Also end the spin through this node's ``finished`` on SIGINT/SIGTERM.

        While lockstep keeps events flowing, EventsExecutor's spin_until_future_complete
        does not return at its timeout, so the flag that spin_nodes' own handlers set is
        not seen until the run ends; a done ``finished`` future ends the spin at once.
        Called from the executor, i.e. after spin_nodes installed its handlers (which it
        restores afterwards, replacing these).
        """
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous = signal.getsignal(sig)

            def handler(signum, frame, previous=previous):
                if callable(previous):
                    previous(signum, frame)
                if not self.finished.done():
                    self.finished.set_result(True)
            signal.signal(sig, handler)

    def _open_when_asked(self):
        if not self._signals_wrapped:
            self._signals_wrapped = True
            self._stop_on_signals()
        if self._opened.is_set():
            self._poll.cancel()
            self._publisher = topics.ScalarPublisher(self.create_publisher(
                topics.ACTUATOR_COMMAND.type, topics.ACTUATOR_COMMAND.name,
                topics.ACTUATOR_COMMAND.qos))

    def _on_sample(self, stamp_ns, value, _):
        k = int(round(stamp_ns / self._period_ns))
        extra = self._u[k] if k < self._u.size else 0.0
        self._publisher.publish((value if self._relay else 0.0) + extra, stamp_ns)

    def on_shutdown(self):
        """Nothing to release: the driver's watchdog takes the actuator to 0 V."""


def recorder(bag_path, chunk_compression, recorded=BAG_TOPICS):
    """A bag_recorder node writing ``recorded`` to a new bag at ``bag_path`` (MCAP, its
    chunks compressed as ``chunk_compression`` says), composed in the run's executor; it
    closes the bag when the graph stops."""
    from shearpiezo_ros.nodes.bag_recorder import BagRecorder
    names = ','.join(t.name for t in recorded)
    return BagRecorder(parameter_overrides=overrides({
        'output': str(bag_path), 'topics': names, 'chunk_compression': chunk_compression}),
                       cli_args=['--ros-args', '-r', f'__node:={RECORDER_NAME}'])


class LastSamples(Node):
    """Holds the recorder open until the run's last samples are in its bag.

    When sim_node's duration ends the spin stops with the last sample's answers still
    queued in the other nodes (the tip laser's last reading, for one); bag_recorder's own
    drain ends once no message came for it for a moment, which may be before those
    callbacks ran. Placed just before the recorder, this node's shutdown spins the executor
    until the recorder holds ``samples`` messages of each of :data:`RECORDED` (or
    ``timeout_s``), and only when the run completed (a stopped run stops at once).
    """

    def __init__(self, recorder, samples, completed, timeout_s=2.0):
        super().__init__('experiment_last_samples')
        self.finished = Future()  # never done: runs as long as the graph
        self._recorder, self._samples = recorder, samples
        self._completed, self._timeout_s = completed, timeout_s

    def _fewest(self):
        return min(self._recorder.writer.counts[t.name] for t in RECORDED)

    def on_shutdown(self):
        if not self._completed():
            return
        deadline = STEADY.now().nanoseconds + self._timeout_s * 1e9
        while self._fewest() < self._samples and STEADY.now().nanoseconds < deadline:
            self.executor.spin_once(timeout_sec=0.01)


def read_bag(bag_path, recorded=RECORDED):
    """{topic name: (time_s, values)} of ``recorded``, from the bag, in stamp order."""
    from shearpiezo_ros.bag.reader import open_bag
    out = {}
    for name, rows in open_bag(bag_path).scalars_many([t.name for t in recorded]).items():
        order = np.argsort(rows.stamp_ns, kind='stable')
        out[name] = (rows.stamp_ns[order] * 1e-9, rows.value[order])
    return out


def _progress_timer(node, recorder, duration_s, progress):
    def report():
        progress(min(1.0, recorder.latest_ns * 1e-9 / duration_s))
    node.create_timer(0.25, report, clock=STEADY)


def _switcher(node, ppf, switches):
    """Set ``switches`` on ``ppf`` on the first sensor charge at or after each time."""
    pending = sorted(switches, key=lambda s: s[0])

    def on_charge(stamp_ns, _value, _flag):
        while pending and stamp_ns >= pending[0][0] * 1e9:
            ppf.set_parameters([Parameter(k, value=v) for k, v in pending.pop(0)[1].items()])
    node.create_subscription(topics.SENSOR_CHARGE.type, topics.SENSOR_CHARGE.name,
                             topics.scalar_callback(on_charge), topics.SENSOR_CHARGE.qos,
                             raw=True)


def overrides(values):
    """rclpy Parameters of ``{name: value}``."""
    return [Parameter(k, value=v) for k, v in values.items()]


def sim_overrides(spec):
    """sim_node's values for ``spec``: lockstep, its duration, disturbance and damping."""
    sim = {'lockstep': True, 'duration_s': float(spec.duration_s),
           **{f'disturbance.{k}': v for k, v in spec.disturbance.items()}}
    if spec.zeta1 is not None:  # sim_node re-discretises the model with it at start
        sim['damping.zeta1'] = float(spec.zeta1)
    if 'disturbance.mode' not in sim:
        sim['disturbance.mode'] = 'off'
    return sim


def run(spec, progress=None):
    """Run the graph once as ``spec`` says.

    Parameters
    ----------
    spec : Run
    progress : callable, optional
        ``progress(fraction)`` a few times a second (simulated time / duration).

    Returns
    -------
    dict
        {topic name: (time_s, values)} of :data:`RECORDED`, and 'wall_s' (spin time).

    Raises
    ------
    KeyboardInterrupt
        If SIGINT or SIGTERM stopped the graph before sim_node's duration ended.
    """
    if spec.on_loop:
        from shearpiezo_ros.experiments import loop_runner
        return loop_runner.run(spec, progress)
    scratch_parent = None
    if spec.bag is not None:  # the scratch bag beside its place: moved there by a rename
        scratch_parent = os.path.dirname(os.path.abspath(spec.bag.path))
        os.makedirs(scratch_parent, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix='.shearpiezo_run_', dir=scratch_parent) as tmp:
        scratch = os.path.join(tmp, 'bag')
        wall_s, completed, error = _spin(spec, scratch, progress)
        if error:
            raise error[0]
        if not completed:  # SIGINT or SIGTERM stopped the spin: stop the whole experiment
            raise KeyboardInterrupt
        out = read_bag(scratch)
        if spec.bag is not None:
            os.rename(scratch, spec.bag.path)
    out['wall_s'] = wall_s
    return out


def _spin(spec, bag_path, progress):
    """Build the graph, spin it to its end; (wall time [s], completed, [hook error])."""
    rate = [Parameter('sample_rate_hz', value=float(spec.sample_rate_hz))]
    sim = sim_overrides(spec)
    with graph_nodes.initialised(paths.config_path('sim_rig.yaml')):
        for name in QUIET_LOGGERS:
            rclpy.logging.set_logger_level(name, rclpy.logging.LoggingSeverity.WARN)
        nodes = [cls(parameter_overrides=rate) for cls in (
            graph_nodes.ActuatorDriver, graph_nodes.SensorAcquisition, graph_nodes.TipLaser)]
        sim_node = graph_nodes.SimNode(parameter_overrides=rate + overrides(sim))
        nodes.append(sim_node)
        excitation = ExcitationNode(spec.excitation_v, spec.sample_rate_hz,
                                    relay=spec.ppf is not None)
        nodes.append(excitation)
        ppf = None
        if spec.ppf is not None:
            remap = f'{topics.ACTUATOR_COMMAND.name}:={topics.EXPERIMENT_PPF_COMMAND.name}'
            ppf = graph_nodes.PpfControllerNode(parameter_overrides=rate + overrides(spec.ppf),
                                                cli_args=['--ros-args', '-r', remap])
            nodes.append(ppf)
        rec = recorder(bag_path, 'none' if spec.bag is None else spec.bag.chunk_compression)
        samples = int(math.floor(spec.duration_s * spec.sample_rate_hz))
        nodes += [LastSamples(rec, samples, sim_node.finished.done), rec]
        if progress is not None:
            _progress_timer(excitation, rec, spec.duration_s, progress)
        if spec.switches:
            _switcher(excitation, ppf, spec.switches)
        thread = _start_hook(spec.before_start, excitation, excitation)
        started = STEADY.now().nanoseconds
        common.spin_nodes(nodes, 'events')  # the recorder closes its bag as it stops
        wall_s = (STEADY.now().nanoseconds - started) * 1e-9
        if progress is not None:
            progress(1.0)
        if thread is not None:
            thread.join(timeout=1.0)
        completed = sim_node.finished.done()
    return wall_s, completed, thread.error if thread is not None else []


class _Hook(threading.Thread):
    def __init__(self, hook, excitation, node):
        super().__init__(daemon=True)
        self.hook, self.excitation, self.node, self.error = hook, excitation, node, []

    def run(self):
        try:
            self.hook(self.node)
        except Exception as error:  # reported by run() once the graph has stopped
            self.error.append(error)
            self.excitation.finished.set_result(True)  # ends the spin
            return
        self.excitation.open()


def _start_hook(hook, excitation, node):
    if hook is None:
        excitation.open()
        return None
    thread = _Hook(hook, excitation, node)
    thread.start()
    return thread


def samples(recording, topic, sample_rate_hz, duration_s):
    """A recorded topic on samples 0..n-1 (NaN where no sample arrived)."""
    from shearpiezo_ros.experiments.identify import on_samples
    t, x = recording[topic.name]
    return on_samples(t, x, sample_rate_hz, int(math.floor(duration_s * sample_rate_hz)))
