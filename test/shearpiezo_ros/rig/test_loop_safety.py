"""The rig loop's safety, as a state machine: whatever the operator, the ROS side and the
backend do between periods, the actuator stays within its limits and every stop ramps to
exactly 0 V at the slew limit and stays there until re-armed.

The loop saturates (the shipped bag's values with the PPF gain and the base sine raised).
Changes and service calls go through the shared block's ring as the ROS side sends them
(full values dicts; a call's answer comes back in the other ring), and the ROS side's
heartbeat is the shared word loop_process.Watch checks, on a fake steady clock.

On the DAC grid the slew bound is exact: the core picks, each tick, a code whose voltage is
within max_step of the last one, so a ramp to 0 V moves by floor(max_step / code_step)
codes a tick (shipped_loop.codes_per_tick) and takes ceil(|code| / that) ticks, which is
more than ceil(|V| / max_step) when max_step is not a whole number of codes.
"""
import itertools

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule
from shipped_loop import FaultInjecting, codes_per_tick, saturating_values, simulation_backend

from shearpiezo_ros.actuator_safety import ArmState, min_slew_rate_v_per_s
from shearpiezo_ros.rig import handoff
from shearpiezo_ros.rig import loop as rig_loop
from shearpiezo_ros.rig.cores import limits, period_ns
from shearpiezo_ros.rig.handoff import ROS_ALIVE_NS
from shearpiezo_ros.rig.loop_process import EndRun, ProcessInbox, Watch

VALUES = saturating_values()
DRIVER = VALUES['actuator_driver']
RATE_HZ = DRIVER['sample_rate_hz']
PERIOD_NS = period_ns(DRIVER)
HARDWARE_LIMIT_V = limits(DRIVER).hardware_limit_v
MIN_SLEW_V_PER_S = min_slew_rate_v_per_s(limits(DRIVER), RATE_HZ)
ROS_TIMEOUT_NS = 10_000_000  # 20 periods at 2 kHz
NO_DAQ_TRIP_PERIODS = 10_000_000  # the DAQ's own watchdog is the conformance suite's
FAULT = 'the DAQ reports an overrun'


