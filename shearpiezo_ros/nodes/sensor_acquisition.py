"""sensor_acquisition: sensor charge -> charge amplifier -> 12-bit ADC -> V_s.

The amplifier components and the ADC range are hardware, so their parameters are
read-only; the arithmetic is in ``signal_chain``.
"""
from shearpiezo_ros import hardware, topics
from shearpiezo_ros.nodes.common import RateMeter, RigNode, main_for
from shearpiezo_ros.rig.cores import Acquisition


class SensorAcquisition(RigNode):
    def __init__(self, **kwargs):
        super().__init__('sensor_acquisition', **kwargs)
        self.declare_backend()
        self.declare_sample_rate()
        self.declare('feedback_capacitance_f', 22e-9, 'charge amplifier C_f [F]',
                     read_only=True, bounds=(1e-12, 1e-3))
        self.declare('feedback_resistance_ohm', 2e6, 'charge amplifier R_f [Ohm]',
                     read_only=True, bounds=(1.0, 1e12))
        self.declare('adc_bits', 12, 'ADC resolution', read_only=True, bounds=(1, 32))
        self.declare('adc_range_v', 10.0, 'ADC input range +/- [V]', read_only=True,
                     bounds=(1e-3, 100.0))
        v = self.values()
        hardware.check_backend(v['backend'])
        self.core = Acquisition(v)
        self.rate = RateMeter()
        self.voltage_pub = self.scalar_publisher(topics.SENSOR_VOLTAGE)
        self.subscribe_scalar(topics.SENSOR_CHARGE, self._on_charge, rate_checked=True)
        self.publish_diagnostics_every(1.0, self._status)
        self.accept_runtime_changes()

    def apply(self, values):
        """Every parameter here is read-only: rclpy refuses changes before this is asked."""

    def _on_charge(self, stamp_ns, charge_c, _):
        volts, clipped = self.core.step(charge_c)
        self.rate.tick()
        self.voltage_pub.publish(volts, stamp_ns, flag=clipped)

    def _status(self):
        return self.core.status(self.rate.rate_hz())


def main(args=None):
    main_for(SensorAcquisition, args=args)


if __name__ == '__main__':
    main()
