"""actuator_driver: V_a command -> limits, slew, 16-bit DAC, watchdog -> applied voltage.

Starts disarmed; ``/actuator_driver/arm`` arms it, ``/actuator_driver/emergency_stop``
latches a ramp to 0 V until re-armed. A scan clock that goes back (sim_node restarted) or
stops for ``scan_timeout_s`` of wall time latches a fault: the same ramp, re-arm to clear.
All arithmetic is in ``actuator_safety``; the order of ticks (one per sample) and the
scan-clock watchdog are in ``sample_sync``.
"""
import time

from diagnostic_msgs.msg import DiagnosticStatus

from shearpiezo_ros import hardware, topics
from shearpiezo_ros.actuator_safety import (ActuatorLimits, ActuatorSafety, ArmState,
                                            min_slew_rate_v_per_s)
from shearpiezo_ros.nodes.common import RateMeter, RigNode, main_for
from shearpiezo_ros.param_values import Bounds
from shearpiezo_ros.sample_sync import DriverCore, ScanWatchdog

# A command may lead the newest scan tick by this many periods (its own tick, and in
# lockstep the one before, still in flight); anything further ahead is for no sample.
# It is also how many scan ticks an e-stop can wait at most for the core's next tick.
MAX_COMMAND_LEAD_PERIODS = 2
# ActuatorLimits field -> the ROS parameter that sets it, for rejection messages.
PARAMETER_OF_FIELD = {'user_limit_v': 'voltage_limit_v'}


