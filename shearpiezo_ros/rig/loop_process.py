"""The rig loop's own process: the cores, the backend and the pacing, and nothing of ROS.

Started by the ROS side (:mod:`shearpiezo_ros.nodes.rig_loop`) as
``python -m shearpiezo_ros.rig.loop_process SHARED_NAME SAMPLES``; everything else comes
through the shared block (:mod:`shearpiezo_ros.rig.handoff`): the ``start`` message with
every node's values, then parameter changes, service calls and ``stop``. Without rclpy in
this process no executor thread competes for its interpreter lock: the loop thread is the
only one. The ROS side's heartbeat is checked every period; silent for ``ros_timeout_s``
(killed, stopped, hung), it latches the driver's fault, which ramps to 0 V at the slew
limit while the loop goes on stepping the rig.
"""
import signal
import sys
import time

from shearpiezo_ros.rig import handoff
from shearpiezo_ros.rig import loop as rig_loop
from shearpiezo_ros.rig.cores import ppf_status
from shearpiezo_ros.rig.handoff import LOOP_ALIVE_NS, ROS_ALIVE_NS, SAMPLES_DONE

START_TIMEOUT_S = 60.0
RAMP_MARGIN = 100_000  # periods prepared beyond the run, for the ramp to 0 V after it
STATUS_PERIOD_S = 0.25  # diagnostics of the cores go to the ROS side this often


class EndRun(Exception):
    """The ROS side asked the run to end (``stop``)."""


class ProcessInbox:
    """The loop's inbox, fed from the shared ring: a service call's answer goes back as
    ``('reply', token, success, message)``."""

    def __init__(self, shared):
        self._shared = shared
        self.stop_requested = False

    def __len__(self):
        return len(self._shared.to_loop)

    def take(self):
        for message in self._shared.to_loop.take():
            if message[0] == 'call':
                _, service, token = message
                yield 'call', service, self._replier(token)
            elif message[0] == 'stop':
                self.stop_requested = True
            else:
                yield message

    def _replier(self, token):
        return lambda success, text: self._shared.from_loop.put(('reply', token, success, text))


class Watch:
    """Run before each period: heartbeats both ways, the sample each change acted from,
    the cores' diagnostics now and then, and the ROS side's ``stop``; ``clock()`` [ns] is
    the steady clock both sides stamp their heartbeats with."""

    def __init__(self, shared, loop, inbox, rate_hz, ros_timeout_s, clock=time.monotonic_ns):
        self.shared, self.loop, self.inbox = shared, loop, inbox
        self.clock = clock
        self.words = shared.words
        self.timeout_ns = round(ros_timeout_s * 1e9)
        self.status_periods = max(1, round(STATUS_PERIOD_S * rate_hz))
        self.rate_hz = rate_hz
        self.ros_lost = None  #: the sample at which the ROS side was found silent
        self._reported = self._calls_reported = 0
        self._next_status = 0

    def __call__(self):
        loop, words = self.loop, self.words
        now = self.clock()
        words[LOOP_ALIVE_NS] = now
        words[SAMPLES_DONE] = loop.k
        if self.ros_lost is not None:
            if loop.driver.safety.applied_v == 0.0:
                raise EndRun  # at 0 V: a loop nobody supervises does not go on
        elif now - words[ROS_ALIVE_NS] > self.timeout_ns:
            self.ros_lost = loop.k
            loop.driver.core.fault(f'the ROS side has not answered for '
                                   f'{self.timeout_ns * 1e-9:g} s')
        if len(loop.changes) > self._reported:
            for k, node, _ in loop.changes[self._reported:]:
                self.shared.from_loop.put(('acted', k, node))
            self._reported = len(loop.changes)
        if len(loop.calls) > self._calls_reported:
            for call in loop.calls[self._calls_reported:]:
                self.shared.from_loop.put(('called', *call))
            self._calls_reported = len(loop.calls)
        if loop.k >= self._next_status:
            self._next_status = loop.k + self.status_periods
            self.shared.from_loop.put(('status', statuses(loop, self.rate_hz)))
        if self.inbox.stop_requested:
            raise EndRun


