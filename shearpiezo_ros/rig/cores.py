"""The rig nodes' cores, built from the nodes' parameter values, with their diagnostics.

The nodes hold these objects and so does the rig loop, which steps them directly: a graph
and a loop built from the same values compute the same samples. Diagnostics levels are
``diagnostic_msgs/DiagnosticStatus``'s (checked in the tests), without importing ROS.
"""
from shearpiezo_ros.actuator_safety import ActuatorLimits, ActuatorSafety, ArmState
from shearpiezo_ros.sample_sync import DriverCore
from shearpiezo_ros.signal_chain import Adc, ChargeAmplifier, LaserSensor

OK, WARN, ERROR = b'\x00', b'\x01', b'\x02'  # DiagnosticStatus's levels (a byte each)
# A command may lead the newest scan tick by this many periods (its own tick, and in
# lockstep the one before, still in flight); anything further ahead is for no sample.
# It is also how many scan ticks an e-stop can wait at most for the core's next tick.
MAX_COMMAND_LEAD_PERIODS = 2
# ActuatorLimits field -> the ROS parameter that sets it, for rejection messages.
PARAMETER_OF_FIELD = {'user_limit_v': 'voltage_limit_v'}
DRIVER_SERVICES = ('arm', 'disarm', 'emergency_stop')


def period_ns(values):
    """The sample period [ns] of a node's ``sample_rate_hz``."""
    return round(1e9 / values['sample_rate_hz'])


class Acquisition:
    """sensor_acquisition: sensor charge [C] -> charge amplifier -> ADC -> V_s [V]."""

    def __init__(self, values):
        self.amplifier = ChargeAmplifier(values['sample_rate_hz'],
                                         values['feedback_capacitance_f'],
                                         values['feedback_resistance_ohm'])
        self.adc = Adc(values['adc_bits'], values['adc_range_v'])

    def step(self, charge_c):
        """(V_s [V], clipped) for one sample of sensor charge."""
        return self.adc.sample_one(self.amplifier.step(charge_c))

    def status(self, rate_hz):
        clipped = self.adc.clipped_samples
        return (WARN if clipped else OK), (f'{clipped} clipped samples' if clipped else 'ok'), {
            'rate_hz': f'{rate_hz:.1f}', 'samples': self.adc.samples, 'clipped_samples': clipped}


class Laser:
    """tip_laser: true tip displacement [m] -> the laser's reading (NaN out of range)."""

    def __init__(self, values):
        self.sensor = LaserSensor(values['measuring_range_m'], values['resolution_m'],
                                  values['noise_rms_m'], values['seed'])
        self.period_ns = period_ns(values)
        self.out_of_range = 0

    def measure(self, stamp_ns, displacement_m):
        """(reading [m], in_range) of the sample stamped ``stamp_ns`` [ns]: the sample's own
        noise value, whatever samples came before."""
        value, in_range = self.sensor.measure_one(displacement_m,
                                                  round(stamp_ns / self.period_ns))
        self.out_of_range += not in_range
        return value, in_range

    def status(self, rate_hz):
        n = self.out_of_range
        return (WARN if n else OK), (f'{n} readings out of range' if n else 'ok'), {
            'rate_hz': f'{rate_hz:.1f}', 'out_of_range_readings': n}


def ppf_status(core, rate_hz):
    """ppf_controller's diagnostics, of its :class:`shearpiezo_ros.ppf.SwitchedPPF`."""
    controller = core.controller
    p = controller.params
    return (WARN if controller.saturated else OK), ('enabled' if core.enabled else 'disabled'), {
        'rate_hz': f'{rate_hz:.1f}', 'gain': p.gain, 'damping': p.damping,
        'frequency_hz': p.frequency_hz, 'h0': p.h0,
        'saturated_samples': controller.saturation_count}


class Driver:
    """actuator_driver: commands -> limits, slew, DAC, watchdog, ticked once per sample.

    Parameters
    ----------
    values : dict
        The driver's parameter values.
    publish : callable
        ``publish(applied_v, stamp_ns)``, the answer for each sample.
    on_fault : callable or None
        ``on_fault(reason)`` before a fault is latched.
    """

    def __init__(self, values, publish, on_fault=None):
        self.safety = ActuatorSafety(limits(values), values['sample_rate_hz'])
        self.core = DriverCore(self.safety, period_ns(values), publish,
                               MAX_COMMAND_LEAD_PERIODS, on_fault)
        self.ticker = self.core.ticker
        if values['auto_arm'] and values['backend'] == 'simulation':
            self.safety.arm()

    def apply(self, values):
        """Take new limits; raises ValueError naming the ROS parameter."""
        try:
            new = limits(values)
            self.safety.set_limits(user_limit_v=new.user_limit_v,
                                   slew_rate_v_per_s=new.slew_rate_v_per_s,
                                   watchdog_periods=new.watchdog_periods)
        except ValueError as error:
            message = str(error)
            for field, parameter in PARAMETER_OF_FIELD.items():
                message = message.replace(field, parameter)
            raise ValueError(message) from None

    def service(self, name):
        """Call service ``name`` (one of DRIVER_SERVICES): (success, message)."""
        if name == 'arm':
            armed = self.safety.arm()
            return armed, ('armed' if armed else
                           f'refused: output is {self.safety.applied_v:.3f} V, ramping to 0')
        if name == 'disarm':
            self.safety.disarm()
            return True, self.safety.state.name.lower()
        self.safety.emergency_stop()
        return True, 'emergency stop latched; arm to clear'

    def status(self, rate_hz, extra=None):
        """Diagnostics; ``extra``: the node's own values (its scan-clock watch)."""
        s, ticker = self.safety.status, self.ticker
        level = (ERROR if s.state in (ArmState.ESTOP, ArmState.FAULT)
                 else WARN if s.watchdog_tripped else OK)
        values = {'rate_hz': f'{rate_hz:.1f}', 'state': s.state.name,
                  'applied_v': s.applied_v, 'watchdog_tripped': s.watchdog_tripped,
                  'watchdog_trips': s.watchdog_trips, 'rejected_commands': s.rejected_commands,
                  'voltage_limited_samples': s.voltage_limited_samples,
                  'slew_limited_samples': s.slew_limited_samples,
                  'effective_limit_v': s.effective_limit_v,
                  'fault_reason': s.fault_reason, 'last_fault_reason': s.last_fault_reason,
                  'faults': s.faults, **(extra or {}),
                  'scan_clock_faults': ticker.clock_faults, 'late_commands': ticker.late_commands,
                  'unknown_sample_commands': ticker.unknown_commands}
        message = (f'fault: {s.fault_reason}' if s.state is ArmState.FAULT
                   else s.state.name.lower())
        return level, message, values


def limits(values):
    """The driver's ActuatorLimits from its parameter values."""
    return ActuatorLimits(user_limit_v=values['voltage_limit_v'],
                          slew_rate_v_per_s=values['slew_rate_v_per_s'],
                          watchdog_periods=values['watchdog_periods'])
