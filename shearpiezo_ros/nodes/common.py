"""What every node shares: parameter declaration with descriptors, topic wiring from
``topics``, validated runtime parameter changes, diagnostics, params files checked against
the declarations, and a spin loop that stops cleanly on SIGINT/SIGTERM/SIGHUP with either
executor, however busy.
"""
import gc
import os
import signal
import sys
import time
import zlib

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from shearpiezo_ros import claims, params_files, signals, topics
from shearpiezo_ros.nodes.parameter_log import ParameterLog
from shearpiezo_ros.nodes.start_condition import NamedSubscribers
from shearpiezo_ros.param_values import TYPE_NAMES, Bounds
from shearpiezo_ros.sample_sync import DEFAULT_SAMPLE_RATE_HZ, SampleRateCheck

STEADY = ClockType.STEADY_TIME
SWITCH_INTERVAL_S = 2e-4  # GIL hand-over request interval while the graph spins
# After a finished run: a recorder gets its last samples, even seconds behind on a loaded
# machine (measured on Kilted: 450 samples of 1000 still unread when sim_node ended).
FINISH_ACK_WAIT_S = 10.0
STOP_ACK_WAIT_S = 0.2  # after a stop signal: the whole graph stops within 2 s


class RigNode(Node):
    """A node whose parameters are validated by its core before they take effect.

    Subclasses declare parameters with :meth:`declare`, build their core, call
    :meth:`accept_runtime_changes`, and implement ``apply(values)``,
    which builds the core objects from a full ``{name: value}`` dict and raises ValueError
    (naming the field) when the combination is invalid; then nothing changes.
    """

    SAMPLE_STAMPED_PARAMETERS = False  # True: the node calls parameter_log.at_sample
    finish_ack_wait_s = FINISH_ACK_WAIT_S  # how long a finished run waits for acknowledgements
    # In loop mode (shearpiezo_ros.nodes.rig_loop) the rig loop steps this node's cores:
    # accepted changes and service calls go to it, diagnostics come from it.
    loop_link = None

    def __init__(self, name, **kwargs):
        super().__init__(name, **kwargs)
        # graph up refuses to start beside it at once, without waiting on DDS discovery
        self._name_claim = claims.claim_node(self.get_name())
        self._declared = []
        self._bounds = {}  # name -> Bounds
        self.finished = Future()  # done when the node's run is over (sim_node's duration)
        self.failure = ''  # why the node stopped its run (see fail)
        self._declare_checked('executor', 'events', ParameterDescriptor(
            description="'events' (rclpy.experimental.EventsExecutor) or 'single'",
            read_only=True))

    def destroy_node(self):
        if self._name_claim is not None:
            self._name_claim.close()
        super().destroy_node()

    # -- parameters ------------------------------------------------------------------
    def declare(self, name, default, description, *, read_only=False, bounds=None,
                constraints=''):
        """Declare a parameter with a descriptor; ``bounds`` = (low, high) inclusive, or a
        :class:`Bounds` with open ends; ``constraints``: what else the node checks, in
        words (the descriptor's ``additional_constraints``)."""
        descriptor = ParameterDescriptor(description=description, read_only=read_only,
                                         additional_constraints=constraints)
        if bounds is not None:
            bounds = bounds if isinstance(bounds, Bounds) else Bounds(*bounds)
            self._bounds[name] = bounds
        if bounds is not None and isinstance(default, float):
            from_value, to_value = bounds.declared()
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=from_value, to_value=to_value)]
        elif bounds is not None and isinstance(default, int) and not isinstance(default, bool):
            descriptor.integer_range = [
                IntegerRange(from_value=int(bounds.low), to_value=int(bounds.high), step=1)]
        self._declare_checked(name, default, descriptor)
        self._declared.append(name)

    def _declare_checked(self, name, default, descriptor):
        """declare_parameter, with an integer override widened for a double (``gain: 1``)
        and a refused override as one ValueError line naming parameter, value and range
        (the caller names the node)."""
        override = self._parameter_overrides.get(name)
        if (override is not None and isinstance(default, float)
                and override.type_ == Parameter.Type.INTEGER):
            override = self._parameter_overrides[name] = Parameter(
                name, value=float(override.value))
        if override is not None and (reason := self._out_of_bounds(override)):
            raise ValueError(reason)  # exactly: rclpy's range check has a tolerance
        try:
            self.declare_parameter(name, default, descriptor)
        except InvalidParameterTypeException:
            given = getattr(override, 'value', default)
            raise ValueError(
                f"parameter '{name}' must be a "
                f"{TYPE_NAMES.get(type(default), type(default).__name__)}, got {given!r} "
                f"({TYPE_NAMES.get(type(given), type(given).__name__)})") from None

    def _out_of_bounds(self, parameter):
        """The reason ``parameter``'s value is outside its declared bounds, or ''."""
        bounds, value = self._bounds.get(parameter.name), parameter.value
        if (bounds is None or isinstance(value, bool)
                or not isinstance(value, (int, float)) or value in bounds):
            return ''
        return f"parameter '{parameter.name}' = {value!r}: the allowed range is {bounds}"

    def declared_names(self):
        """Every parameter this node declares (the schema its params-file section is
        checked against), the ones rclpy declares for every node included."""
        return set(self._parameters)

    def declare_sample_rate(self):
        """The control rate every sample-driven node shares (fixed while running)."""
        self.declare('sample_rate_hz', DEFAULT_SAMPLE_RATE_HZ, 'control rate [Hz], the scan '
                     "clock's", read_only=True, bounds=(1.0, 100000.0))

    def _rate_checked(self, topic, callback):
        """``callback`` for each sample of ``topic`` while its stamps agree with
        ``sample_rate_hz``; at the first that disagrees the node fails (see :meth:`fail`)
        and no sample is passed on any more."""
        check = SampleRateCheck(self.get_parameter('sample_rate_hz').value, topic.name)

        def checked(stamp_ns, *rest):
            if not check.done and not check.on_stamp(stamp_ns):
                self.fail(check.reason)
            if not check.reason:
                callback(stamp_ns, *rest)

        return checked

    def fail(self, reason):
        """End the node's run: :func:`spin_nodes` stops every node it spins and raises
        :class:`RunFailed` with ``reason``."""
        if not self.failure:
            self.failure = reason
        if not self.finished.done():
            self.finished.set_result(True)

    def declare_backend(self):
        """Which hardware a rig node talks to; see ``shearpiezo_ros.hardware``."""
        self.declare('backend', 'simulation', "hardware backend ('simulation')", read_only=True)

    def accept_runtime_changes(self):
        """From now on, parameter changes go through ``apply``; call at the end of __init__."""
        self.parameter_log = ParameterLog(self)  # the values now, then every change
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def values(self):
        return {name: self.get_parameter(name).value for name in self._declared}

    def _on_set_parameters(self, changes):
        candidate = {**self.values(), **{p.name: p.value for p in changes}}
        try:
            self.apply(candidate)
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.parameter_log.accepted(changes)
        if self.loop_link is not None:
            self.loop_link.apply(self.get_name(), candidate)
        return SetParametersResult(successful=True)

    def set_parameters_atomically(self, parameter_list):
        """As rclpy's, but a name the node does not declare is refused with a reason naming
        it (rclpy's own reason, which ``ros2 param set`` prints, lists no name)."""
        undeclared = [p.name for p in parameter_list if not self.has_parameter(p.name)]
        if undeclared:
            names = ', '.join(repr(name) for name in undeclared)
            return SetParametersResult(successful=False, reason=(
                f'parameter {names} is not declared on {self.get_fully_qualified_name()}'))
        outside = [reason for reason in map(self._out_of_bounds, parameter_list) if reason]
        if outside:
            return SetParametersResult(successful=False, reason=outside[0])
        return super().set_parameters_atomically(parameter_list)

    def apply(self, values):
        raise NotImplementedError

    # -- topics ----------------------------------------------------------------------
    def publisher(self, topic):
        return self.create_publisher(topic.type, topic.name, topic.qos)

    def scalar_publisher(self, topic):
        return topics.ScalarPublisher(self.publisher(topic))

    def subscribe(self, topic, callback):
        return self.create_subscription(topic.type, topic.name, callback, topic.qos)

    def subscribe_scalar(self, topic, callback, rate_checked=False):
        """``callback(stamp_ns, value, flag)`` per sample, decoded straight from the bytes;
        ``rate_checked``: the node's run ends if the stamps disagree with its rate."""
        if rate_checked:
            callback = self._rate_checked(topic, callback)
        return self.create_subscription(topic.type, topic.name,
                                        topics.scalar_callback(callback), topic.qos, raw=True)

    def subscribe_clock(self, topic, callback, rate_checked=False):
        """``callback(stamp_ns)`` per Clock message, decoded straight from the bytes;
        ``rate_checked`` as for :meth:`subscribe_scalar`."""
        if rate_checked:
            callback = self._rate_checked(topic, callback)
        return self.create_subscription(topic.type, topic.name, topics.clock_callback(callback),
                                        topic.qos, raw=True)

    def declare_wait_for_subscribers(self, what):
        """The ``wait_for_subscribers`` parameter: node names (bag recorders) that must be
        able to receive everything from ``what`` on (see :mod:`.start_condition`)."""
        self.declare('wait_for_subscribers', '', 'comma-separated node names (a bag recorder) '
                     f'that must be matched to every publisher of its topics before {what}',
                     read_only=True)
        text = self.get_parameter('wait_for_subscribers').value
        self._named_subscribers = NamedSubscribers(
            self, [n.strip().lstrip('/') for n in text.split(',') if n.strip()])

    def subscribers_ready(self, publishers):
        """The ``wait_for_subscribers`` nodes are ready, and every subscriber discovered on
        ``publishers``' topics is matched to them: discovery of a node comes before the
        matching of its endpoints, and a message published in between is lost to that
        subscriber. Every subscription QoS of the graph matches its RELIABLE, VOLATILE
        publishers, so the counts compare like with like."""
        return self._named_subscribers.ready() and not any(
            self._short_of_subscribers(publishers))

    def subscribers_detail(self, publishers):
        """What keeps :meth:`subscribers_ready` false, in words ('' when nothing does)."""
        unmatched = [f'{p.topic_name}: {matched} of the {seen} subscribers matched'
                     for p, matched, seen in self._short_of_subscribers(publishers)]
        return '; '.join(filter(None, [self._named_subscribers.unready_detail(), *unmatched]))

    def _short_of_subscribers(self, publishers):
        """(publisher, matched, seen), lazily, of each of ``publishers`` matched to fewer
        subscribers than the graph shows on its topic."""
        for p in publishers:
            matched, seen = p.get_subscription_count(), self.count_subscribers(p.topic_name)
            if matched < seen:
                yield p, matched, seen

    def steady_timer(self, period_s, callback):
        """A timer on the steady wall clock, independent of sim time."""
        return self.create_timer(period_s, callback, clock=Clock(clock_type=STEADY))

    # -- diagnostics -----------------------------------------------------------------
    def publish_diagnostics_every(self, period_s, status_fn):
        """Publish ``status_fn() -> (level, message, {key: value})`` on /diagnostics."""
        publisher = self.publisher(topics.DIAGNOSTICS)

        def publish():
            level, message, values = (status_fn() if self.loop_link is None
                                      else self.loop_link.status(self.get_name()))
            status = DiagnosticStatus(level=level, name=self.get_fully_qualified_name(),
                                      message=message, hardware_id='shearpiezo_rig')
            status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
            array = DiagnosticArray(status=[status])
            array.header.stamp = self.get_clock().now().to_msg()
            publisher.publish(array)

        # Each node starts at a phase of its own (from its name): composed nodes would
        # otherwise all build their reports within the same sample period.
        phase_s = period_s * (zlib.crc32(self.get_name().encode()) % 1000 + 1) / 1001

        def start():
            starter.cancel()
            self.steady_timer(period_s, publish)
            publish()

        starter = self.steady_timer(phase_s, start)

    def on_shutdown(self):
        """Called once before the node is destroyed; the driver uses it to go to 0 V."""


