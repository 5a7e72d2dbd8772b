"""The LoopBackend contract (shearpiezo_ros.hardware.LoopBackend) as the rig loop relies on
it, checked for every backend in BACKENDS.

The DAQ's output watchdog runs on the DAQ's own clock, so its tests wait in wall time (on
the condition, with a deadline): a hardware backend passes them as the simulation does.
"""
import math
import time

import numpy as np
import pytest
from harness.processes import wait_until
from shipped_loop import (FaultInjecting, ramp_periods, saturating_values, shipped_values,
                          simulation_backend)

from shearpiezo_ros.actuator_safety import ArmState
from shearpiezo_ros.rig import loop as rig_loop

RATE_HZ = shipped_values()['actuator_driver']['sample_rate_hz']
LONG_HOLD_PERIODS = 100_000  # 50 s at 2 kHz: the DAQ's watchdog never runs out in a test
SHORT_HOLD_PERIODS = 10  # 5 ms: the tests that wait for the watchdog
MEDIUM_HOLD_PERIODS = 400  # 0.2 s: long enough to read back what a write did
EXPIRY_DEADLINE_S = 10.0
RIG_LIMIT_V = shipped_values()['actuator_driver']['voltage_limit_v']
READ_BACK_ATTEMPTS = 5


def simulation(sample_rate_hz, daq_watchdog_periods):
    values = {**shipped_values()['sim_node'], 'sample_rate_hz': sample_rate_hz,
              'daq_watchdog_periods': daq_watchdog_periods}
    return simulation_backend(values, paced=True)


# Every backend the loop can run: a hardware backend adds its factory here,
# ``factory(sample_rate_hz, daq_watchdog_periods)`` -> an open LoopBackend.
BACKENDS = [pytest.param(simulation, id='simulation')]


def hold_s(periods):
    return periods / RATE_HZ


def holding_40_v(factory, periods):
    """A new backend whose DAQ holds 40 V written in its first period."""
    backend = factory(RATE_HZ, periods)
    backend.read()
    backend.write(40.0)
    return backend


def wait_for_expiry(backend, periods):
    wait_until(lambda: backend.watchdog_expired, EXPIRY_DEADLINE_S,
               interval=hold_s(periods) / 5, what='the DAQ watchdog expired')


def written_and_read_back(backend, volts, periods):
    """Write each of ``volts`` and read (output_v, watchdog_expired) back, all within half
    the DAQ's hold of ``periods``; a machine too loaded for that tries again."""
    for _ in range(READ_BACK_ATTEMPTS):
        start = time.monotonic()
        for v in volts:
            backend.write(v)
        seen = backend.output_v, backend.watchdog_expired
        if time.monotonic() - start < hold_s(periods) / 2:
            return seen
    pytest.fail(f'no write read back within {hold_s(periods) / 2} s in '
                f'{READ_BACK_ATTEMPTS} attempts')


def loop_of(backend, values=None):
    values = values or shipped_values()
    return rig_loop.RigLoop(backend, {name: values[name] for name in rig_loop.RIG_NODES})


def run_periods(loop, n):
    return rig_loop.run(loop, n)[:, rig_loop.COLUMN['applied_v']]


@pytest.mark.parametrize('factory', BACKENDS)
def test_one_read_and_one_write_a_period_count_the_samples_by_one(factory):
    backend = factory(RATE_HZ, LONG_HOLD_PERIODS)
    volts = np.linspace(-150.0, 150.0, 300)
    for k, v in enumerate(volts):
        assert backend.read().k == k
        backend.write(v)
        assert backend.output_v == v
        assert not backend.watchdog_expired
    backend.close()


@pytest.mark.parametrize('factory', BACKENDS)
def test_the_sample_count_after_n_periods_of_the_loop_is_n(factory):
    loop = loop_of(factory(RATE_HZ, LONG_HOLD_PERIODS))
    rows = rig_loop.run(loop, 250)
    assert loop.k == 250
    assert np.array_equal(rows[:, rig_loop.COLUMN['stamp_ns']], np.arange(250) * loop.period_ns)
    assert loop.backend.read().k == 250
    loop.backend.close()


@pytest.mark.parametrize('factory', BACKENDS)
def test_close_leaves_0_v(factory):
    backend = factory(RATE_HZ, LONG_HOLD_PERIODS)
    backend.read()
    backend.write(150.0)
    assert backend.output_v == 150.0
    backend.close()
    assert backend.output_v == 0.0


@pytest.mark.parametrize('factory', BACKENDS)
@pytest.mark.parametrize('read_again', [True, False], ids=['read_not_written', 'never_written'])
def test_a_backend_not_written_for_its_periods_holds_0_v(factory, read_again):
    backend = factory(RATE_HZ, SHORT_HOLD_PERIODS)
    for _ in range(5):
        backend.read()
        backend.write(40.0)
    written = time.monotonic()
    if read_again:  # the loop hangs between a period's read and its write
        backend.read()
    wait_for_expiry(backend, SHORT_HOLD_PERIODS)
    assert time.monotonic() - written > hold_s(SHORT_HOLD_PERIODS)
    assert backend.output_v == 0.0
    backend.close()