def statuses(loop, rate_hz):
    """{node: (level, message, values)} of the loop's cores; rate_hz: the loop's rate."""
    return {'sensor_acquisition': loop.acquisition.status(rate_hz),
            'tip_laser': loop.laser.status(rate_hz),
            'ppf_controller': ppf_status(loop.ppf, rate_hz),
            'actuator_driver': loop.driver.status(rate_hz)}


def wait_for_start(shared):
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        for message in shared.to_loop.take():
            if message[0] == 'start':
                return message[1]
        time.sleep(0.001)
    raise RuntimeError(f'no start message within {START_TIMEOUT_S:g} s')


def run(shared, config):
    """One run as ``config`` says; returns what the ``done`` message carries."""
    from shearpiezo_ros.rig.pacing import Pacer
    from shearpiezo_ros.rig.scheduling import apply_scheduling
    from sim_node.loop_backend import SimulationBackend
    rate_hz = config['rate_hz']
    granted = apply_scheduling(**config['scheduling'],
                               warn=lambda line: shared.from_loop.put(('warning', line)))
    inbox = ProcessInbox(shared)
    for signum in (signal.SIGINT, signal.SIGTERM):  # a stop signal ends the run as 'stop'
        signal.signal(signum, lambda *_: setattr(inbox, 'stop_requested', True))
    loop = rig_loop.RigLoop(SimulationBackend(config['sim_values'], rate_hz, config['pace']),
                            config['values'], inbox)
    watch = Watch(shared, loop, inbox, rate_hz, config['ros_timeout_s'])
    shared.rows.fill(0.0)  # its pages in memory now, not one fault every 42 periods
    loop.prepare(shared.samples + RAMP_MARGIN)
    shared.from_loop.put(('started', granted.as_dict()))
    started, cpu = time.monotonic(), time.process_time()
    try:
        with rig_loop.collector_off():
            rig_loop.run(loop, shared.samples, Pacer(rate_hz) if config['pace'] else None,
                         shared.rows, watch)
    except EndRun:
        pass
    wall_s, cpu_s = time.monotonic() - started, time.process_time() - cpu
    shared.words[SAMPLES_DONE] = loop.k
    run_status = loop.driver.safety.status  # the run's faults, before the closing e-stop
    ramp = rig_loop.ramp_to_zero(loop)
    loop.backend.close()
    return {'wall_s': wall_s, 'cpu_s': cpu_s, 'ramp_to_zero_periods': ramp,
            'driver_state': loop.driver.safety.state.name,
            'driver_faults': run_status.faults, 'last_fault': run_status.last_fault_reason,
            'ros_lost': watch.ros_lost,
            'ros_lost_to_zero_periods': None if watch.ros_lost is None else
            loop.k - ramp - watch.ros_lost}


def main(argv=None):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the terminal's Ctrl-C is the ROS side's
    name, samples = (sys.argv[1:] if argv is None else argv)
    shared = handoff.Shared.attach(name, int(samples))
    try:
        done = run(shared, wait_for_start(shared))
        if not shared.from_loop.put(('done', done)):
            raise RuntimeError('the ROS side is not taking messages: its ring is full')
    except Exception as error:  # the ROS side says it, in one line
        shared.from_loop.put(('failed', f'{type(error).__name__}: {error}'))
        raise SystemExit(2) from None
    finally:
        shared.close()
    if done['ros_lost'] is not None:  # said here too: the ROS side may be dead
        print(f'rig_loop: the ROS side was silent at sample {done["ros_lost"]}: ramped to '
              f'0 V in {done["ros_lost_to_zero_periods"]} periods, run ended',
              file=sys.stderr)
        raise SystemExit(3)


if __name__ == '__main__':
    main()