class RunFailed(ValueError):
    """A node ended its run for ``reason`` (:meth:`RigNode.fail`); ``node`` is its name."""

    def __init__(self, node, reason):
        super().__init__(f'{node}: {reason}')
        self.node, self.reason = node, reason


class RateMeter:
    """Samples per second over the last diagnostics period, on the steady clock."""

    def __init__(self):
        self.count = 0
        self._last_count = 0
        self._last_time = time.monotonic()

    def tick(self):
        self.count += 1

    def rate_hz(self):
        now = time.monotonic()
        rate = (self.count - self._last_count) / max(now - self._last_time, 1e-9)
        self._last_count, self._last_time = self.count, now
        return rate


def make_executor(kind):
    """'events' (about 2.5x less CPU, rclpy.experimental) or 'single' (SingleThreadedExecutor)."""
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor()
        except ImportError:  # older rclpy: fall back
            pass
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def spin_nodes(nodes, executor_kind='events'):
    """Spin until SIGINT/SIGTERM/SIGHUP or until a node's ``finished`` future is done,
    then let each node shut down cleanly. Returns the stop signal's number, or None when
    a node finished; raises :class:`RunFailed` when a node failed.

    EventsExecutor ignores SIGINT inside spin() and spin_until_future_complete() without a
    timeout never returns, so this loop spins in bounded slices (all callbacks of a slice
    run inside the executor, without a Python round trip per callback). A busy lockstep
    graph never lets a slice end on its timeout, though: the signal handler (run between
    two Python callbacks) therefore has the future the slice waits for completed
    (:class:`signals.CompleteOnSignal`).
    """
    finished = Future()
    stop = []
    # Before the executor exists: a Stopped raised between its creation and the try below
    # would leave it unshut, its C++ side running at exit.
    on_signal = signals.CompleteOnSignal(finished, stop)
    executor = make_executor(executor_kind)
    for node in nodes:
        executor.add_node(node)
        node.finished.add_done_callback(lambda _: finished.done() or finished.set_result(True))
    # Everything built so far lives as long as the nodes: keep it out of the collector's
    # sweeps, which would otherwise stall a sample now and then for milliseconds.
    gc.collect()
    gc.freeze()
    # rclpy's and Fast DDS's own threads take the GIL now and then; a callback waiting
    # for it should wait a fraction of a sample period, not Python's default 5 ms.
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        while not stop and rclpy.ok() and not finished.done():
            executor.spin_until_future_complete(finished, timeout_sec=0.05)
    finally:
        for node in nodes:
            node.on_shutdown()
        for _ in range(20):  # let shutdown messages leave before the publishers go
            executor.spin_once(timeout_sec=0.005)
        # A finished run waits for its last samples to be acknowledged; a stopped one only
        # briefly, as its peers are stopping too and would never acknowledge.
        failed = [(node.get_name(), node.failure) for node in nodes
                  if getattr(node, 'failure', '')]
        wait_until_acknowledged(nodes, STOP_ACK_WAIT_S if stop or failed else min(
            getattr(node, 'finish_ack_wait_s', FINISH_ACK_WAIT_S) for node in nodes))
        on_signal.restore()
        with signals.bounded_teardown():
            executor.shutdown(timeout_sec=1.0)
            for node in nodes:
                node.destroy_node()
    if failed:
        raise RunFailed(*failed[0])
    return stop[0] if stop else None


