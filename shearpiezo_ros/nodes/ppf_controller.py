"""ppf_controller: V_s -> V_a command through the PPF core (``shearpiezo_ros.ppf``).

Gains are parameters, tuned at runtime through the standard parameter services (what
``ros2 param set`` and ``shearpiezo param set`` call); an invalid value is refused with the
core's reason and changes nothing. ``frequency_hz`` = 0 or ``h0`` = 0, at start-up or set at
runtime, mean "take f1 or H0 from the reduced model file": the model's value is what the
parameter then holds, so ``param get`` shows the value in force.
"""
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from shearpiezo_ros import model_defaults, ppf, topics
from shearpiezo_ros.nodes.common import RateMeter, RigNode, main_for
from shearpiezo_ros.param_values import Bounds
from shearpiezo_ros.ppf import SwitchedPPF
from shearpiezo_ros.rig.cores import ppf_status

_FROM_MODEL = ('frequency_hz', 'h0')  # 0 means the model's f1, H0


class PpfControllerNode(RigNode):
    SAMPLE_STAMPED_PARAMETERS = True  # see _on_voltage

    def __init__(self, **kwargs):
        super().__init__('ppf_controller', **kwargs)
        self.declare_sample_rate()
        self.declare('model_file', 'beam_model.npz', 'reduced model giving the defaults of '
                     'frequency_hz and h0', read_only=True)
        # Read at start, so that a bad file is one line naming it (ValueError), not a
        # refused frequency_hz = 0 later.
        self.design = dict(zip(_FROM_MODEL, model_defaults.first_mode_and_h0(
            self.get_parameter('model_file').value)))
        self.declare('enabled', False, 'close the loop; when false the command is 0 V and '
                     'the filter restarts from rest when enabled (bumpless)')
        self.declare('gain', 0.3, 'PPF gain g, 0 <= g < 1',
                     bounds=Bounds(0.0, 1.0, high_open=True))
        self.declare('damping', 0.3, 'filter damping zeta_f, 0 < zeta_f <= 10',
                     bounds=Bounds(0.0, 10.0, low_open=True))
        self.declare('frequency_hz', 0.0, 'filter frequency f_f [Hz] (0: the model\'s f1)')
        low, high = ppf.h0_range(self.design['h0'])
        self.declare('h0', 0.0, 'low-frequency gain of H22 = V_s/V_a [V/V] (0: the model\'s)',
                     constraints=f'0, or in [{low:.6g}, {high:.6g}]: the sign of the model\'s '
                     f'H0 ({self.design["h0"]:.6g}) and within a factor of '
                     f'{ppf.H0_RANGE_FACTOR:g} of it')
        self.declare('output_limit_v', 200.0, 'controller output saturation [V], 0 < limit '
                     '<= 1000 (the driver enforces the actuator limits regardless)',
                     read_only=True, bounds=Bounds(0.0, 1000.0, low_open=True))
        self.declare('state_decimation', 20, 'publish /controller/state every N samples',
                     bounds=(1, 100000))
        self.rate = RateMeter()
        self._samples = 0
        self.core = None
        self.controller = None
        self.add_pre_set_parameters_callback(self._zeros_from_model)
        self.set_parameters([self.get_parameter(name) for name in _FROM_MODEL])
        self.apply(self.values())
        self.command_pub = self.scalar_publisher(topics.ACTUATOR_COMMAND)
        self.state_pub = self.publisher(topics.CONTROLLER_STATE)
        self.subscribe_scalar(topics.SENSOR_VOLTAGE, self._on_voltage, rate_checked=True)
        self.publish_diagnostics_every(1.0, self._status)
        self.accept_runtime_changes()

    def _zeros_from_model(self, parameters):
        """Before a change is validated: frequency_hz = 0 or h0 = 0 become the model's f1 or
        H0."""
        return [Parameter(p.name, value=self.design[p.name])
                if p.name in _FROM_MODEL and p.type_ == Parameter.Type.DOUBLE and p.value == 0.0
                else p for p in parameters]

    def apply(self, values):
        ppf.check_h0(values['h0'], self.design['h0'])
        if self.core is None:
            self.core = SwitchedPPF(values)
        else:
            self.core.apply(values)
        self.controller = self.core.controller
        self._state_decimation = values['state_decimation']

    def _on_voltage(self, stamp_ns, sensor_v, _):
        self.parameter_log.at_sample(stamp_ns)  # accepted changes act from this sample
        command = self.core.step(sensor_v)
        self.rate.tick()
        self.command_pub.publish(command, stamp_ns)
        self._samples += 1
        if self._samples % self._state_decimation == 0:
            s = self.controller.state
            self.state_pub.publish(Float64MultiArray(data=[
                command, s.v_a_1, float(self.core.enabled), float(self.controller.saturated)]))

    def _status(self):
        return ppf_status(self.core, self.rate.rate_hz())


def main(args=None):
    main_for(PpfControllerNode, args=args)


if __name__ == '__main__':
    main()
