"""shearpiezo_ros.sample_sync: one tick per sample, in order, whatever the arrival order."""
from hypothesis import given, settings
from hypothesis import strategies as st

from shearpiezo_ros import sample_sync
from shearpiezo_ros.sample_sync import SampleTicker, ScanWatchdog

PERIOD = 500_000
LEAD_PERIODS = 2
LEAD = LEAD_PERIODS * PERIOD
JUMP = 'clock fault'
# An event stream: scan ticks and commands for samples 0..19, in any order, with repeats.
events = st.lists(st.tuples(st.sampled_from(['clock', 'command']),
                            st.integers(min_value=0, max_value=19)), max_size=80)


def run(stream):
    """Feed ``stream``; returns the ticks, with JUMP marking each clock that went back."""
    ticks, ticker = [], None
    ticker = SampleTicker(lambda stamp, value: ticks.append((stamp, value)), LEAD,
                          LEAD_PERIODS, lambda reason: ticks.append(JUMP))
    for kind, k in stream:
        if kind == 'clock':
            ticker.on_clock(k * PERIOD)
        else:
            ticker.on_command(k * PERIOD, float(k))
    return ticks, ticker


def clocks(ticks):
    """The ticks split at each clock fault: one list per stretch of good clock."""
    runs = [[]]
    for tick in ticks:
        if tick == JUMP:
            runs.append([])
        else:
            runs[-1].append(tick)
    return runs


@given(events)
def test_each_sample_is_ticked_at_most_once_in_increasing_order_with_its_own_command(stream):
    ticks, ticker = run(stream)
    for run_of_one_clock in clocks(ticks):
        stamps = [stamp for stamp, _ in run_of_one_clock]
        assert stamps == sorted(set(stamps))
        assert all(value is None or value == stamp / PERIOD for stamp, value in run_of_one_clock)
    stamps = [stamp for stamp, _ in clocks(ticks)[-1]]
    assert ticker.last_answered == (stamps[-1] if stamps else -1)


@given(events, st.integers(min_value=0, max_value=19))
def test_a_command_for_a_newer_sample_is_applied_at_once(stream, k):
    ticks, ticker = run(stream)
    announced = ticker.newest_clock is not None and k * PERIOD <= ticker.newest_clock + LEAD
    if k * PERIOD > ticker.last_answered and announced:
        ticker.on_command(k * PERIOD, 1.5)
        assert ticks[-1] == (k * PERIOD, 1.5)


def test_a_dead_controller_still_gets_one_tick_per_sample_from_the_scan_clock():
    ticks, _ = run([('clock', 0), ('command', 0), ('clock', 1), ('clock', 2), ('clock', 3)])
    assert ticks == [(0, 0.0), (PERIOD, None), (2 * PERIOD, None)]


def test_the_command_before_its_scan_tick_is_not_ticked_twice():
    ticks, _ = run([('command', 0), ('clock', 0), ('clock', 1), ('command', 1)])
    assert ticks == [(0, 0.0), (PERIOD, 1.0)]


def test_a_late_command_is_dropped():
    ticks, _ = run([('clock', 0), ('clock', 1), ('command', 0), ('command', 1)])
    assert ticks == [(0, None), (PERIOD, 1.0)]


def test_a_command_whose_scan_tick_is_in_flight_answers_its_sample_at_once():
    ticks, _ = run([('clock', 0), ('command', 0), ('command', 1), ('clock', 1), ('clock', 2)])
    assert ticks == [(0, 0.0), (PERIOD, 1.0)]


def test_a_command_stamped_far_ahead_is_rejected_and_the_ticks_go_on():
    """The observed freeze: one command stamped with wall-clock time stopped every tick."""
    ticks, ticker = [], None
    ticker = SampleTicker(lambda stamp, value: ticks.append((stamp, value)), LEAD, LEAD_PERIODS)
    ticker.on_clock(0)
    ticker.on_command(1_797_400_000 * 10 ** 9, 59.875)  # stamp = wall-clock now
    for k in range(1, 4):
        ticker.on_clock(k * PERIOD)
    assert ticks == [(0, None), (PERIOD, None), (2 * PERIOD, None)]
    assert ticker.unknown_commands == 1


def test_a_clock_that_restarts_is_reported_and_followed():
    """The observed freeze: sim_node restarted, its stamps began again at 0."""
    faults, ticks = [], []
    ticker = SampleTicker(lambda stamp, value: ticks.append(stamp), LEAD, LEAD_PERIODS,
                          faults.append)
    for k in (1000, 1001, 0, 1, 2):
        ticker.on_clock(k * PERIOD)
    assert faults == ['scan clock went back from 0.500500 s to 0.000000 s']
    assert ticks == [1000 * PERIOD, 0, PERIOD]
    assert ticker.clock_faults == 1


