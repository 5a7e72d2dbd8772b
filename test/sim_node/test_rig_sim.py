"""sim_node.rig_sim.DaqOutputWatchdog: a driver that stops answering leaves 0 V on the beam,
after so many sample periods or so much wall time, whichever comes first; SimulatedRig's
per-sample path gives the beam's general path's bits."""
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_node.disturbance import BaseDisturbance, DisturbanceSpec
from sim_node.rig_sim import DaqOutputWatchdog, SimulatedRig, beam_model, daq_wall_timeout_s

PERIODS = 5


def held(watchdog, n, now_s=0.0):
    return [watchdog.output(now_s) for _ in range(n)]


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
        output = watchdog.output(0.0)
        age = None if age is None else age + 1
        assert output == 0.0 or (output == last and age <= PERIODS)


# -- wall-clock time: lockstep steps once per lockstep_timeout_s when the driver is dead --
TIMEOUT_S = 2.0


@given(st.lists(st.tuples(st.floats(0.0, 3.0), st.one_of(st.none(), st.floats(-200, 200))),
                max_size=100))
def test_no_output_is_older_than_the_wall_timeout(stream):
    """Each sample is sent, then ``dt`` seconds of wall time later answered or not: the
    output is 0 V or the last answer, given while no sample has waited over TIMEOUT_S."""
    watchdog = DaqOutputWatchdog(10 ** 9, TIMEOUT_S)
    now_s, asked_s, last = 0.0, None, 0.0
    for dt_s, update in stream:
        watchdog.ask(now_s)
        asked_s = now_s if asked_s is None else asked_s
        now_s += dt_s
        if update is not None:
            watchdog.write(update)
            asked_s, last = None, update
        output = watchdog.output(now_s)
        assert output == 0.0 or (output == last and
                                 (asked_s is None or now_s - asked_s <= TIMEOUT_S))


def test_a_pause_between_an_answer_and_the_next_sample_is_not_the_drivers_silence():
    """A lockstep run paused by its recorder (or by sim_node's own process stalling) after
    the driver answered: the next sample goes out late, but its answer comes at once, so
    the run does not depend on how loaded the machine is."""
    watchdog = DaqOutputWatchdog(10 ** 9, TIMEOUT_S)
    watchdog.ask(0.0)
    watchdog.write(150.0)
    assert watchdog.output(0.001) == 150.0
    watchdog.ask(10 * TIMEOUT_S)  # the run resumes
    watchdog.write(151.0)
    assert watchdog.output(10 * TIMEOUT_S + 0.001) == 151.0 and not watchdog.tripped


def test_a_dead_driver_in_lockstep_leaves_0_v_within_the_stated_bound():
    """The first user's case: 2 kHz, 1000 periods, lockstep_timeout_s 1 s. Counting
    periods alone took 1000 s of wall time; the wall clock trips it within
    max(1000 / 2000 Hz, 2 x 1 s) + 1 s = 3 s of the driver's last answer."""
    timeout_s = 1.0
    wall_s = daq_wall_timeout_s(1000, 2000.0, timeout_s)
    watchdog = DaqOutputWatchdog(1000, wall_s)
    watchdog.write(150.0)
    outputs = []
    for k in range(4):  # one miss a second
        watchdog.ask(k * timeout_s)
        outputs.append(watchdog.output((k + 1) * timeout_s))
    assert outputs == [150.0, 150.0, 0.0, 0.0] and watchdog.trips == 1
    assert wall_s + timeout_s == 3.0


@given(periods=st.integers(1, 10 ** 7), rate_hz=st.floats(100.0, 20000.0),
       lockstep_timeout_s=st.floats(1e-4, 10.0))
def test_the_wall_timeout_is_the_daqs_and_never_trips_on_one_missed_deadline(
        periods, rate_hz, lockstep_timeout_s):
    """The real DAQ's watchdog is periods / rate of wall time; a live but loaded loop that
    misses one deadline (lockstep waits lockstep_timeout_s for it) answers the next sample
    before twice that."""
    wall_s = daq_wall_timeout_s(periods, rate_hz, lockstep_timeout_s)
    assert wall_s >= periods / rate_hz and wall_s >= 2 * lockstep_timeout_s
    watchdog = DaqOutputWatchdog(periods, wall_s)
    watchdog.write(10.0)
    watchdog.ask(0.0)
    late_s = lockstep_timeout_s * (1 + 1e-6)  # the timeout's advance, just after it
    assert watchdog.output(late_s) == 10.0 and not watchdog.tripped
    assert math.isfinite(wall_s)


@settings(max_examples=30, deadline=None)
@given(volts=st.lists(st.floats(-200.0, 200.0) | st.just(-0.0), min_size=1, max_size=40))
def test_the_rig_steps_its_beam_as_the_general_path_would(volts):
    # sample-answer-hold with the rig's in-place inputs, against the beam's general
    # output/advance given the same inputs as new tuples
    model = beam_model({'model_file': 'beam_model.npz', 'damping.zeta1': 0.0})
    spec = DisturbanceSpec(mode='sine', frequency_hz=29.5)
    rig = SimulatedRig(model, 2000.0, spec)
    reference = SimulatedRig(model, 2000.0, spec)
    beam, base, held_v = reference.beam, BaseDisturbance(2000.0, spec), 0.0
    for k, v in enumerate(volts):
        sample = rig.sample()
        tip, charge = beam.output((base.value(k), held_v)).tolist()
        assert (sample.k, sample.base_acceleration_m_per_s2) == (k, base.value(k))
        assert np.array([sample.tip_displacement_m, sample.sensor_charge_c]).tobytes() == \
            np.array([tip, charge]).tobytes()
        rig.advance(v)
        held_v = v
        beam.advance((base.value(k), held_v))
        assert rig.beam.state.tobytes() == beam.state.tobytes()
