"""shearpiezo_ros.sample_sync: one tick per sample, in order, whatever the arrival order."""
from hypothesis import given
from hypothesis import strategies as st

from shearpiezo_ros.sample_sync import SampleTicker

PERIOD = 500_000
# An event stream: scan ticks and commands for samples 0..19, in any order, with repeats.
events = st.lists(st.tuples(st.sampled_from(['clock', 'command']),
                            st.integers(min_value=0, max_value=19)), max_size=80)


def run(stream):
    ticks, ticker = [], None
    ticker = SampleTicker(lambda stamp, value: ticks.append((stamp, value)))
    for kind, k in stream:
        if kind == 'clock':
            ticker.on_clock(k * PERIOD)
        else:
            ticker.on_command(k * PERIOD, float(k))
    return ticks, ticker


@given(events)
def test_each_sample_is_ticked_at_most_once_in_increasing_order_with_its_own_command(stream):
    ticks, ticker = run(stream)
    stamps = [stamp for stamp, _ in ticks]
    assert stamps == sorted(set(stamps))
    assert all(value is None or value == stamp / PERIOD for stamp, value in ticks)
    assert ticker.last_answered == (stamps[-1] if stamps else -1)


@given(events, st.integers(min_value=0, max_value=19))
def test_a_command_for_a_newer_sample_is_applied_at_once(stream, k):
    ticks, ticker = run(stream)
    if k * PERIOD > ticker.last_answered:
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
