"""shearpiezo_ros.rig.loop: the loop is the graph, only faster.

The shipped bag was recorded from the five-process lockstep graph, with the PPF gain changed
at a logged sample. The loop, built from the values that bag logged for every node and
given the same change at the same sample, must compute every recorded sample bit for bit.
"""
import numpy as np
import pytest
from shipped_loop import (SHIPPED, FaultInjecting, logged_values, run_as_logged, shipped_values,
                          simulation_backend)

from shearpiezo_ros.bag.reader import open_bag
from shearpiezo_ros.rig import loop as rig_loop

COMPARED = {'/sensor/voltage': 'sensor_voltage_v', '/laser/tip_displacement': 'laser_m',
            '/controller/actuator_command': 'command_v'}


def test_the_loop_computes_the_lockstep_graphs_samples_bit_for_bit():
    bag = open_bag(SHIPPED)
    recorded = {name: bag.scalars(name) for name in COMPARED}
    samples = len(recorded['/sensor/voltage'].stamp_ns)
    loop, rows = run_as_logged(bag, samples)
    assert [k for k, node, _ in loop.changes] == [2345]  # 1.1725 s at 2 kHz, as logged
    stamps = rows[:, rig_loop.COLUMN['stamp_ns']].astype(np.int64)
    for name, column in COMPARED.items():
        series = recorded[name]
        assert np.array_equal(series.stamp_ns, stamps), name
        assert np.array_equal(series.value, rows[:, rig_loop.COLUMN[column]],
                              equal_nan=True), name
    # the change acted: the command saturates at the controller's limit only after it
    command = rows[:, rig_loop.COLUMN['command_v']]
    assert np.abs(command[:2345]).max() < 200.0 == np.abs(command[2345:]).max()


def test_the_rows_say_what_each_node_published():
    bag = open_bag(SHIPPED)
    _, rows = run_as_logged(bag, 200)
    column = rig_loop.COLUMN
    assert np.array_equal(rows[:, column['stamp_ns']], np.arange(200) * 500_000)
    assert set(np.unique(rows[:, column['sensor_clipped']])) <= {0.0, 1.0}
    assert np.all(np.abs(rows[:, column['applied_v']]) <= 200.0)


@pytest.mark.parametrize('service, state', [('emergency_stop', 'ESTOP'), ('disarm', 'DISARMED')])
def test_a_service_call_acts_at_the_next_period_and_ramps_to_zero(service, state):
    bag = open_bag(SHIPPED)
    loop, rows = run_as_logged(bag, 2400)  # the gain step made the command saturate
    answers = []
    loop.inbox.put(('call', service, lambda *answer: answers.append(answer)))
    periods = rig_loop.ramp_to_zero(loop) if state == 'ESTOP' else None
    row = np.zeros(len(rig_loop.COLUMNS))
    while loop.driver.safety.applied_v != 0.0:
        loop.step(row)
    assert answers and answers[0][0] and loop.driver.safety.state.name == state
    if periods is not None:  # at the slew limit: |V| / (slew / rate) periods, rounded up
        held = abs(rows[-1, rig_loop.COLUMN['applied_v']])
        assert periods <= np.ceil(held / (1e5 / 2000.0)) + 1


def test_a_change_the_loops_core_refuses_faults_the_driver_instead_of_running_on():
    """The nodes check a change with the same cores, so this should never come; if it
    does, the loop does not run on values other than those the node shows."""
    loop, _ = run_as_logged(open_bag(SHIPPED), 10)
    bad = {**logged_values(open_bag(SHIPPED))[0]['ppf_controller'], 'gain': 5.0}
    loop.inbox.put(('apply', 'ppf_controller', bad))
    loop.step(np.zeros(len(rig_loop.COLUMNS)))
    status = loop.driver.safety.status
    assert status.state.name == 'FAULT' and "refused ppf_controller's change" in \
        status.fault_reason and loop.changes == [] and loop.ppf.controller.params.gain != 5.0


def test_misses_are_counted_as_rows_come_in_and_judged_past_one_percent():
    rows = np.zeros((1000, len(rig_loop.COLUMNS)))
    late = rig_loop.COLUMN['wake_late_ns']
    rows[:8, late] = 600_000  # 8 periods of 0.5 ms woke past their deadline
    count = rig_loop.MissCount(500_000)
    count.update(rows, 50)
    assert (count.misses, count.samples, count.too_many) == (8, 50, False)  # too few to judge
    count.update(rows, 1000)
    assert count.misses == 8 and not count.too_many  # 0.8 %
    rows[600:700, late] = 600_000
    again = rig_loop.MissCount(500_000)
    again.update(rows, 1000)
    assert again.misses == 108 and again.too_many


class SteppedClock:
    """monotonic_ns of a test: the backend's calls move it."""

    def __init__(self):
        self.now_ns = 0

    def monotonic_ns(self):
        return self.now_ns


class TimedBackend(FaultInjecting):
    """The simulation backend, each call taking a known time on ``clock``."""

    COST_NS = {'read': 100, 'write': 1_000, 'settle': 1_000_000}

    def __init__(self, backend, clock):
        super().__init__(backend)
        self.clock = clock

    def read(self):
        self.clock.now_ns += self.COST_NS['read']
        return super().read()

    def write(self, volts):
        self.clock.now_ns += self.COST_NS['write']
        super().write(volts)

    def settle(self):
        self.clock.now_ns += self.COST_NS['settle']
        super().settle()


class PunctualPacer:
    def start(self):
        pass

    def wait(self):
        return 0


def test_a_periods_deadline_is_timed_to_its_write_and_the_work_after_it_is_not_in_it(
        monkeypatch):
    """The write reaches the DAQ before the period's laser reading and the simulated beam's
    advance (settle): only the way to the write counts against the deadline."""
    clock = SteppedClock()
    monkeypatch.setattr(rig_loop, 'time', clock)
    values = shipped_values()
    loop = rig_loop.RigLoop(TimedBackend(simulation_backend(values['sim_node']), clock),
                            {name: values[name] for name in rig_loop.RIG_NODES})
    rows = rig_loop.run(loop, 50, PunctualPacer())
    cost = TimedBackend.COST_NS
    assert rows[:, rig_loop.COLUMN['write_latency_ns']].tolist() == \
        [cost['read'] + cost['write']] * 50
    assert clock.now_ns == 50 * sum(cost.values())  # every period settled once
    assert loop.k == 50 and loop.backend.read().k == 50
