"""One actuator update per sample, whatever order scan ticks and commands arrive in.

The driver answers sample k (stamped t_k) by ticking its safety core exactly once:
* when the controller's command stamped t_k arrives: apply it, tick, answer t_k (its scan
  tick may still be on its way: in lockstep the command proves the sample exists);
* when the scan tick of t_{k+1} arrives and t_k was not answered (the controller is late or
  dead): tick without a command, answer t_k late; the safety core's watchdog counts these.
Stamps answered only ever increase, so each sample is ticked at most once and the slew
limit per tick is a slew limit per sample period. A command for an answered sample is late
and dropped.

The scan clock is the only authority on which samples exist. A command stamped more than
``max_lead_ns`` beyond the newest scan tick (a tool stamping with wall-clock time, a clock
of another run) is for no sample and is rejected: accepting it would mark every later
sample as answered and stop the ticks. A scan tick older than the newest one means the
clock restarted or jumped back; more scan ticks between two answers than a command can
lead by means ticks closer than a period (a second clock, a broken one). Either is a clock
fault: the ticker reports it, answers that tick at once and follows the clock from there,
so ticks go on whatever the clock does. A repeated scan tick is a duplicate, not a sample.

Every node runs at the scan clock's rate: :class:`SampleRateCheck` compares the stamps a
node receives with its own ``sample_rate_hz``.
"""
import math

DEFAULT_SAMPLE_RATE_HZ = 2000.0  # every node's sample_rate_hz unless a params file says
# A real-time run (graph or rig loop) that misses more of its deadlines than this, over at
# least MIN_SAMPLES_JUDGED samples, is not real time any more, and says so.
MAX_MISS_FRACTION = 0.01
MIN_SAMPLES_JUDGED = 100
RATE_CHECK_SPACINGS = 16  # stamp spacings a node looks at, from its first sample on
RATE_TOLERANCE = 0.01  # relative: a stamp spacing this close to the period agrees


class SampleTicker:
    """Decide when to tick. Stamps are integer nanoseconds; ``tick(stamp, command_or_None)``.

    Parameters
    ----------
    tick : callable
        ``tick(stamp_ns, command_or_None)``, called once per sample answered.
    max_lead_ns : int
        How far [ns] a command may be stamped beyond the newest scan tick (the scan tick of
        its sample still in flight), >= 0.
    max_lead_periods : int
        How many scan ticks may come between two answers without a clock fault: the
        ticks of samples answered early, >= 1 (``max_lead_ns`` in periods).
    on_clock_fault : callable or None
        ``on_clock_fault(reason)``, called on a clock fault before the tick that answers it.
    """

    def __init__(self, tick, max_lead_ns, max_lead_periods, on_clock_fault=None):
        self._tick = tick
        self._max_lead_ns = max_lead_ns
        self._max_silent = max_lead_periods
        self._on_clock_fault = on_clock_fault or (lambda reason: None)
        self._pending = None  # the ticked-in sample not answered yet
        self._answered = -1
        self._clock = None  # newest scan tick of the present clock
        self._early = None  # (stamp, value): a command that came before any scan tick
        self._silent = 0  # scan ticks since the last answer that answered nothing
        self.clock_ticks = 0  #: new scan ticks (not duplicates); the wall-time watchdog reads it
        self.late_commands = 0  #: commands for a sample already answered
        self.unknown_commands = 0  #: commands for a sample the scan clock has not announced
        self.clock_faults = 0  #: scan ticks that went back or came too close together

    @property
    def last_answered(self):
        """Stamp of the last sample answered (-1 before the first)."""
        return self._answered

    @property
    def newest_clock(self):
        """Stamp of the newest scan tick of the present clock (None before the first)."""
        return self._clock

    def on_clock(self, stamp):
        clock = self._clock
        if stamp == clock:
            return  # a duplicate
        self.clock_ticks += 1
        if clock is not None and stamp < clock:
            self._fault(stamp, f'scan clock went back from {clock * 1e-9:.6f} s '
                               f'to {stamp * 1e-9:.6f} s')
            return
        self._clock = stamp
        if stamp <= self._answered:  # answered already by its command
            self._silent += 1
            if self._silent > self._max_silent:
                self._fault(stamp, f'{self._silent} scan ticks within '
                                   f'{self._max_lead_ns * 1e-9:.6f} s')
            return
        if self._pending is not None:
            self._answer(self._pending, None)  # the next tick came and its command did not
        self._pending = stamp
        if clock is None and self._early is not None:
            early, self._early = self._early, None
            if early[0] >= stamp:
                self.on_command(*early)
            else:
                self.late_commands += 1  # for a sample before the clock's first

    def on_command(self, stamp, value):
        if stamp <= self._answered:
            self.late_commands += 1
            return  # its sample was answered already
        if self._clock is None:
            self._early = (stamp, value)  # the first scan tick will say if it exists
            return
        if stamp > self._clock + self._max_lead_ns:
            self.unknown_commands += 1
            return
        if self._pending is not None and self._pending < stamp:
            self._answer(self._pending, None)  # that sample's command never came
        self._answer(stamp, value)

    def _answer(self, stamp, value):
        self._answered = stamp
        self._silent = 0
        if self._pending is not None and self._pending <= stamp:
            self._pending = None
        self._tick(stamp, value)

    def _fault(self, stamp, reason):
        """Follow the clock from ``stamp`` on; answer it at once, so that a clock going
        back tick after tick still ticks the core once per tick."""
        self.clock_faults += 1
        self._on_clock_fault(reason)
        self._clock, self._pending = stamp, None
        self._answer(stamp, None)