@pytest.mark.parametrize('factory', BACKENDS)
def test_a_late_write_finds_the_watchdog_expired(factory):
    """The loop came back after the hold ran out: the DAQ holds 0 V, not the late value."""
    backend = holding_40_v(factory, SHORT_HOLD_PERIODS)
    backend.read()
    wait_for_expiry(backend, SHORT_HOLD_PERIODS)  # the loop hung longer than the hold
    backend.write(41.0)
    assert backend.watchdog_expired
    assert backend.output_v == 0.0
    backend.close()


@pytest.mark.parametrize('factory', BACKENDS)
def test_only_an_exact_0_v_write_releases_the_watchdog(factory):
    backend = holding_40_v(factory, MEDIUM_HOLD_PERIODS)
    wait_for_expiry(backend, MEDIUM_HOLD_PERIODS)
    for volts in (40.0, 5e-324, -1e-12):  # a stale voltage, or nearly 0 V, is no release
        assert written_and_read_back(backend, [volts], MEDIUM_HOLD_PERIODS) == (0.0, True)
    assert written_and_read_back(backend, [0.0], MEDIUM_HOLD_PERIODS) == (0.0, False)
    assert written_and_read_back(backend, [0.0, 3.0], MEDIUM_HOLD_PERIODS) == (3.0, False)
    backend.close()


@pytest.mark.parametrize('factory', BACKENDS)
def test_a_healthy_backend_has_no_fault(factory):
    loop = loop_of(factory(RATE_HZ, LONG_HOLD_PERIODS))
    assert loop.backend.fault == ''
    run_periods(loop, 100)
    assert loop.backend.fault == ''
    assert loop.driver.safety.state is ArmState.ARMED
    loop.backend.close()


def faulted_loop(factory):
    """A loop saturating at its limit whose backend then reports a fault; (loop, |V| then)."""
    loop = loop_of(FaultInjecting(factory(RATE_HZ, LONG_HOLD_PERIODS)), saturating_values())
    applied = run_periods(loop, 400)
    assert np.abs(applied).max() > 150.0  # the PPF drives the actuator hard
    assert applied[-1] != 0.0
    loop.backend.fault = 'the DAQ reports a broken sample clock'
    return loop, abs(applied[-1])


@pytest.mark.parametrize('factory', BACKENDS)
def test_a_backend_fault_latches_the_drivers_fault_and_ramps_to_0_v(factory):
    loop, held_v = faulted_loop(factory)
    safety = loop.driver.safety
    periods = 0
    while safety.applied_v != 0.0 or periods == 0:
        run_periods(loop, 1)
        periods += 1
        assert safety.state is ArmState.FAULT
        assert safety.status.fault_reason == 'the DAQ reports a broken sample clock'
    assert periods == ramp_periods(held_v, safety)  # from the period it was seen on
    assert loop.backend.output_v == 0.0
    assert np.all(run_periods(loop, 50) == 0.0)
    loop.backend.close()


def call(loop, service):
    answers = []
    loop.inbox.put(('call', service, lambda *answer: answers.append(answer)))
    run_periods(loop, 1)
    return answers[0]


@pytest.mark.parametrize('factory', BACKENDS)
def test_arm_is_refused_while_the_backend_is_in_fault_and_a_new_fault_latches_again(factory):
    loop, held_v = faulted_loop(factory)
    safety = loop.driver.safety
    run_periods(loop, math.ceil(ramp_periods(held_v, safety)) + 2)
    assert safety.applied_v == 0.0
    success, message = call(loop, 'arm')
    assert not success and 'the DAQ reports a broken sample clock' in message
    assert safety.state is ArmState.FAULT
    loop.backend.fault = ''  # the backend recovered
    assert call(loop, 'arm') == (True, 'armed')
    run_periods(loop, 100)
    assert safety.state is ArmState.ARMED and safety.applied_v != 0.0
    loop.backend.fault = 'the DAQ lost its power'
    run_periods(loop, 1)
    assert safety.state is ArmState.FAULT
    assert safety.status.fault_reason == 'the DAQ lost its power'
    loop.backend.close()


@pytest.mark.parametrize('factory', BACKENDS)
def test_an_expired_daq_watchdog_latches_the_drivers_fault_until_re_armed(factory):
    """The DAQ put 0 V on the actuator behind the driver's back: the driver ramps its own
    output to 0 V (the write of 0 V releases the DAQ) and stays there until armed."""
    loop = loop_of(factory(RATE_HZ, MEDIUM_HOLD_PERIODS), saturating_values())
    safety = loop.driver.safety
    run_periods(loop, 200)
    assert safety.state is ArmState.ARMED
    wait_for_expiry(loop.backend, MEDIUM_HOLD_PERIODS)  # the loop stalled past the hold
    run_periods(loop, 1)
    assert safety.state is ArmState.FAULT
    assert 'watchdog' in safety.status.fault_reason
    run_periods(loop, ramp_periods(RIG_LIMIT_V, safety) + 1)
    assert safety.applied_v == 0.0 and loop.backend.output_v == 0.0
    assert not loop.backend.watchdog_expired
    assert np.all(run_periods(loop, 50) == 0.0) and safety.state is ArmState.FAULT
    assert call(loop, 'arm') == (True, 'armed')
    loop.backend.close()
