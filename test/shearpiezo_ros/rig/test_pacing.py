"""Tests of shearpiezo_ros.rig.pacing: absolute drift-free deadlines, lateness and misses,
catch-up without skipping, the statistics against numpy, and no allocation per period."""
import ctypes
import math
import subprocess
import sys
import threading
import time
import tracemalloc
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from shearpiezo_ros.rig import pacing
from shearpiezo_ros.rig.pacing import LoopStats, MonotonicClock, Pacer

PR_GET_TIMERSLACK = 30  # <linux/prctl.h>


class FakeClock:
    """Time moves only when the test says so, when the pacer sleeps, and by ``read_ns``
    at each reading (a busy-wait must see time pass)."""

    def __init__(self, t_ns, read_ns=0):
        self.t_ns, self.read_ns = t_ns, read_ns
        self.sleeps, self.prepared = [], 0

    def now_ns(self):
        self.t_ns += self.read_ns
        return self.t_ns

    def sleep_until_ns(self, wake_ns):
        self.sleeps.append(wake_ns)
        self.t_ns = max(self.t_ns, wake_ns)

    def prepare(self):
        self.prepared += 1
        return True


def exact_start_ns(t0_ns, k, rate_hz):
    """The start of period k, in exact rational arithmetic, rounded down to a ns."""
    return t0_ns + math.floor(k * Fraction(10 ** 9) / Fraction(rate_hz))


rates = st.one_of(st.integers(1, 100_000), st.sampled_from([3000.0, 7000.0, 2.5e4, 0.3]))


@settings(max_examples=200, deadline=None)
@given(rate_hz=rates, t0_ns=st.integers(0, 2 ** 62),
       work_periods=st.lists(st.floats(0, 4), max_size=60))
def test_each_period_starts_at_t0_plus_k_periods_and_lateness_and_misses_add_up(
        rate_hz, t0_ns, work_periods):
    clock = FakeClock(t0_ns)
    pacer, stats = Pacer(rate_hz, spin_us=0, clock=clock), LoopStats(64)
    assert pacer.start() == t0_ns
    period_ns = 1e9 / rate_hz
    expected_misses = 0
    for k, work in enumerate(work_periods, start=1):
        called_at_ns = clock.t_ns
        lateness_ns = pacer.wait()
        start_ns = exact_start_ns(t0_ns, k, rate_hz)
        assert pacer.period == k
        assert pacer.period_start_ns == start_ns
        assert pacer.deadline_ns == exact_start_ns(t0_ns, k + 1, rate_hz)
        assert lateness_ns == max(0, called_at_ns - start_ns)
        assert clock.t_ns == max(called_at_ns, start_ns)  # never woken early or late
        clock.t_ns += round(work * period_ns)
        written_ns = clock.t_ns
        stats.record(lateness_ns, written_ns - pacer.period_start_ns,
                     written_ns > pacer.deadline_ns)
        expected_misses += written_ns > exact_start_ns(t0_ns, k + 1, rate_hz)
    assert stats.periods == len(work_periods)
    assert stats.misses == expected_misses


def test_a_non_integer_period_does_not_drift():
    clock = FakeClock(10 ** 12)
    pacer = Pacer(3000.0, spin_us=0, clock=clock)  # 333 333.3 ns
    t0_ns = pacer.start()
    for _ in range(3):
        pacer.wait()
    assert pacer.period_start_ns == t0_ns + 1_000_000  # 3 x 333 333 would be 999 999
    for _ in range(2997):
        pacer.wait()
    assert pacer.period_start_ns == t0_ns + 10 ** 9


