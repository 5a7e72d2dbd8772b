"""RigLoops built from the values the shipped bag (test/data/ppf_gain_step) logged for every
node: the tests of the loop, its backends and its safety share them."""
import copy
import functools
import math
import pathlib

import numpy as np

from shearpiezo_ros.bag import parameters
from shearpiezo_ros.bag.reader import open_bag
from shearpiezo_ros.hardware import LoopBackend
from shearpiezo_ros.rig import loop as rig_loop
from sim_node.loop_backend import SimulationBackend

SHIPPED = pathlib.Path(__file__).resolve().parents[2] / 'data' / 'ppf_gain_step'
# The shipped bag predates these sim_node parameters; the graph ran as at their defaults.
SIM_ADDED_SINCE = {'daq_watchdog_periods': 1000, 'damping.zeta1': 0.0}


def logged_values(bag):
    """{node: initial values} and the later changes, as the bag's parameter log holds them."""
    found = parameters.changes(bag)
    initial = {c.node.lstrip('/'): c.values for c in found if c.initial}
    return initial, [c for c in found if not c.initial]


def shipped_values():
    """{node: initial values} of the shipped bag, sim_node's completed with SIM_ADDED_SINCE
    (a copy of its own for each caller, who may change it)."""
    return copy.deepcopy(_shipped_values())


@functools.cache
def _shipped_values():
    """Read once a process: opening the bag and its parameter log took 0.3 CPU s, and the
    modules that share these values call for them at collection and in most tests."""
    initial, _ = logged_values(open_bag(SHIPPED))
    return {**initial, 'sim_node': {**SIM_ADDED_SINCE, **initial['sim_node']}}


def simulation_backend(sim_values, paced=False):
    """The simulation backend of sim_node's ``sim_values``, at their rate; unpaced unless
    ``paced`` (then the DAQ's hold is also wall time: a test stalled by the machine's load
    would otherwise trip it)."""
    return SimulationBackend(sim_values, sim_values['sample_rate_hz'], paced)


def run_as_logged(bag, samples):
    """The loop of the bag's values run ``samples`` periods with the bag's later changes
    sent at their logged samples; (loop, rows)."""
    initial, later = logged_values(bag)
    sim = {**SIM_ADDED_SINCE, **initial['sim_node']}
    loop = rig_loop.RigLoop(simulation_backend(sim),
                            {name: initial[name] for name in rig_loop.RIG_NODES})
    rows = np.zeros((samples, len(rig_loop.COLUMNS)))
    values = dict(initial['ppf_controller'])
    for k in range(samples):
        for change in later:
            if change.stamp_ns == k * loop.period_ns:
                values.update(change.values)
                loop.inbox.put(('apply', change.node.lstrip('/'), dict(values)))
        loop.step(rows[k])
    return loop, rows


def saturating_values():
    """The shipped values with the PPF gain and the base sine raised until the command
    saturates at the actuator's 200 V from the first periods on."""
    values = shipped_values()
    return {**values, 'ppf_controller': {**values['ppf_controller'], 'gain': 0.9},
            'sim_node': {**values['sim_node'], 'disturbance.amplitude_m_per_s2': 20.0}}


def codes_per_tick(safety):
    """DAC codes ``safety`` (an ActuatorSafety) moves at most in a tick: on the DAC grid a
    tick moves by whole codes within the slew bound, floor(max_step / code_step) of them,
    so a slew limit of 2.9 codes a period ramps at 2 codes a period, not 2.9."""
    return math.floor(safety.max_step_v / safety.code_step_v)


def ramp_periods(volts, safety):
    """Ticks of ``safety`` from ``volts`` [V] (on its grid) to 0 V at its slew limit."""
    return math.ceil(round(abs(volts) / safety.code_step_v) / codes_per_tick(safety))


class FaultInjecting(LoopBackend):
    """``backend`` with a ``fault`` the test sets."""

    def __init__(self, backend):
        self.backend = backend
        self.fault = ''

    @property
    def watchdog_expired(self):
        return self.backend.watchdog_expired

    @property
    def output_v(self):
        return self.backend.output_v

    def read(self):
        return self.backend.read()

    def write(self, volts):
        self.backend.write(volts)

    def settle(self):
        self.backend.settle()

    def close(self):
        self.backend.close()