def wait_until_acknowledged(nodes, timeout_s=1.0):
    """Wait, at most ``timeout_s`` in all, until every reliable subscriber has acknowledged
    what the nodes published: a recorder then gets the last samples of a finished run,
    which the exit of the process would otherwise take with it."""
    deadline = time.monotonic() + timeout_s
    for publisher in (p for node in nodes for p in node.publishers):
        left_s = deadline - time.monotonic()
        if left_s <= 0 or not publisher.wait_for_all_acked(Duration(seconds=left_s)):
            return


def main_for(*node_classes, args=None):
    """Entry point body shared by every executable: init, build, check the params files,
    spin, shut down.

    A start-up failure with a reason (bad parameter, bad model file) is one line on stderr
    naming the executable, and exit status 2; a stop signal ends the process quietly (one
    line for a SIGINT during start-up). ``--strict`` (before ``--ros-args``) refuses a
    params file with entries the node would ignore; without it they are warnings.
    """
    argv = list(sys.argv if args is None else args)
    prog = os.path.basename(argv[0]) if argv else node_classes[0].__name__
    signals.say_where_a_crash_happened()
    signals.prepare_dds()
    previous = signals.install()  # until spin_nodes takes over: raise signals.Stopped
    nodes = None
    try:
        by_graph = signals.die_with_graph()
        signals.wait_for_go()
        # graph up has checked the file's sections: each is said once, not by every node
        nodes = start_nodes(prog, node_classes, argv, sections=not by_graph)
        signals.say_started()
        spin_nodes(nodes, nodes[0].get_parameter('executor').value)
    except signals.Stopped as stopped:
        if nodes is None and stopped.signum == signal.SIGINT:
            print(f'{prog}: interrupted during start-up', file=sys.stderr)
        raise SystemExit(stopped.exit_code) from None
    except RunFailed as failed:
        print(f'{prog}: error: {failed.reason}', file=sys.stderr)
        raise SystemExit(2) from None
    finally:
        signals.restore(previous)
        signals.bound_exit()
        rclpy.try_shutdown()


