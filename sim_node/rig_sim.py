"""sim_node's core: the reduced beam, the base disturbance and the sample count.

Each sample k follows the rig's order: sample the sensors (the actuator still holds the
voltage of the previous sample), let the loop answer, then hold the answer and the base
acceleration over [t_k, t_k+1) while the beam advances (zero-order hold, exact).
"""
import math
from typing import NamedTuple

import numpy as np

from shearpiezo_ros import model_defaults
from sim_node.beam import ReducedBeam
from sim_node.disturbance import BaseDisturbance, DisturbanceSpec

INPUTS = ('base_acceleration', 'actuator_voltage')
OUTPUTS = ('tip_displacement', 'sensor_charge')


# ROS parameter 'disturbance.<field>' <-> DisturbanceSpec field; 0 has a meaning for two.
DISTURBANCE_DEFAULTS = {
    'mode': 'off', 'amplitude_m_per_s2': 1.0, 'frequency_hz': 0.0, 'f0_hz': 1.0,
    'f1_hz': 1000.0, 'duration_s': 10.0, 'sweep': 'linear', 'rms_m_per_s2': 1.0, 'seed': 0,
    'start_s': 0.0, 'stop_s': 0.0}
DISTURBANCE_HELP = {
    'mode': "'off', 'sine', 'chirp' or 'noise'", 'amplitude_m_per_s2': 'sine/chirp peak',
    'frequency_hz': 'sine frequency [Hz] (0: the model\'s f1)', 'f0_hz': 'chirp start [Hz]',
    'f1_hz': 'chirp end [Hz]', 'duration_s': 'chirp sweep time [s]',
    'sweep': "'linear' or 'log'", 'rms_m_per_s2': 'white-noise rms', 'seed': 'noise seed',
    'start_s': 'switch-on time [s]', 'stop_s': 'switch-off time [s] (0: never)'}



def beam_model(values):
    """The reduced model sim_node's parameter ``values`` name (``model_file``), with its
    first mode's damping set by ``damping.zeta1`` (0: the file's)."""
    from sim_node.model import damping
    from sim_node.model.model_file import load_reduced_model
    model = load_reduced_model(model_defaults.model_path(values['model_file']))
    return damping.with_modal_damping(model, damping.overrides(values['damping.zeta1']))


def disturbance_spec(values, model):
    """The base disturbance of sim_node's ``disturbance.*`` parameter ``values``."""
    fields = {f: values[f'disturbance.{f}'] for f in DISTURBANCE_DEFAULTS}
    fields['frequency_hz'] = fields['frequency_hz'] or float(model.frequencies_hz[0])
    fields['stop_s'] = fields['stop_s'] or math.inf
    return DisturbanceSpec.from_dict(fields)


class Sample(NamedTuple):
    """What the rig's sensors see at sample ``k`` (time ``k / sample_rate_hz``); a named
    tuple, immutable and built several times faster than a frozen dataclass."""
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
        # The beam's inputs (INPUTS order) in one array the beam reads as is: a sample
        # writes two items of it instead of building two arrays.
        self._u = np.array([self._base, self.held_voltage_v])

    @property
    def time_s(self):
        return self.k / self.sample_rate_hz

    def sample(self):
        """The sensors at the current sample (the actuator holds the previous answer)."""
        tip, charge = self.beam.output_floats(self._u)
        return Sample(self.k, self._base, tip, charge)

    def advance(self, applied_voltage_v):
        """Hold ``applied_voltage_v`` [V] over this sample and move to the next one."""
        self.held_voltage_v = self._u[1] = float(applied_voltage_v)
        self.beam.advance_array(self._u)
        self.k += 1
        self._base = self._u[0] = self.disturbance.value(self.k)


def daq_wall_timeout_s(periods, sample_rate_hz, lockstep_timeout_s):
    """Wall time [s] the simulated DAQ waits for an unanswered sample at most.

    The real DAQ's watchdog (NI 9264) counts ``periods`` of its hardware clock, i.e.
    ``periods / sample_rate_hz`` of wall time. A lockstep sim_node whose driver is dead
    steps only once per ``lockstep_timeout_s``, so counting sample periods alone would hold
    the last voltage ``periods x lockstep_timeout_s`` of wall time (1000 s at the defaults).
    The bound is never below two lockstep waits: a live loop slowed by load that misses one
    deadline answers the next sample within the second, and lockstep runs stay
    deterministic. Since sim_node steps at least once per ``lockstep_timeout_s``, a dead
    driver leaves 0 V on the beam within this bound plus one ``lockstep_timeout_s`` of the
    first sample it left unanswered (3 s at 2 kHz, 1000 periods and 1 s).
    """
    return max(periods / sample_rate_hz, 2.0 * lockstep_timeout_s)


class DaqOutputWatchdog:
    """The DAQ's output watchdog (NI 9264): a driver that stops updating gets 0 V.

    The DAQ holds the last voltage written; if no update comes for ``periods`` sample
    periods, or the driver leaves a sample unanswered for ``timeout_s`` of wall time,
    whichever comes first, it switches the output to 0 V (a step, as the hardware does) and
    keeps it there until an update of exactly 0 V: the driver is back at rest (re-armed
    after a ramp, or restarted), so the output never steps back up to a stale voltage. The
    watchdog starts with the first update.

    Wall time counts from the first sample the driver was asked for (:meth:`ask`) and has
    not answered, not from its last answer: a lockstep run that sim_node itself pauses (an
    acknowledging recorder behind, sim_node's own process stalled) between an answer and
    the next sample is not the driver's silence, and tripping there would make the run
    depend on the machine's load.

    Parameters
    ----------
    periods : int
        Sample periods an update is held at most, >= 1.
    timeout_s : float
        Wall time [s] a sample may wait for its answer at most (see
        :func:`daq_wall_timeout_s`).
    """

    def __init__(self, periods, timeout_s=math.inf):
        self.periods = periods
        self.timeout_s = timeout_s
        self.written_v = 0.0  #: the last update [V]
        self.asked_s = None  #: when the oldest unanswered sample was sent [s, steady clock]
        self.held = None  #: periods the last update has been held (None before the first)
        self.tripped = False
        self.trips = 0

    def ask(self, now_s):
        """A sample went to the driver at ``now_s`` [s]; its answer is awaited."""
        if self.asked_s is None:
            self.asked_s = now_s

    def write(self, volts):
        """An update from the driver: ``volts`` [V] at the actuator."""
        self.written_v, self.asked_s = volts, None
        self.held = 0
        if self.tripped and volts == 0.0:
            self.tripped = False

    def output(self, now_s):
        """The voltage the DAQ holds over the next sample period, from ``now_s`` [s]."""
        if self.held is None:
            return 0.0
        self.held += 1
        if self.held > self.periods:
            self._trip()
        return 0.0 if self.expired(now_s) else self.written_v

    def expired(self, now_s):
        """Is the output at 0 V at ``now_s`` [s]? Trips it if a sample has waited for its
        answer longer than ``timeout_s`` by then (the DAQ's clock runs whoever looks)."""
        silent = self.asked_s is not None and now_s - self.asked_s > self.timeout_s
        if silent and self.held is not None:
            self._trip()
        return self.tripped

    def _trip(self):
        if not self.tripped:
            self.tripped = True
            self.trips += 1
