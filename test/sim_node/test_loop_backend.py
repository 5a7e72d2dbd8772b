"""sim_node.loop_backend.SimulationBackend: unpaced, time is the samples' only; paced, the
DAQ's hold is also wall time (a clock the test steps past the hold)."""
from sim_node.loop_backend import SimulationBackend
from sim_node.rig_sim import DISTURBANCE_DEFAULTS

SIM = {'model_file': 'beam_model.npz', 'damping.zeta1': 0.0, 'daq_watchdog_periods': 10,
       **{f'disturbance.{k}': v for k, v in DISTURBANCE_DEFAULTS.items()}}
HOLD_S = 10 / 2000.0  # daq_watchdog_periods at 2 kHz


class SteppedClock:
    def __init__(self):
        self.now_s = 100.0

    def __call__(self):
        return self.now_s


def stalled_after_a_write(paced):
    """A backend written 50 V, then stalled twice the DAQ's hold of wall time."""
    clock = SteppedClock()
    backend = SimulationBackend(SIM, 2000.0, paced=paced, clock=clock)
    backend.read()
    backend.write(50.0)
    clock.now_s += 2 * HOLD_S
    return backend


def test_an_unpaced_run_stalled_longer_than_the_daqs_hold_keeps_its_output():
    """A run as fast as possible stalled by a loaded machine between two periods must
    compute what an unstalled one does: the hold counts periods only."""
    backend = stalled_after_a_write(paced=False)
    backend.read()
    backend.write(51.0)
    assert backend.output_v == 51.0 and not backend.watchdog_expired


def test_a_paced_run_stalled_longer_than_the_daqs_hold_gets_0_v():
    backend = stalled_after_a_write(paced=True)
    assert backend.watchdog_expired and backend.output_v == 0.0
