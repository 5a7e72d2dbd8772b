"""sim_node's core: the reduced beam, the base disturbance and the sample count.

Each sample k follows the rig's order: sample the sensors (the actuator still holds the
voltage of the previous sample), let the loop answer, then hold the answer and the base
acceleration over [t_k, t_k+1) while the beam advances (zero-order hold, exact).
"""
from dataclasses import dataclass

from sim_node.beam import ReducedBeam
from sim_node.disturbance import BaseDisturbance

INPUTS = ('base_acceleration', 'actuator_voltage')
OUTPUTS = ('tip_displacement', 'sensor_charge')


@dataclass(frozen=True)
class Sample:
    """What the rig's sensors see at sample ``k`` (time ``k / sample_rate_hz``)."""
    k: int
    base_acceleration_m_per_s2: float
    tip_displacement_m: float
    sensor_charge_c: float


class SimulatedRig:
    """Step the reduced model in the rig's sample-answer-hold order.

    Parameters
    ----------
    model : sim_node.model.model_file.ReducedModel
        The reduced beam; its inputs and outputs are found by name.
    sample_rate_hz : float
        Control rate [Hz].
    disturbance : sim_node.disturbance.DisturbanceSpec or None
        The base excitation (None: off); switch later with ``disturbance.configure``.
    """

    def __init__(self, model, sample_rate_hz, disturbance=None):
        missing = [n for n in INPUTS if n not in model.input_names] + \
            [n for n in OUTPUTS if n not in model.output_names]
        if missing:
            raise ValueError(f'reduced model lacks {missing[0]!r}; inputs '
                             f'{model.input_names}, outputs {model.output_names}')
        order_in = [model.input_names.index(n) for n in INPUTS]
        order_out = [model.output_names.index(n) for n in OUTPUTS]
        self.beam = ReducedBeam(model.A, model.B[:, order_in], model.C[order_out],
                                model.D[order_out][:, order_in], sample_rate_hz)
        self.disturbance = BaseDisturbance(sample_rate_hz, disturbance)
        self.sample_rate_hz = float(sample_rate_hz)
        self.k = 0
        self.held_voltage_v = 0.0
        self._base = self.disturbance.value(0)

    @property
    def time_s(self):
        return self.k / self.sample_rate_hz

    def sample(self):
        """The sensors at the current sample (the actuator holds the previous answer)."""
        tip, charge = self.beam.output((self._base, self.held_voltage_v))
        return Sample(self.k, self._base, float(tip), float(charge))

    def advance(self, applied_voltage_v):
        """Hold ``applied_voltage_v`` [V] over this sample and move to the next one."""
        self.held_voltage_v = float(applied_voltage_v)
        self.beam.advance((self._base, self.held_voltage_v))
        self.k += 1
        self._base = self.disturbance.value(self.k)
