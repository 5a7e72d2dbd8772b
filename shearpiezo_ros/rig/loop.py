"""The rig loop: each period, read the backend, run sensor_acquisition -> ppf_controller ->
actuator_driver (and tip_laser) through the nodes' own cores, write the applied voltage.

The shape of ros2_control's controller manager, without its transport: the same objects the
nodes hold (:mod:`shearpiezo_ros.rig.cores`) are called directly, in the order the lockstep
graph runs them, so a loop and a lockstep graph built from the same values compute the same
samples bit for bit. Nothing in a period allocates, logs or publishes: each period fills one
row of a preallocated array (:data:`COLUMNS`); parameter changes and service calls arrive
through an inbox that is polled once per period and act from the next sample.
"""
import collections
import contextlib
import gc
import time

import numpy as np

from shearpiezo_ros.ppf import SwitchedPPF
from shearpiezo_ros.rig.cores import DRIVER_SERVICES, Acquisition, Driver, Laser, period_ns
from shearpiezo_ros.sample_sync import MAX_MISS_FRACTION, MIN_SAMPLES_JUDGED

RIG_NODES = ('sensor_acquisition', 'tip_laser', 'ppf_controller', 'actuator_driver')
# One row per sample; flags are 0.0 or 1.0 as the topics carry them in y.
COLUMNS = ('stamp_ns', 'base_acceleration_m_per_s2', 'tip_displacement_m', 'sensor_charge_c',
           'sensor_voltage_v', 'sensor_clipped', 'laser_m', 'laser_out_of_range',
           'command_v', 'applied_v', 'wake_late_ns', 'write_latency_ns')
COLUMN = {name: i for i, name in enumerate(COLUMNS)}
DAQ_WATCHDOG_FAULT = "the DAQ's output watchdog expired: the loop was silent longer than its hold"


class Inbox:
    """Hand-offs to the loop from other threads: ``put`` never blocks, the loop takes all
    that came at a period boundary (deque append and popleft are atomic in CPython)."""

    def __init__(self):
        self._queue = collections.deque()

    def put(self, message):
        self._queue.append(message)

    def __len__(self):
        """Messages waiting (the loop looks before it takes: most periods have none)."""
        return len(self._queue)

    def take(self):
        while self._queue:
            yield self._queue.popleft()


class RigLoop:
    """The four rig nodes' cores stepped once per period against ``backend``.

    Parameters
    ----------
    backend : shearpiezo_ros.hardware.LoopBackend
        Where samples come from and voltages go.
    values : dict
        ``{node name: {parameter: value}}`` for every name in :data:`RIG_NODES`, as the
        nodes hold them (validated: the nodes' ``apply`` accepted them).
    inbox : Inbox or None
        Messages ``('apply', node, values)`` and ``('call', service, reply)``;
        ``reply(success, message)`` is called from the loop.
    excitation_v : array_like or None
        A voltage [V] added to the command of sample k (0 after its end), as the
        experiments' excitation node adds it in the graph; None: the PPF's command alone.
    """

    def __init__(self, backend, values, inbox=None, excitation_v=None):
        self.backend = backend
        self.acquisition = Acquisition(values['sensor_acquisition'])
        self.laser = Laser(values['tip_laser'])
        self.ppf = SwitchedPPF(values['ppf_controller'])
        self.driver = Driver(values['actuator_driver'], self._answer)
        self.period_ns = period_ns(values['actuator_driver'])
        self.inbox = Inbox() if inbox is None else inbox  # (an empty one is falsy)
        self.changes = []  #: (sample index, node, values) of every change applied
        self.calls = []  #: (sample index, service, success) of every service call
        self.k = 0  #: periods run
        self._excitation = None if excitation_v is None else [
            float(u) for u in np.asarray(excitation_v, float)]
        self._applied_v = 0.0
        self._backend_fault = ''  #: the backend's reason in force ('' while it is healthy)
        # The period to_write began, for after_write.
        self._reading = self._stamp = self._sensor_v = self._clipped = self._command_v = None

    def _answer(self, applied_v, _stamp_ns):
        self._applied_v = applied_v

    def _take_handoffs(self):
        for message in self.inbox.take():
            if message[0] == 'apply':
                self._apply(*message[1:])
            else:
                _, service, reply = message
                success, text = self._call(service)
                self.calls.append((self.k, service, success))
                reply(success, text)

    def _apply(self, node, values):
        """A change the node accepted; should the loop's core refuse it (it checks the
        same way, so it should not), the loop does not run on values nobody sees: the
        driver latches a fault naming the change."""
        try:
            self.core_of(node).apply(values)
        except (ValueError, TypeError) as error:
            self.driver.core.fault(f'the loop refused {node}\'s change: {error}')
            return
        self.changes.append((self.k, node, values))

    def _call(self, service):
        if service not in DRIVER_SERVICES:
            return False, f'unknown service {service!r}'
        if service == 'arm' and self.backend.fault:
            return False, f'refused: the backend is in fault: {self.backend.fault}'
        return self.driver.service(service)

    def _watch_backend(self):
        """Latch the driver's fault on each new reason the backend cannot go on, and an
        expired DAQ watchdog among them: the output is at 0 V behind the driver's back,
        which must ramp its own output there (its 0 V write releases the DAQ) and stay."""
        backend = self.backend
        fault = backend.fault or (DAQ_WATCHDOG_FAULT if backend.watchdog_expired else '')
        if fault != self._backend_fault:
            self._backend_fault = fault
            if fault:
                self.driver.core.fault(fault)

    def prepare(self, samples):
        """Before a real-time run of ``samples`` periods: what the cores would otherwise
        compute in a period now and then (the laser's noise, a simulated disturbance) is
        computed now."""
        self.laser.sensor.prepare(self.k + samples)
        self.backend.prepare(samples)

    def core_of(self, node):
        """The core that takes ``node``'s parameter changes (``apply(values)``)."""
        return {'ppf_controller': self.ppf, 'actuator_driver': self.driver}[node]

    def step(self, row):
        """Run one period; fills ``row`` (a float64 array of len(COLUMNS)) but the timing
        columns, and returns the applied voltage [V] written."""
        applied_v = self.to_write()
        self.after_write(row)
        return applied_v

    def to_write(self):
        """A period's way from the backend's read to its write, and nothing else: what a
        deadline is measured on. Returns the applied voltage [V] written."""
        if self.inbox:
            self._take_handoffs()
        backend = self.backend
        reading = self._reading = backend.read()
        self._watch_backend()  # before the tick: a fault acts in the period it is seen
        stamp = self._stamp = reading.k * self.period_ns
        sensor_v, self._clipped = self.acquisition.step(reading.sensor_charge_c)
        command_v = self.ppf.step(sensor_v)
        if self._excitation is not None:
            k, u = reading.k, self._excitation
            command_v = command_v + (u[k] if k < len(u) else 0.0)
        ticker = self.driver.ticker
        ticker.on_clock(stamp)
        ticker.on_command(stamp, command_v)
        applied_v = self._applied_v
        backend.write(applied_v)
        self._sensor_v, self._command_v = sensor_v, command_v
        return applied_v

    def after_write(self, row):
        """The rest of the period :meth:`to_write` began: the laser's reading (nothing in
        the loop waits for it), the backend's :meth:`~LoopBackend.settle`, the row."""
        reading = self._reading
        laser_m, in_range = self.laser.measure(self._stamp, reading.tip_displacement_m)
        self.backend.settle()
        row[:10] = (self._stamp, reading.base_acceleration_m_per_s2,
                    reading.tip_displacement_m, reading.sensor_charge_c, self._sensor_v,
                    self._clipped, laser_m, not in_range, self._command_v, self._applied_v)
        self.k += 1


