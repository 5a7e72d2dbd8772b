"""actuator_driver: V_a command -> limits, slew, 16-bit DAC, watchdog -> applied voltage.

Starts disarmed; ``/actuator_driver/arm`` arms it, ``/actuator_driver/emergency_stop``
latches a ramp to 0 V until re-armed. All arithmetic is in ``actuator_safety``; the order of
ticks (one per sample) is in ``sample_sync``.
"""
from diagnostic_msgs.msg import DiagnosticStatus

from shearpiezo_ros import hardware, topics
from shearpiezo_ros.actuator_safety import ActuatorLimits, ActuatorSafety, ArmState
from shearpiezo_ros.nodes.common import RateMeter, RigNode, main_for
from shearpiezo_ros.sample_sync import SampleTicker


class ActuatorDriver(RigNode):
    def __init__(self, **kwargs):
        super().__init__('actuator_driver', **kwargs)
        self.declare_backend()
        self.declare_sample_rate()
        self.declare('voltage_limit_v', 200.0, 'operator limit at the actuator [V]; the '
                     'hardware ceiling (200 V from DAC and amplifier, 320 V field limit) '
                     'always applies', bounds=(0.0, 320.0))
        self.declare('slew_rate_v_per_s', 1e5, 'maximum rate of change [V/s]', bounds=(0.0, 1e7))
        self.declare('watchdog_periods', 20, 'periods without a command before ramping to 0 V',
                     bounds=(1, 100000))
        self.declare('auto_arm', False, 'arm at start (refused unless backend is simulation)',
                     read_only=True)
        values = self.values()
        hardware.check_backend(values['backend'])
        self.safety = ActuatorSafety(_limits(values), values['sample_rate_hz'])
        self.rate = RateMeter()
        self.ticker = SampleTicker(self._tick)
        self.applied_pub = self.scalar_publisher(topics.ACTUATOR_APPLIED)
        self.subscribe_scalar(topics.ACTUATOR_COMMAND, self._on_command)
        self.subscribe_clock(topics.SAMPLE_CLOCK, self.ticker.on_clock)
        for service, handler in ((topics.ARM, self._arm), (topics.DISARM, self._disarm),
                                 (topics.EMERGENCY_STOP, self._estop)):
            self.create_service(service.type, service.name, handler)
        if values['auto_arm'] and values['backend'] == 'simulation':
            self.safety.arm()
        self.publish_diagnostics_every(1.0, self._status)
        self.accept_runtime_changes()

    def apply(self, values):
        limits = _limits(values)
        self.safety.set_limits(user_limit_v=limits.user_limit_v,
                               slew_rate_v_per_s=limits.slew_rate_v_per_s,
                               watchdog_periods=limits.watchdog_periods)

    def _on_command(self, stamp_ns, command_v, _):
        self.ticker.on_command(stamp_ns, command_v)

    def _tick(self, stamp_ns, command_v):
        if command_v is not None:
            self.safety.command(command_v)
        applied = self.safety.tick()
        self.rate.tick()
        self.applied_pub.publish(applied, stamp_ns)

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
        s = self.safety.status
        level = (DiagnosticStatus.ERROR if s.state is ArmState.ESTOP
                 else DiagnosticStatus.WARN if s.watchdog_tripped else DiagnosticStatus.OK)
        values = {'rate_hz': f'{self.rate.rate_hz():.1f}', 'state': s.state.name,
                  'applied_v': s.applied_v, 'watchdog_tripped': s.watchdog_tripped,
                  'watchdog_trips': s.watchdog_trips, 'rejected_commands': s.rejected_commands,
                  'voltage_limited_samples': s.voltage_limited_samples,
                  'slew_limited_samples': s.slew_limited_samples,
                  'effective_limit_v': s.effective_limit_v}
        return level, s.state.name.lower(), values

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
            self._tick(stamp, None)


def _limits(values):
    return ActuatorLimits(user_limit_v=values['voltage_limit_v'],
                          slew_rate_v_per_s=values['slew_rate_v_per_s'],
                          watchdog_periods=values['watchdog_periods'])


def main(args=None):
    main_for(ActuatorDriver, args=args)


if __name__ == '__main__':
    main()
