"""Pacing of a fixed-rate loop to absolute deadlines on the monotonic clock, and the loop's
deadline statistics (for the rig loop: no rclpy here, and nothing allocated per period).

Period k starts at ``t0 + floor(k * 1e9 / rate_hz)`` ns: computed from k in integers, not
by adding a rounded period, so 3 kHz (333 333.3 ns) does not drift by k/3 ns. A period
ends where the next starts; a write after that (``Pacer.deadline_ns``) is a miss. A loop
that overruns is never skipped ahead: ``wait`` returns at once until the loop has caught up
with the clock, and the caller counts each period whose write came late.
"""
import ctypes
import errno
import math
import time
from fractions import Fraction

import numpy as np

CLOCK_MONOTONIC = 1  # <time.h>: the clock time.monotonic_ns reads
TIMER_ABSTIME = 1
PR_SET_TIMERSLACK = 29  # <linux/prctl.h>
NS_PER_S = 1_000_000_000

SLEEPERS = ('nanosleep', 'sleep')
# From bench/bench_pacing.py at 10 kHz with 30 us of work on the 2-core shared machine.
# Timer slack 1 ns: time-shared, the kernel's 50 us default slack is the wake-up's p50
# (54-59 us; 4-9 us with 1 ns); SCHED_FIFO threads get no slack anyway. clock_nanosleep on
# the absolute time and time.sleep measured alike; the former cannot oversleep by a
# preemption between reading the clock and going to sleep. Spin 20 us: at SCHED_FIFO the
# wake-up's p50 fell from 4-8 us (no spin) to 0 and its p99 from 11-19 us to 0.1-7 us, at
# 54 % CPU; 50 us bought nothing more at 85 %, and a loop near 95 % CPU is stopped for
# 50 ms a second by the kernel's real-time throttle (sched_rt_runtime_us).
DEFAULT_SLEEPER = 'nanosleep'
DEFAULT_TIMER_SLACK_NS = 1
DEFAULT_SPIN_US = 20.0


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


def _libc():
    """A libc handle of our own: the argtypes set on it do not leak into ctypes.CDLL(None)."""
    return ctypes.CDLL(None, use_errno=True)


def set_timer_slack_ns(slack_ns):
    """prctl(PR_SET_TIMERSLACK) for the calling thread: how late the kernel may fire this
    thread's timers to batch wake-ups (50 us by default). True if the kernel took it."""
    prctl = _libc().prctl
    prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong,
                      ctypes.c_ulong]
    return prctl(PR_SET_TIMERSLACK, slack_ns, 0, 0, 0) == 0


class MonotonicClock:
    """CLOCK_MONOTONIC: ``now_ns`` and ``sleep_until_ns`` (an absolute wake-up time).

    ``sleeper='nanosleep'``: clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) through ctypes,
    which wakes at the time itself; ``'sleep'``: time.sleep of what is left, computed before
    the call. Both release the GIL while asleep. ``timer_slack_ns`` (None: the kernel's
    default) is set by ``prepare`` in the thread that runs the loop, as it is per thread.
    """

    def __init__(self, sleeper=DEFAULT_SLEEPER, timer_slack_ns=DEFAULT_TIMER_SLACK_NS):
        if sleeper not in SLEEPERS:
            raise ValueError(f'sleeper {sleeper!r}: must be one of {", ".join(SLEEPERS)}')
        self.now_ns = time.monotonic_ns
        self.sleep_until_ns = getattr(self, f'_{sleeper}_until_ns')
        self._timer_slack_ns = timer_slack_ns
        self._wake = _Timespec()
        self._wake_pointer = ctypes.pointer(self._wake)
        self._clock_nanosleep = _libc().clock_nanosleep
        self._clock_nanosleep.argtypes = [ctypes.c_int, ctypes.c_int,
                                          ctypes.POINTER(_Timespec), ctypes.c_void_p]

    def prepare(self):
        """In the loop's thread, before its first period: the timer slack. False if the
        kernel refused it (the loop still runs, with the default slack)."""
        return self._timer_slack_ns is None or set_timer_slack_ns(self._timer_slack_ns)

    def _nanosleep_until_ns(self, wake_ns):
        self._wake.tv_sec, self._wake.tv_nsec = divmod(wake_ns, NS_PER_S)
        # It returns the error number itself; a signal's EINTR sleeps on to the same time.
        while self._clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, self._wake_pointer,
                                    None) == errno.EINTR:
            pass

    def _sleep_until_ns(self, wake_ns):
        left_ns = wake_ns - time.monotonic_ns()
        if left_ns > 0:
            time.sleep(left_ns / NS_PER_S)


