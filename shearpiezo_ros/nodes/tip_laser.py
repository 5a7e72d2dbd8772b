"""tip_laser: true tip displacement -> optoNCDT-1900-like reading z2 (NaN when out of range).

The sensor's range, resolution and noise are hardware, so read-only; the arithmetic is in
``signal_chain.LaserSensor``.
"""
from shearpiezo_ros import hardware, topics
from shearpiezo_ros.nodes.common import RateMeter, RigNode, main_for
from shearpiezo_ros.rig.cores import Laser


class TipLaser(RigNode):
    def __init__(self, **kwargs):
        super().__init__('tip_laser', **kwargs)
        self.declare_backend()
        self.declare_sample_rate()
        self.declare('measuring_range_m', 10e-3, 'full measuring range [m]', read_only=True,
                     bounds=(1e-6, 1.0))
        self.declare('resolution_m', 0.4e-6, 'output resolution [m]', read_only=True,
                     bounds=(1e-12, 1e-2))
        self.declare('noise_rms_m', 0.4e-6, 'measurement noise, rms [m]', read_only=True,
                     bounds=(0.0, 1e-2))
        self.declare('seed', 0, 'noise seed (reproducible runs)', read_only=True,
                     bounds=(0, 2**31 - 1))
        v = self.values()
        hardware.check_backend(v['backend'])
        self.core = Laser(v)
        self.rate = RateMeter()
        self.reading_pub = self.scalar_publisher(topics.TIP_LASER)
        self.subscribe_scalar(topics.TIP_DISPLACEMENT_TRUE, self._on_tip, rate_checked=True)
        self.publish_diagnostics_every(1.0, self._status)
        self.accept_runtime_changes()

    def apply(self, values):
        """Every parameter here is read-only: rclpy refuses changes before this is asked."""

    def _on_tip(self, stamp_ns, displacement_m, _):
        value, in_range = self.core.measure(stamp_ns, displacement_m)
        self.rate.tick()
        self.reading_pub.publish(value, stamp_ns, flag=not in_range)

    def _status(self):
        return self.core.status(self.rate.rate_hz())


def main(args=None):
    main_for(TipLaser, args=args)


if __name__ == '__main__':
    main()