class ScanWatchdog:
    """Wall-time watchdog of the scan clock: has no scan tick come for ``timeout_s``?

    Polled from a steady timer with the count of scan ticks so far, so the per-sample path
    pays nothing. It starts with the first scan tick (a driver started before its clock is
    not in fault). A poll that comes late, more than ``timeout_s / 2`` after the one before,
    only notes the time: the process itself was stalled (load, swap), and scan ticks queued
    meanwhile get handled before the next poll decides.

    Parameters
    ----------
    timeout_s : float
        Wall time [s] without a scan tick before :meth:`poll` reports the clock lost, > 0.
    """

    def __init__(self, timeout_s):
        self.timeout_s = timeout_s
        self._ticks = 0
        self._seen_s = self._polled_s = None
        self.lost = False  #: no scan tick for timeout_s (until the next one)
        self.losses = 0  #: times the scan clock was lost

    def poll(self, now_s, ticks):
        """Note the time ``now_s`` [s, steady] and the scan ticks so far.

        Returns
        -------
        bool
            True once per loss of the scan clock, at the poll that finds it lost.
        """
        awake = self._polled_s is not None and now_s - self._polled_s <= self.timeout_s / 2
        self._polled_s = now_s
        if ticks != self._ticks:
            self._ticks, self._seen_s, self.lost = ticks, now_s, False
            return False
        if self._seen_s is None or self.lost or not awake \
                or now_s - self._seen_s <= self.timeout_s:
            return False
        self.lost = True
        self.losses += 1
        return True


class DriverCore:
    """The actuator driver without ROS: a safety core ticked once per sample.

    Parameters
    ----------
    safety : shearpiezo_ros.actuator_safety.ActuatorSafety
        The safety core (``command``, ``tick``, ``fault``).
    period_ns : int
        Sample period [ns]; a command may lead the newest scan tick by
        ``max_lead_periods`` of these.
    publish : callable
        ``publish(applied_v, stamp_ns)``, once per tick: the answer for that sample.
    max_lead_periods : int
        See :class:`SampleTicker` (``max_lead_ns``).
    on_fault : callable or None
        ``on_fault(reason)`` when a fault is latched (a clock fault, or :meth:`fault`).

    Notes
    -----
    Feed scan ticks to :meth:`on_clock` and commands to :meth:`on_command`. A clock fault
    (see :class:`SampleTicker`) latches the safety core's fault: the output ramps to 0 V on
    the clock's next ticks and stays there until re-armed.
    """

    def __init__(self, safety, period_ns, publish, max_lead_periods, on_fault=None):
        self.safety = safety
        self.period_ns = period_ns
        self._publish = publish
        self._on_fault = on_fault or (lambda reason: None)
        self.ticker = SampleTicker(self.tick, max_lead_periods * period_ns, max_lead_periods,
                                   self.fault)
        self.on_clock = self.ticker.on_clock
        self.on_command = self.ticker.on_command

    def tick(self, stamp_ns, command_v):
        """Apply ``command_v`` (None: none came) and answer sample ``stamp_ns``."""
        safety = self.safety
        if command_v is not None:
            safety.command(command_v)
        self._publish(safety.tick(), stamp_ns)

    def fault(self, reason):
        """Latch the safety core's fault (ramp to 0 V, re-arm to clear)."""
        self._on_fault(reason)
        self.safety.fault(reason)


class SampleRateCheck:
    """Do the stamps of a per-sample stream come 1 / ``sample_rate_hz`` apart?

    A node discretises its filters, slew limit and noise with its own ``sample_rate_hz``;
    fed samples of another rate it would act wrongly without a word. The check looks at
    the first ``spacings`` positive stamp spacings (a duplicate or a clock going back is no
    spacing): one closer than a period means a faster clock at once; the closest of them
    all further than a period, a slower one (a single gap is a lost sample, not a rate).

    Parameters
    ----------
    sample_rate_hz : float
        The node's rate [Hz], > 0.
    topic_name : str
        The stream's topic, for the reason.
    """

    def __init__(self, sample_rate_hz, topic_name, spacings=RATE_CHECK_SPACINGS,
                 tolerance=RATE_TOLERANCE):
        self.sample_rate_hz = sample_rate_hz
        self.topic_name = topic_name
        self._period_ns = 1e9 / sample_rate_hz
        self._tolerance = tolerance
        self._left = spacings
        self._last = None
        self._closest_ns = math.inf
        self.reason = ''  #: why the rates disagree ('' while they agree or cannot tell yet)

    @property
    def done(self):
        """True once the rates were found to agree or to disagree."""
        return self._left == 0 or bool(self.reason)

    def on_stamp(self, stamp_ns):
        """Note one sample's stamp [ns]; returns False when the rates disagree."""
        if self.done:
            return not self.reason
        last, self._last = self._last, stamp_ns
        if last is None or stamp_ns <= last:
            return True
        self._closest_ns = min(self._closest_ns, stamp_ns - last)
        self._left -= 1
        off = self._closest_ns / self._period_ns - 1.0
        if off < -self._tolerance or (self._left == 0 and off > self._tolerance):
            self.reason = (
                f'sample_rate_hz is {self.sample_rate_hz:g} Hz, but the samples on '
                f'{self.topic_name} come {self._closest_ns * 1e-6:.6g} ms apart '
                f'({1e9 / self._closest_ns:.6g} Hz): every node must run at the rate of '
                'the scan clock')
        return not self.reason
