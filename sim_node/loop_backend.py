"""The ``simulation`` backend of the rig loop: sim_node's SimulatedRig and DAQ output
watchdog stepped inside the loop, one sample per read/write, built from sim_node's own
parameter values (model, ``damping.zeta1``, ``disturbance.*``, ``daq_watchdog_periods``)."""
import math
import time

from shearpiezo_ros.hardware import LoopBackend
from sim_node.rig_sim import (DaqOutputWatchdog, SimulatedRig, beam_model,
                              daq_wall_timeout_s, disturbance_spec)


class SimulationBackend(LoopBackend):
    """sim_node's rig, read and written by the loop.

    Parameters
    ----------
    values : dict
        sim_node's parameter values (``sim_node.node.SimNode`` declares them).
    sample_rate_hz : float
        The loop's rate [Hz].
    paced : bool
        The loop runs in real time: the DAQ's hold is also ``daq_watchdog_periods`` of wall
        time, as its hardware clock's. Unpaced, time is the samples' only, and a loop
        stalled by the machine's load must not change the run.
    clock : callable
        The steady clock [s] the DAQ's wall-time hold is measured on.
    """

    def __init__(self, values, sample_rate_hz, paced=True, clock=time.monotonic):
        self.clock = clock
        model = beam_model(values)
        self.rig = SimulatedRig(model, sample_rate_hz, disturbance_spec(values, model))
        periods = values['daq_watchdog_periods']
        wall_s = daq_wall_timeout_s(periods, sample_rate_hz, 0.0) if paced else math.inf
        self.daq = DaqOutputWatchdog(periods, wall_s)
        self.closed = False
        self._written_s = None  #: when the write not yet settled came [s]
        self._sample = None  #: the sensors at the current sample, once computed

    @property
    def watchdog_expired(self):
        self.settle()
        return self.daq.expired(self.clock())

    @property
    def output_v(self):
        self.settle()
        return 0.0 if self.watchdog_expired or self.daq.held is None else self.daq.written_v

    def prepare(self, samples):
        self.rig.disturbance.prepare(self.rig.k, samples)

    def read(self):
        self.settle()
        if self._sample is None:
            self._sample = self.rig.sample()
        return self._sample

    def write(self, volts):
        self.settle()
        now = self.clock()
        self.daq.expired(now)  # written after the hold ran out: the output is at 0 V already
        self.daq.write(volts)
        self._written_s = now

    def settle(self):
        """The beam over the period the write holds, and the next sample's sensors: the
        world's part of the period, which the loop runs after timing its write (the real
        rig's beam moves by itself). Run by anything that looks at the rig after a write,
        so each call of the contract sees what the hardware would."""
        now = self._written_s
        if now is None:
            return
        self._written_s = None
        self.rig.advance(self.daq.output(now))
        # The DAQ's hold counts from this write, as the hardware's does: a loop late
        # anywhere in its period (pacing, its watch, before or after a read) is silent.
        self.daq.ask(now)
        self._sample = self.rig.sample()

    def close(self):
        """0 V on the beam: the DAQ's output is set to rest."""
        self.settle()
        self.daq.write(0.0)
        self.closed = True