class ActuatorDriver(RigNode):
    def __init__(self, **kwargs):
        super().__init__('actuator_driver', **kwargs)
        self.declare_backend()
        self.declare_sample_rate()
        self.declare('voltage_limit_v', 200.0, 'operator limit at the actuator [V], 0 < '
                     'limit <= 320; the hardware ceiling (200 V from DAC and amplifier, 320 V '
                     'field limit) always applies', bounds=Bounds(0.0, 320.0, low_open=True))
        lowest = min_slew_rate_v_per_s(ActuatorLimits(), self.get_parameter(
            'sample_rate_hz').value)
        self.declare('slew_rate_v_per_s', 1e5, f'maximum rate of change [V/s], {lowest:g} '
                     'to 1e7 (at least two DAC codes per sample period)',
                     bounds=(lowest, 1e7))
        self.declare('watchdog_periods', 20, 'periods without a command before ramping to 0 V',
                     bounds=(1, 100000))
        self.declare('auto_arm', False, 'arm at start (refused unless backend is simulation)',
                     read_only=True)
        self.declare('scan_timeout_s', 5.0, 'wall time without a scan tick before ramping to '
                     '0 V and latching a fault (well above sim_node\'s lockstep_timeout_s, so '
                     'a lockstep run stalled by load does not trip it; on hardware the DAQ\'s '
                     'own watchdog acts first)', read_only=True, bounds=(0.01, 600.0))
        values = self.values()
        hardware.check_backend(values['backend'])
        self.safety = ActuatorSafety(_limits(values), values['sample_rate_hz'])
        self.rate = RateMeter()
        self.applied_pub = self.scalar_publisher(topics.ACTUATOR_APPLIED)
        self.core = DriverCore(self.safety, round(1e9 / values['sample_rate_hz']),
                               self._publish, MAX_COMMAND_LEAD_PERIODS, self._log_fault)
        self.ticker = self.core.ticker
        self.scan_watchdog = ScanWatchdog(values['scan_timeout_s'])
        self._ramp_timer = None
        self.subscribe_scalar(topics.ACTUATOR_COMMAND, self._on_command)
        # a scan clock of another rate stops the driver (its shut-down ramps to 0 V)
        self.subscribe_clock(topics.SAMPLE_CLOCK, self.core.on_clock, rate_checked=True)
        for service, handler in ((topics.ARM, self._arm), (topics.DISARM, self._disarm),
                                 (topics.EMERGENCY_STOP, self._estop)):
            self.create_service(service.type, service.name, handler)
        if values['auto_arm'] and values['backend'] == 'simulation':
            self.safety.arm()
        self.steady_timer(values['scan_timeout_s'] / 4, self._poll_scan_clock)
        self.publish_diagnostics_every(1.0, self._status)
        self.accept_runtime_changes()

    def apply(self, values):
        try:
            limits = _limits(values)
            self.safety.set_limits(user_limit_v=limits.user_limit_v,
                                   slew_rate_v_per_s=limits.slew_rate_v_per_s,
                                   watchdog_periods=limits.watchdog_periods)
        except ValueError as error:
            raise ValueError(_parameter_names(str(error))) from None

    def _on_command(self, stamp_ns, command_v, _):
        if not self.failure:
            self.core.on_command(stamp_ns, command_v)

    def _publish(self, applied_v, stamp_ns):
        self.rate.tick()
        self.applied_pub.publish(applied_v, stamp_ns)

    def _poll_scan_clock(self):
        if self.scan_watchdog.poll(time.monotonic(), self.ticker.clock_ticks):
            self.core.fault(f'no scan tick for {self.scan_watchdog.timeout_s} s')
            self._stop_ramp()
            self._ramp_timer = self.steady_timer(self.core.period_ns * 1e-9, self._ramp_step)
            self._ramp_ticks = self.ticker.clock_ticks

    def _ramp_step(self):
        """Without a scan clock, ramp to 0 V on the steady clock, one step per period.

        Each step is stamped with the last sample answered: it changes the voltage held
        since then and answers no new sample (a clock that was only stalled, not dead,
        gets its samples answered by the ticker as before)."""
        if self.safety.applied_v == 0.0 or self.ticker.clock_ticks != self._ramp_ticks:
            self._stop_ramp()  # at 0 V, or the scan clock is back and ticks again
            return
        self.core.tick(self.ticker.last_answered, None)

    def _stop_ramp(self):
        if self._ramp_timer is not None:
            self._ramp_timer.cancel()
            self.destroy_timer(self._ramp_timer)
            self._ramp_timer = None

    def _log_fault(self, reason):
        if self.safety.state is not ArmState.FAULT:  # once, not per sample of a bad clock
            self.get_logger().error(f'{reason}: ramping to 0 V; arm to clear the fault')

    def _arm(self, request, response):
        response.success = self.safety.arm()
        response.message = ('armed' if response.success
                            else f'refused: output is {self.safety.applied_v:.3f} V, ramping to 0')
        return response

    def _disarm(self, request, response):
        self.safety.disarm()
        response.success, response.message = True, self.safety.state.name.lower()
        return response

    def _estop(self, request, response):
        self.safety.emergency_stop()
        response.success, response.message = True, 'emergency stop latched; arm to clear'
        return response

    def _status(self):
        s, ticker = self.safety.status, self.ticker
        level = (DiagnosticStatus.ERROR if s.state in (ArmState.ESTOP, ArmState.FAULT)
                 else DiagnosticStatus.WARN if s.watchdog_tripped else DiagnosticStatus.OK)
        values = {'rate_hz': f'{self.rate.rate_hz():.1f}', 'state': s.state.name,
                  'applied_v': s.applied_v, 'watchdog_tripped': s.watchdog_tripped,
                  'watchdog_trips': s.watchdog_trips, 'rejected_commands': s.rejected_commands,
                  'voltage_limited_samples': s.voltage_limited_samples,
                  'slew_limited_samples': s.slew_limited_samples,
                  'effective_limit_v': s.effective_limit_v,
                  'fault_reason': s.fault_reason, 'last_fault_reason': s.last_fault_reason,
                  'faults': s.faults,
                  'scan_clock_lost': self.scan_watchdog.lost,
                  'scan_clock_losses': self.scan_watchdog.losses,
                  'scan_clock_faults': ticker.clock_faults, 'late_commands': ticker.late_commands,
                  'unknown_sample_commands': ticker.unknown_commands}
        message = (f'fault: {s.fault_reason}' if s.state is ArmState.FAULT
                   else s.state.name.lower())
        return level, message, values

    def on_shutdown(self):
        """Going down: e-stop and ramp to 0 V at the slew rate, publishing each step."""
        self.safety.emergency_stop()
        # after the last sample answered (node clocks follow the sparse /clock)
        stamp = max(self.ticker.last_answered, self.get_clock().now().nanoseconds)
        period = int(1e9 / self.get_parameter('sample_rate_hz').value)
        for _ in range(100000):
            if self.safety.applied_v == 0.0:
                break
            stamp += period
            self.core.tick(stamp, None)


def _limits(values):
    return ActuatorLimits(user_limit_v=values['voltage_limit_v'],
                          slew_rate_v_per_s=values['slew_rate_v_per_s'],
                          watchdog_periods=values['watchdog_periods'])


def _parameter_names(message):
    """A core's rejection, with its field names replaced by the ROS parameters' names."""
    for field, parameter in PARAMETER_OF_FIELD.items():
        message = message.replace(field, parameter)
    return message


def main(args=None):
    main_for(ActuatorDriver, args=args)


if __name__ == '__main__':
    main()
