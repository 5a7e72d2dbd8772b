"""actuator_driver: V_a command -> limits, slew, 16-bit DAC, watchdog -> applied voltage.

Starts disarmed; ``/actuator_driver/arm`` arms it, ``/actuator_driver/emergency_stop``
latches a ramp to 0 V until re-armed. A scan clock that goes back (sim_node restarted) or
stops for ``scan_timeout_s`` of wall time latches a fault: the same ramp, re-arm to clear.
All arithmetic is in ``actuator_safety``; the order of ticks (one per sample) and the
scan-clock watchdog are in ``sample_sync``.
"""
import time

from shearpiezo_ros import hardware, topics
from shearpiezo_ros.actuator_safety import ActuatorLimits, ArmState, min_slew_rate_v_per_s
from shearpiezo_ros.nodes.common import RateMeter, RigNode, main_for
from shearpiezo_ros.param_values import Bounds
from shearpiezo_ros.rig.cores import Driver
from shearpiezo_ros.sample_sync import ScanWatchdog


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
        self.rate = RateMeter()
        self.applied_pub = self.scalar_publisher(topics.ACTUATOR_APPLIED)
        self.driver = Driver(values, self._publish, self._log_fault)
        self.safety, self.core, self.ticker = (self.driver.safety, self.driver.core,
                                               self.driver.ticker)
        self.scan_watchdog = ScanWatchdog(values['scan_timeout_s'])
        self._ramp_timer = None
        self.subscribe_scalar(topics.ACTUATOR_COMMAND, self._on_command)
        # a scan clock of another rate stops the driver (its shut-down ramps to 0 V)
        self.subscribe_clock(topics.SAMPLE_CLOCK, self.core.on_clock, rate_checked=True)
        for service in (topics.ARM, topics.DISARM, topics.EMERGENCY_STOP):
            self.create_service(service.type, service.name, self._service_handler(service))
        self.steady_timer(values['scan_timeout_s'] / 4, self._poll_scan_clock)
        self.publish_diagnostics_every(1.0, self._status)
        self.accept_runtime_changes()

    def apply(self, values):
        self.driver.apply(values)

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

    def _service_handler(self, service):
        name = service.name.rsplit('/', 1)[-1]

        def handle(request, response):
            response.success, response.message = (self.driver.service(name)
                                                  if self.loop_link is None
                                                  else self.loop_link.call(name))
            return response
        return handle

    def _status(self):
        return self.driver.status(self.rate.rate_hz(), {
            'scan_clock_lost': self.scan_watchdog.lost,
            'scan_clock_losses': self.scan_watchdog.losses})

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


def main(args=None):
    main_for(ActuatorDriver, args=args)


if __name__ == '__main__':
    main()