def strict_option(prog, argv):
    """Whether ``argv`` (a node's command line) holds ``--strict``: the one option a node
    takes besides its ROS arguments (``--ros-args ...``, up to a ``--``). ``--help`` prints
    the usage and exits; anything else is one line on stderr and SystemExit(2)."""
    usage = f'usage: {prog} [--strict] [--ros-args ROS_ARGUMENTS... [--]]'
    try:
        options = rclpy.utilities.remove_ros_args(argv)[1:]
    except RuntimeError as error:  # rcl's reason, without its source location
        _refuse(prog, f"bad ROS arguments: {str(error).split(', at ')[0]}", usage)
    for arg in options:
        if arg in ('-h', '--help'):
            print(f'{usage}\n  --strict  refuse params-file entries this node would ignore')
            raise SystemExit(0)
        if arg != '--strict':
            _refuse(prog, f"unrecognized argument '{arg}'", usage)
    return '--strict' in options


def _refuse(prog, reason, usage):
    shown = ''.join(c if c.isprintable() else repr(c)[1:-1] for c in reason)
    print(f'{prog}: error: {shown} ({usage})', file=sys.stderr)
    raise SystemExit(2)


def start_nodes(prog, node_classes, argv, sections=True):
    """rclpy initialised from ``argv`` and the nodes built and checked (the params files'
    sections too, if ``sections``); a failure with a reason is one line on stderr and
    SystemExit(2)."""
    paths = params_files.paths_in(argv)
    try:
        for path in paths:  # a broken file in one line, before rcl's multi-line report
            params_files.sections(path)
        strict = strict_option(prog, argv)  # rcl reads the params files here
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        nodes = [cls() for cls in node_classes]
        report_params_file_problems(prog, paths, nodes, strict, sections=sections)
        return nodes
    except (ValueError, RuntimeError, FileNotFoundError) as error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        raise SystemExit(2) from None


def report_params_file_problems(prog, paths, nodes, strict, sections=True):
    """Warn on stderr about entries of the params files at ``paths`` that ``nodes`` would
    ignore (and sections that name no node, if ``sections``); with ``strict``, refuse them
    (ValueError, one line)."""
    found = params_files.problems(paths, {node.get_name(): node.declared_names()
                                          for node in nodes},
                                    unknown_sections=sections)
    if strict and found:
        raise ValueError(found[0] + (f' (and {len(found) - 1} more)' if found[1:] else '')
                         + '; fix the file, or run without --strict')
    for line in found:
        print(f'{prog}: warning: {line}', file=sys.stderr)