def test_a_stalled_loop_catches_up_period_by_period_each_late_write_a_miss():
    clock = FakeClock(0)
    pacer, stats = Pacer(10_000.0, spin_us=0, clock=clock), LoopStats(16)
    pacer.start()
    lateness, starts = [], []
    for work_ns in [550_000] + [10_000] * 6:  # a 5.5-period stall, then 10 us each period
        lateness.append(pacer.wait())
        starts.append(pacer.period_start_ns)
        clock.t_ns += work_ns
        stats.record(lateness[-1], clock.t_ns - pacer.period_start_ns,
                     clock.t_ns > pacer.deadline_ns)
    assert starts == [100_000 * k for k in range(1, 8)]  # no period skipped
    assert lateness == [0, 450_000, 360_000, 270_000, 180_000, 90_000, 0]
    assert stats.misses == 5  # period 1 (the stall) and the four it made late
    assert clock.sleeps == [100_000]  # only the first wait slept: the others came late,
    # and the last exactly on its start (the previous write ended there)


def test_the_pacer_sleeps_to_spin_us_before_the_start_then_busy_waits():
    clock = FakeClock(0, read_ns=1_000)
    pacer = Pacer(10_000.0, spin_us=50, clock=clock)
    t0_ns = pacer.start()
    lateness_ns = pacer.wait()
    assert clock.sleeps == [t0_ns + 100_000 - 50_000]
    assert 0 <= lateness_ns < 1_000 and clock.t_ns >= t0_ns + 100_000
    clock.t_ns = t0_ns + 170_000  # 30 us before the next start: less than the spin, no sleep
    assert 0 <= pacer.wait() < 1_000
    assert len(clock.sleeps) == 1 and clock.t_ns >= t0_ns + 200_000


def test_start_prepares_the_clock_in_the_loop_thread_and_wait_needs_start():
    clock = FakeClock(0)
    pacer = Pacer(1000.0, clock=clock)
    with pytest.raises(RuntimeError, match='before Pacer.start'):
        pacer.wait()
    pacer.start()
    assert clock.prepared == 1


@given(st.one_of(st.floats(max_value=0), st.floats(min_value=1e9, exclude_min=True),
                 st.just(math.nan), st.just(math.inf), st.text(max_size=3), st.none()))
def test_a_rate_outside_0_to_1e9_hz_is_refused_naming_it(rate_hz):
    with pytest.raises(ValueError, match=r'^rate_hz .*: must be a number in \(0, 1e9\] Hz'):
        Pacer(rate_hz, clock=FakeClock(0))


@given(st.one_of(st.floats(max_value=0, exclude_max=True), st.just(math.nan),
                 st.just(math.inf), st.text(max_size=3)))
def test_a_negative_or_non_finite_spin_is_refused_naming_it(spin_us):
    with pytest.raises(ValueError, match=r'^spin_us .*: must be a finite number >= 0 us'):
        Pacer(1000.0, spin_us=spin_us, clock=FakeClock(0))


def test_an_unknown_sleeper_is_refused_naming_the_choices():
    with pytest.raises(ValueError, match="sleeper 'nap': must be one of nanosleep, sleep"):
        MonotonicClock('nap')


@pytest.mark.parametrize('sleeper', pacing.SLEEPERS)
def test_the_real_sleepers_never_wake_before_the_time(sleeper):
    clock = MonotonicClock(sleeper, timer_slack_ns=None)
    for delay_ns in (0, 100_000, 1_500_000, -1_000):
        wake_ns = time.monotonic_ns() + delay_ns
        clock.sleep_until_ns(wake_ns)
        assert time.monotonic_ns() >= wake_ns


def test_prepare_sets_the_timer_slack_of_the_thread_that_runs_the_loop():
    prctl = ctypes.CDLL(None).prctl
    seen = {}

    def loop_thread():
        seen['before'] = prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
        seen['prepared'] = MonotonicClock(timer_slack_ns=1).prepare()
        seen['after'] = prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)

    main_before = prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
    thread = threading.Thread(target=loop_thread)
    thread.start()
    thread.join()
    assert seen['prepared'] is True and seen['after'] == 1 and seen['before'] != 1
    assert prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0) == main_before  # per thread


