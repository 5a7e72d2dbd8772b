"""The driver core (ActuatorSafety ticked by SampleTicker) under any interleaving of scan
ticks, commands, stops and limit changes: a hypothesis state machine.

Whatever the scan clock and the command stream do (duplicates, gaps, restarts, ticks from
the far future or the past, commands for samples that do not exist, NaN and inf), the core
keeps ticking while scan ticks arrive, never exceeds the voltage limit or the slew rate,
and after an e-stop, a disarm, a fault or a tripped watchdog ramps to 0 V at the slew rate
and stays there.
"""
import math

from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from shearpiezo_ros.actuator_safety import ActuatorLimits, ActuatorSafety, ArmState
from shearpiezo_ros.sample_sync import DriverCore

RATE_HZ = 2000.0
PERIOD = 500_000
LEAD_PERIODS = 2
WALL_CLOCK_NOW_NS = 1_797_400_000 * 10 ** 9
values = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([1e9, -1e9, 199.99, -200.0, 0.0, 150.0]))


class DriverCoreMachine(RuleBasedStateMachine):
    @initialize(armed=st.booleans())
    def start(self, armed):
        self.safety = ActuatorSafety(ActuatorLimits(watchdog_periods=20), RATE_HZ)
        self.core = DriverCore(self.safety, PERIOD, self._answered, LEAD_PERIODS)
        if armed:
            self.safety.arm()
        self.previous_v = 0.0
        self.quiet_scan_ticks = 0  # new scan ticks since the core last ticked
        self.k = 0  # sample index of the newest scan tick sent

    def _answered(self, applied_v, stamp_ns):
        """Every tick: the limit, the slew bound and, when stopping, the ramp."""
        limits, step = self.safety.limits, self.safety.max_step_v
        previous = self.previous_v
        assert math.isfinite(applied_v)
        assert abs(applied_v - previous) <= step
        assert abs(applied_v) <= max(limits.effective_limit_v, abs(previous))
        status = self.safety.status
        if status.state is not ArmState.ARMED or status.watchdog_tripped:
            # towards 0 V by a full slew step (less at most one DAC code), 0 V once within one
            if abs(previous) <= step:
                assert applied_v == 0.0
            else:
                assert abs(applied_v) <= abs(previous) - step + self.safety.code_step_v
        self.previous_v = applied_v
        self.quiet_scan_ticks = 0

    # ------------------------------------------------------------------ scan clock
    def _scan_tick(self, k):
        if self.core.ticker.newest_clock != k * PERIOD:  # a new scan tick, not a duplicate
            self.quiet_scan_ticks += 1  # until the core ticks on it (0 again in _answered)
        self.k = k
        self.core.on_clock(k * PERIOD)
        # A tick answered early swallows up to LEAD_PERIODS scan ticks, then one waits.
        assert self.quiet_scan_ticks <= LEAD_PERIODS + 1

    @rule(n=st.integers(1, 30))
    def scan_ticks_in_order(self, n):
        for _ in range(n):
            self._scan_tick(self.k + 1)

    @rule()
    def duplicate_scan_tick(self):
        self._scan_tick(self.k)

    @rule(gap=st.integers(2, 10 ** 6))
    def scan_ticks_skip_ahead(self, gap):
        self._scan_tick(self.k + gap)

    @rule(k=st.integers(0, 50))
    def scan_clock_restarts(self, k):
        self._scan_tick(k)

    @rule()
    def scan_tick_from_the_far_future(self):
        self._scan_tick(WALL_CLOCK_NOW_NS // PERIOD)

    # ------------------------------------------------------------------- commands
    @rule(lead=st.integers(-5, 5), value=values)
    def command_near_the_newest_sample(self, lead, value):
        self.core.on_command((self.k + lead) * PERIOD, value)

    @rule(value=values, stamp=st.sampled_from([WALL_CLOCK_NOW_NS, 2 ** 62, -1, 0]))
    def command_stamped_far_off(self, value, stamp):
        self.core.on_command(stamp, value)

    # ---------------------------------------------------------------- operator
    @rule()
    def arm(self):
        self.safety.arm()

    @rule()
    def disarm(self):
        self.safety.disarm()

    @rule()
    def emergency_stop(self):
        self.safety.emergency_stop()

    @rule(limit_v=st.floats(1.0, 250.0))
    def lower_or_raise_the_limit(self, limit_v):
        self.safety.set_limits(user_limit_v=limit_v)

    @rule(slew=st.sampled_from([2e4, 1e5, 1e6]))
    def change_the_slew_rate(self, slew):
        self.safety.set_limits(slew_rate_v_per_s=slew)

    @invariant()
    def output_on_the_grid_and_within_the_hardware_ceiling(self):
        if hasattr(self, 'safety'):
            assert abs(self.safety.applied_v) <= self.safety.limits.hardware_limit_v


TestDriverCore = DriverCoreMachine.TestCase
TestDriverCore.settings = settings(max_examples=300, stateful_step_count=60, deadline=None)


def stopped_then_ticked(stop, clock_events):
    """Drive 150 V, ``stop`` the core, then feed ``clock_events``; returns the answers
    after the stop and the safety core."""
    answers = []
    safety = ActuatorSafety(ActuatorLimits(), RATE_HZ)
    core = DriverCore(safety, PERIOD, lambda v, stamp: answers.append(v), LEAD_PERIODS)
    assert safety.arm()
    for k in range(10):
        core.on_clock(k * PERIOD)
        core.on_command(k * PERIOD, 150.0)
    assert answers[-1] == safety.applied_v and abs(answers[-1] - 150.0) < 0.1
    stop(safety, core)
    answers.clear()
    for event in clock_events:
        event(core)
    return answers, safety


def ramp_ticks(volts):
    """Ticks from ``volts`` to 0 V: a slew step each, less at most one DAC code."""
    code_v = 20.0 / 2 ** 16 * 200.0
    return math.ceil(volts / (1e5 / RATE_HZ - code_v))


def test_an_e_stop_after_a_command_stamped_with_wall_clock_time_still_ramps_to_zero():
    """The observed freeze: state ESTOP, applied_v 59.875, rate_hz 0.0."""
    def stop(safety, core):
        core.on_command(WALL_CLOCK_NOW_NS, 59.875)
        safety.emergency_stop()
    answers, safety = stopped_then_ticked(
        stop, [lambda core, k=k: core.on_clock(k * PERIOD) for k in range(10, 20)])
    assert len(answers) == 9 and safety.state is ArmState.ESTOP
    assert answers[ramp_ticks(150.0) - 1:] == [0.0] * (len(answers) - ramp_ticks(150.0) + 1)


def test_a_restarted_scan_clock_latches_a_fault_and_ramps_to_zero():
    """The observed freeze: sim_node restarted, ARMED at 199.95 V, watchdog never tripped."""
    answers, safety = stopped_then_ticked(
        lambda safety, core: None,
        [lambda core, k=k: core.on_clock(k * PERIOD) for k in range(0, 10)])
    assert len(answers) == 9 and safety.state is ArmState.FAULT  # one per scan tick
    assert safety.status.fault_reason == 'scan clock went back from 0.004500 s to 0.000000 s'
    assert answers[ramp_ticks(150.0) - 1:] == [0.0] * (len(answers) - ramp_ticks(150.0) + 1)
    assert not safety.command(150.0), 'commands are refused until re-armed'


def test_a_command_before_the_first_scan_tick_for_two_periods_later_keeps_the_core_ticking():
    """Found by the state machine: the command answers sample 3 at scan tick 1, ticks 2 and 3
    are its own, and tick 4 is answered by the next scan tick at the latest."""
    machine = DriverCoreMachine()
    machine.start(armed=False)
    machine.command_near_the_newest_sample(lead=3, value=0.0)
    machine.scan_ticks_in_order(n=6)  # asserts at most LEAD_PERIODS + 1 quiet scan ticks
    assert machine.core.ticker.last_answered == 5 * PERIOD