def test_a_clock_running_backwards_still_ticks_once_per_tick():
    ticks, _ = run([('clock', k) for k in range(19, -1, -1)])
    stamps = [tick[0] for tick in ticks if tick != JUMP]
    assert stamps == [k * PERIOD for k in range(18, -1, -1)]


def test_scan_ticks_closer_than_a_period_are_a_clock_fault_and_still_tick():
    """Ticks 1 ns apart after an early answer would otherwise answer nothing for a while."""
    faults, ticks = [], []
    ticker = SampleTicker(lambda stamp, value: ticks.append(stamp), LEAD, LEAD_PERIODS,
                          faults.append)
    ticker.on_clock(0)
    ticker.on_command(LEAD, 1.0)
    for stamp in range(1, 6):
        ticker.on_clock(stamp)
    assert len(faults) == 1 and ticks[:3] == [0, LEAD, 3]


def test_a_duplicate_scan_tick_is_not_a_jump():
    ticks, ticker = run([('clock', 0), ('clock', 1), ('clock', 1), ('clock', 2)])
    assert ticks == [(0, None), (PERIOD, None)]
    assert ticker.clock_faults == 0 and ticker.clock_ticks == 3


def test_a_command_before_the_first_scan_tick_waits_for_it():
    ticks, ticker = run([('command', 0)])
    assert ticks == []
    ticker.on_clock(0)
    assert ticks == [(0, 0.0)]


def test_a_command_before_the_first_scan_tick_for_an_earlier_sample_is_late():
    ticks, ticker = run([('command', 3), ('clock', 5), ('clock', 6)])
    assert ticks == [(5 * PERIOD, None)]
    assert ticker.late_commands == 1


# ------------------------------------------------------------------ ScanWatchdog
TIMEOUT_S = 1.0


def polled(watchdog, times_s, ticks):
    return [watchdog.poll(t, n) for t, n in zip(times_s, ticks)]


def test_the_scan_watchdog_waits_for_the_first_scan_tick():
    assert not any(polled(ScanWatchdog(TIMEOUT_S), [0.25 * i for i in range(40)], [0] * 40))


def test_the_scan_watchdog_reports_a_stopped_clock_once_and_clears_on_the_next_tick():
    watchdog = ScanWatchdog(TIMEOUT_S)
    times = [0.25 * i for i in range(12)]
    assert polled(watchdog, times, [1] * 12) == [False] * 5 + [True] + [False] * 6
    assert watchdog.lost and watchdog.losses == 1
    assert not watchdog.poll(3.25, 2) and not watchdog.lost


def test_a_stall_of_the_process_itself_is_not_a_lost_clock():
    """The poll after a stall only notes the time; the ticks queued meanwhile come next."""
    watchdog = ScanWatchdog(TIMEOUT_S)
    assert polled(watchdog, [0.0, 0.25, 5.0, 5.25], [1, 1, 1, 50]) == [False] * 4
    assert polled(watchdog, [5.5, 6.0, 6.5], [50, 50, 50]) == [False, False, True]


@settings(max_examples=300, deadline=None)
@given(st.sampled_from([500.0, 1000.0, 2000.0, 2100.0, 3000.0, 10000.0]),
       st.sampled_from([500.0, 1000.0, 2000.0, 2010.0, 3000.0, 10000.0]),
       st.lists(st.sampled_from(['sample', 'sample', 'sample', 'lost', 'duplicate']),
                min_size=40, max_size=60))
def test_the_rate_check_refuses_exactly_the_stamps_of_another_rate(node_hz, clock_hz, events):
    """Stamps of a clock at ``clock_hz``, with lost samples and duplicates, as a node at
    ``node_hz`` sees them: refused iff the rates differ by more than the tolerance."""
    check = sample_sync.SampleRateCheck(node_hz, '/sensor/voltage')
    period_ns, k, results = round(1e9 / clock_hz), 0, []
    for event in events:
        k += event != 'duplicate'
        if event != 'lost':
            results.append(check.on_stamp(k * period_ns))
    agree = abs(node_hz / clock_hz - 1.0) <= sample_sync.RATE_TOLERANCE
    if agree:
        assert all(results) and not check.reason
    elif check.done:
        assert not results[-1] and f'is {node_hz:g} Hz' in check.reason
        if 'lost' not in events:
            assert f'({clock_hz:g} Hz)' in check.reason, check.reason


def test_a_clock_going_back_is_no_spacing():
    check = sample_sync.SampleRateCheck(2000.0, '/daq/sample_clock')
    stamps = [i * 500_000 for i in range(10)] + [i * 500_000 for i in range(20)]
    assert all(check.on_stamp(s) for s in stamps) and check.done and not check.reason