def run(loop, samples, pacer=None, rows=None, watch=None):
    """Run ``samples`` periods of ``loop``, paced by ``pacer`` (None: as fast as possible);
    ``watch()`` is called before each period (the host's checks of its other threads).

    Returns
    -------
    numpy.ndarray
        ``rows``, or a new (samples, len(COLUMNS)) float64 array, one row per period, with
        each period's wake-up lateness and sample-to-write latency [ns] (0 unpaced): the
        time from waking to the backend's write, so a period's work after its write (the
        laser, a simulated beam's advance) is in it only when it makes the next period
        wake late.
    """
    rows = np.zeros((samples, len(COLUMNS))) if rows is None else rows
    late, written = COLUMN['wake_late_ns'], COLUMN['write_latency_ns']
    clock = time.monotonic_ns
    if pacer is not None:
        pacer.start()
    for i in range(samples):
        row = rows[i]
        if watch is not None:
            watch()
        if pacer is None:
            loop.step(row)
            continue
        row[late] = pacer.wait()
        woke = clock()
        loop.to_write()
        row[written] = clock() - woke
        loop.after_write(row)
    return rows


@contextlib.contextmanager
def collector_off():
    """The garbage collector frozen and off for a real-time run: a period makes no
    reference cycles, so the collector has nothing to find, and its sweeps of what exists
    would stall a period now and then."""
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.unfreeze()


def ramp_to_zero(loop, max_periods=1_000_000):
    """Latch the e-stop and run periods until the output is at 0 V (the slew limit sets
    how many); returns how many it took."""
    loop.driver.safety.emergency_stop()
    row = np.zeros(len(COLUMNS))
    for n in range(max_periods):
        if loop.driver.safety.applied_v == 0.0:
            return n
        loop.step(row)
    raise RuntimeError(f'the output is not at 0 V after {max_periods} periods')


def misses(rows, period_ns_):
    """Periods whose write came after their deadline: woken late plus the time to the
    write is more than a period after the period's start."""
    return int(np.count_nonzero(rows[:, COLUMN['wake_late_ns']]
                                + rows[:, COLUMN['write_latency_ns']] > period_ns_))


class MissCount:
    """Deadline misses of a paced run's rows, counted as the rows come in."""

    def __init__(self, period_ns_):
        self.period_ns = period_ns_
        self.samples = self.misses = 0

    def update(self, rows, done):
        """Count rows ``[samples, done)`` of ``rows``."""
        self.misses += misses(rows[self.samples:done], self.period_ns)
        self.samples = done

    @property
    def too_many(self):
        """More than MAX_MISS_FRACTION of the samples so far missed: not real time."""
        return (self.samples >= MIN_SAMPLES_JUDGED
                and self.misses > MAX_MISS_FRACTION * self.samples)
