"""sim_node.rig_sim.DaqOutputWatchdog: a driver that stops answering leaves 0 V on the beam."""
from hypothesis import given
from hypothesis import strategies as st

from sim_node.rig_sim import DaqOutputWatchdog

PERIODS = 5


def held(watchdog, n):
    return [watchdog.output() for _ in range(n)]


def test_an_update_is_held_for_the_watchdog_periods_then_0_v():
    watchdog = DaqOutputWatchdog(PERIODS)
    watchdog.write(150.0)
    assert held(watchdog, PERIODS + 3) == [150.0] * PERIODS + [0.0] * 3
    assert watchdog.tripped and watchdog.trips == 1


def test_nothing_is_held_before_the_first_update():
    watchdog = DaqOutputWatchdog(PERIODS)
    assert held(watchdog, 3 * PERIODS) == [0.0] * 3 * PERIODS and not watchdog.tripped


def test_after_a_trip_only_an_update_of_0_v_releases_the_output():
    """A driver that comes back at its old voltage must not step the beam up to it."""
    watchdog = DaqOutputWatchdog(PERIODS)
    watchdog.write(150.0)
    held(watchdog, PERIODS + 1)
    watchdog.write(149.0)
    assert held(watchdog, 1) == [0.0]
    watchdog.write(0.0)
    watchdog.write(0.5)
    assert held(watchdog, 1) == [0.5] and not watchdog.tripped


@given(st.lists(st.one_of(st.none(), st.floats(-200, 200)), max_size=200))
def test_no_output_is_older_than_the_watchdog_periods(stream):
    """Each period either writes (a float) or not (None); the output is the last write at
    most PERIODS periods old, or 0 V."""
    watchdog = DaqOutputWatchdog(PERIODS)
    age, last = None, 0.0
    for update in stream:
        if update is not None:
            watchdog.write(update)
            age, last = 0, update
        output = watchdog.output()
        age = None if age is None else age + 1
        assert output == 0.0 or (output == last and age <= PERIODS)