def test_a_real_pacer_keeps_its_periods_on_the_monotonic_clock():
    pacer = Pacer(2000.0)
    t0_ns = pacer.start()
    for _ in range(20):
        lateness_ns = pacer.wait()
        assert lateness_ns >= 0
    assert pacer.period_start_ns == t0_ns + 20 * 500_000
    assert time.monotonic_ns() >= pacer.period_start_ns


# -- the statistics ----------------------------------------------------------------------
periods = st.lists(st.tuples(st.integers(0, 10 ** 9), st.integers(0, 10 ** 9), st.booleans()),
                   min_size=1, max_size=300)


@settings(max_examples=200, deadline=None)
@given(records=periods, capacity=st.integers(1, 400))
def test_stats_match_numpy_over_the_last_capacity_periods_and_count_every_period(
        records, capacity):
    stats = LoopStats(capacity)
    for lateness_ns, latency_ns, missed in records:
        stats.record(lateness_ns, latency_ns, missed)
    summary = stats.summary()
    lateness, latency, missed = (np.array(column) for column in zip(*records))
    window = slice(-capacity, None)
    assert summary['periods'] == len(records)
    assert summary['misses'] == missed.sum()
    assert summary['miss_fraction'] == pytest.approx(missed.mean())
    assert summary['window'] == min(capacity, len(records))
    for key, values in (('wake_lateness_us', lateness), ('write_latency_us', latency)):
        p50, p99 = np.percentile(values[window], [50, 99]) / 1e3
        assert summary[key]['p50'] == pytest.approx(p50)
        assert summary[key]['p99'] == pytest.approx(p99)
        assert summary[key]['max'] == pytest.approx(values.max() / 1e3)  # every period


def test_an_empty_record_summarises_to_none():
    summary = LoopStats(10).summary()
    assert summary['periods'] == summary['misses'] == summary['window'] == 0
    assert summary['miss_fraction'] is None
    assert summary['wake_lateness_us'] == {'p50': None, 'p99': None, 'max': None}


@pytest.mark.parametrize('capacity', [0, -5, 2.5, None])
def test_a_capacity_that_is_not_a_positive_whole_number_is_refused(capacity):
    with pytest.raises(ValueError, match=r'^capacity .*: must be a whole number of periods'):
        LoopStats(capacity)


def test_pacing_and_recording_allocate_nothing_that_grows_with_the_periods():
    pacer, stats = Pacer(20_000.0, spin_us=20), LoopStats(4000)
    now_ns = time.monotonic_ns
    pacer.start()
    for _ in range(100):  # warm: first-call caches
        stats.record(pacer.wait(), now_ns() - pacer.period_start_ns, False)
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        for _ in range(3000):
            lateness_ns = pacer.wait()
            written_ns = now_ns()
            stats.record(lateness_ns, written_ns - pacer.period_start_ns,
                         written_ns > pacer.deadline_ns)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    # what the pacing module itself holds (other threads of a test worker, a ROS probe's
    # executor, allocate meanwhile too)
    mine = [tracemalloc.Filter(True, pacing.__file__)]
    grown = sum(stat.size_diff for stat in after.filter_traces(mine).compare_to(
        before.filter_traces(mine), 'filename'))
    assert grown < 2_000  # a list of 3000 periods would hold > 24 kB


def test_the_rig_modules_load_without_rclpy():
    """The rig loop's process has no rclpy: its pieces must not pull it in."""
    child = subprocess.run(
        [sys.executable, '-c', 'import sys; import shearpiezo_ros.rig.pacing, '
         'shearpiezo_ros.rig.scheduling, shearpiezo_ros.rig.loop_process, '
         'sim_node.loop_backend, sim_node.model.model_file, sim_node.model.damping; '
         'print(sorted(m for m in sys.modules if "rclpy" in m))'],
        capture_output=True, text=True, timeout=60)
    assert child.returncode == 0, child.stderr
    assert child.stdout.strip() == '[]'