class Pacer:
    """Absolute-deadline pacing at ``rate_hz``: ``start()``, then ``wait()`` once a period.

    ``wait`` sleeps until ``spin_us`` before the next period starts and busy-waits the rest,
    trading that much CPU per period for a wake-up that does not depend on the scheduler's
    timer latency. ``clock`` (a MonotonicClock by default) has ``now_ns()``,
    ``sleep_until_ns(t)`` and ``prepare()``; tests give a fake one.
    """

    def __init__(self, rate_hz, spin_us=DEFAULT_SPIN_US, clock=None):
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz)
                and 0 < rate_hz <= NS_PER_S):
            raise ValueError(f'rate_hz {rate_hz!r}: must be a number in (0, 1e9] Hz')
        if not (isinstance(spin_us, (int, float)) and math.isfinite(spin_us) and spin_us >= 0):
            raise ValueError(f'spin_us {spin_us!r}: must be a finite number >= 0 us')
        rate = Fraction(rate_hz)
        # period k starts at t0 + (k * _ns_numerator) // _ns_denominator: k / rate in ns
        self._ns_numerator = NS_PER_S * rate.denominator
        self._ns_denominator = rate.numerator
        self._spin_ns = round(spin_us * 1e3)
        self._clock = clock or MonotonicClock()
        self.rate_hz = float(rate_hz)
        self.period = 0  # index k of the current period
        self._t0_ns = self.period_start_ns = self.deadline_ns = None

    def _start_of(self, k):
        return self._t0_ns + k * self._ns_numerator // self._ns_denominator

    def start(self):
        """Begin period 0 now (in the thread that will run the loop); returns t0 [ns]."""
        self._clock.prepare()
        self._t0_ns = self.period_start_ns = self._clock.now_ns()
        self.period = 0
        self.deadline_ns = self._start_of(1)
        return self._t0_ns

    def wait(self):
        """Block until the next period starts and make it the current one.

        Returns the wake-up lateness [ns]: the time past the period's start at which this
        returns (>= 0; a loop that overran gets it at once, as large as the overrun).
        """
        if self._t0_ns is None:
            raise RuntimeError('Pacer.wait() before Pacer.start()')
        self.period += 1
        start_ns = self.period_start_ns = self.deadline_ns
        self.deadline_ns = self._start_of(self.period + 1)
        now_ns = self._clock.now_ns
        now = now_ns()
        if now < start_ns - self._spin_ns:
            self._clock.sleep_until_ns(start_ns - self._spin_ns)
            now = now_ns()
        while now < start_ns:
            now = now_ns()
        return now - start_ns


def percentiles_us(values_ns, largest_ns=None):
    """p50, p99 of ``values_ns`` and ``largest_ns`` (default: their largest) in us; None
    each if there are none."""
    if not len(values_ns):
        return {'p50': None, 'p99': None, 'max': None}
    p50, p99 = np.percentile(values_ns, [50, 99]) / 1e3
    largest_ns = np.max(values_ns) if largest_ns is None else largest_ns
    return {'p50': float(p50), 'p99': float(p99), 'max': float(largest_ns) / 1e3}


class LoopStats:
    """Deadline misses, wake-up lateness and write latency of a paced loop.

    ``record`` once a period writes into arrays allocated here, of ``capacity`` periods; a
    longer run keeps the last ``capacity`` of them for the percentiles (a ring), while the
    period and miss counts and the maxima cover every period recorded.
    """

    def __init__(self, capacity):
        if not (isinstance(capacity, int) and capacity > 0):
            raise ValueError(f'capacity {capacity!r}: must be a whole number of periods > 0')
        self._lateness_ns = np.zeros(capacity, dtype=np.int64)
        self._latency_ns = np.zeros(capacity, dtype=np.int64)
        self._next = 0
        self.periods = self.misses = 0
        self.max_lateness_ns = self.max_latency_ns = 0

    def record(self, lateness_ns, write_latency_ns, missed):
        """One period: its wake-up lateness [ns], its write's time after the period's start
        [ns], and whether that write came after the deadline."""
        index = self._next
        self._lateness_ns[index] = lateness_ns
        self._latency_ns[index] = write_latency_ns
        self._next = index + 1 if index + 1 < len(self._lateness_ns) else 0
        self.periods += 1
        self.misses += bool(missed)
        if lateness_ns > self.max_lateness_ns:
            self.max_lateness_ns = lateness_ns
        if write_latency_ns > self.max_latency_ns:
            self.max_latency_ns = write_latency_ns

    def summary(self):
        """A dict for JSON: periods, misses, miss_fraction, window (the periods the
        percentiles cover) and p50/p99/max [us] of wake_lateness_us and write_latency_us."""
        window = min(self.periods, len(self._lateness_ns))
        return {
            'periods': self.periods,
            'misses': self.misses,
            'miss_fraction': self.misses / self.periods if self.periods else None,
            'window': window,
            'wake_lateness_us': percentiles_us(self._lateness_ns[:window], self.max_lateness_ns),
            'write_latency_us': percentiles_us(self._latency_ns[:window], self.max_latency_ns),
        }