class LoopSafety(RuleBasedStateMachine):

    def __init__(self):
        super().__init__()
        self.shared = handoff.Shared.create(1)
        self.tokens = itertools.count()
        self.now_ns = 0  # the fake steady clock
        self._start_run()

    def _start_run(self):
        """A run from rest, as loop_process.run starts one (the ROS side alive)."""
        self.values = {node: dict(VALUES[node]) for node in rig_loop.RIG_NODES}
        self.inbox = ProcessInbox(self.shared)
        self.backend = FaultInjecting(simulation_backend(
            {**VALUES['sim_node'], 'daq_watchdog_periods': NO_DAQ_TRIP_PERIODS}))
        self.loop = rig_loop.RigLoop(self.backend, self.values, self.inbox)
        self.safety = self.loop.driver.safety
        self.watch = Watch(self.shared, self.loop, self.inbox, RATE_HZ, ROS_TIMEOUT_NS * 1e-9,
                           clock=lambda: self.now_ns)
        self.ros_alive = True
        self.asked = {}  # token -> service
        self.ramp = None  # (periods, codes, codes per tick) since the output left ARMED
        self._beat()

    def _beat(self):
        self.shared.words[ROS_ALIVE_NS] = self.now_ns

    def teardown(self):
        self.shared.close()

    # ----------------------------------------------------------------- one period
    def _period(self):
        """One period as loop_process runs it (watch, then step); False once the run ended."""
        previous = self.safety.dac_code
        previous_state = self.safety.state
        self.now_ns += PERIOD_NS
        if self.ros_alive:
            self._beat()
        try:
            self.watch()
        except EndRun:
            self._end_run()
            return False
        row = np.zeros(len(rig_loop.COLUMNS))
        self.loop.step(row)
        self._check_period(previous, previous_state, row)
        self._check_replies(previous, previous_state)
        return True

    def _check_period(self, previous, previous_state, row):
        safety = self.safety
        code, applied = safety.dac_code, safety.applied_v
        assert row[rig_loop.COLUMN['applied_v']] == applied == self.backend.output_v
        assert abs(applied) <= HARDWARE_LIMIT_V
        assert abs(applied - previous * safety.code_step_v) <= safety.max_step_v
        per_tick = codes_per_tick(safety)
        if abs(applied) > safety.limits.effective_limit_v:  # a limit lowered below it
            assert abs(code) == abs(previous) - per_tick
        if safety.state is ArmState.ARMED:
            assert previous == 0 or previous_state is ArmState.ARMED  # armed only at 0 V
            self.ramp = None
            return
        # stopped (disarmed, e-stop, fault): straight to 0 V at the slew limit, and held
        assert code * previous >= 0 and abs(code) == max(abs(previous) - per_tick, 0)
        if self.ramp is None or self.ramp[2] != per_tick:  # stopped now, or slew changed
            self.ramp = (0, abs(previous), per_tick)
        periods, codes, _ = self.ramp
        self.ramp = (periods + 1, codes, per_tick)
        assert code == 0 or periods + 1 < -(-codes // per_tick)

    def _check_replies(self, previous, previous_state):
        for message in self.shared.from_loop.take():
            if message[0] != 'reply':
                continue
            _, token, success, text = message
            service = self.asked.pop(token)
            if service == 'arm':  # at 0 V (or armed already) on a healthy backend only
                assert success == ((previous == 0 or previous_state is ArmState.ARMED)
                                   and not self.backend.fault), text
                assert success == (self.safety.state is ArmState.ARMED)
            else:
                assert success and self.safety.state is not ArmState.ARMED
        assert not self.asked  # every call is answered in the period it was taken

    def _end_run(self):
        """The Watch ended the run, the ROS side silent and the output at 0 V: the loop
        process ramps (nothing left), closes the backend; the ROS side starts a new run."""
        assert self.watch.ros_lost is not None and self.safety.applied_v == 0.0
        assert self.safety.state is ArmState.FAULT
        assert rig_loop.ramp_to_zero(self.loop) == 0
        self.backend.close()
        assert self.backend.output_v == 0.0
        self._start_run()

    # ----------------------------------------------------------------------- rules
    @rule(n=st.integers(1, 50))
    def run_periods(self, n):
        for _ in range(n):
            if not self._period():
                return

    @precondition(lambda self: self.ros_alive)
    @rule(gain=st.floats(0.0, 1.0, exclude_max=True), enabled=st.booleans(),
          damping=st.floats(0.01, 1.0), frequency_hz=st.floats(5.0, 200.0))
    def change_ppf(self, **change):
        self._send('ppf_controller', change)

    @precondition(lambda self: self.ros_alive)
    @rule(voltage_limit_v=st.floats(0.0, 320.0, exclude_min=True),
          slew_rate_v_per_s=st.floats(MIN_SLEW_V_PER_S, 1e7),
          watchdog_periods=st.integers(1, 200))
    def change_driver(self, **change):
        self._send('actuator_driver', change)

    def _send(self, node, change):
        self.values[node].update(change)  # the node's full values, as it accepted them
        self.shared.to_loop.put(('apply', node, dict(self.values[node])))

    @precondition(lambda self: self.ros_alive)
    @rule(service=st.sampled_from(['arm', 'disarm', 'emergency_stop']))
    def call(self, service):
        token = next(self.tokens)
        self.asked[token] = service
        self.shared.to_loop.put(('call', service, token))
        self._period()

    @rule()
    def backend_fault(self):
        self.backend.fault = FAULT

    @rule()
    def backend_recovers(self):
        self.backend.fault = ''

    @precondition(lambda self: self.ros_alive)
    @rule()
    def ros_side_dies(self):
        """The heartbeat stops: within the timeout the Watch latches the fault, the output
        ramps to 0 V and the run ends there."""
        self.ros_alive = False
        loop, watch, silent_from = self.loop, self.watch, self.loop.k
        detected = None  # (DAC code, codes per tick) as the Watch found the ROS side silent
        while True:
            code = self.safety.dac_code
            if not self._period():
                break
            if detected is None and watch.ros_lost is not None:
                detected = code, codes_per_tick(loop.driver.safety)
        # found silent at the first period more than the timeout after the last beat
        assert watch.ros_lost - silent_from == ROS_TIMEOUT_NS // PERIOD_NS
        code, per_tick = detected
        # the fault acts in the period it is found: one period a tick down to 0 V, whose
        # period's watch ends the run (a period at least: the Watch ends the run only after)
        assert loop.k - watch.ros_lost == max(-(-abs(code) // per_tick), 1)

    @invariant()
    def within_the_limits(self):
        assert abs(self.safety.applied_v) <= HARDWARE_LIMIT_V


LoopSafety.TestCase.settings = settings(
    max_examples=40, stateful_step_count=30, deadline=None,
    suppress_health_check=[HealthCheck.too_slow])
test_loop_safety = LoopSafety.TestCase
