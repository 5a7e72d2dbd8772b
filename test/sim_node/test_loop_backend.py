"""sim_node.loop_backend.SimulationBackend: unpaced, time is the samples' only."""
import time

from shearpiezo_ros.rig.cores import period_ns
from sim_node.loop_backend import SimulationBackend
from sim_node.rig_sim import DISTURBANCE_DEFAULTS

SIM = {'model_file': 'beam_model.npz', 'damping.zeta1': 0.0, 'daq_watchdog_periods': 10,
       **{f'disturbance.{k}': v for k, v in DISTURBANCE_DEFAULTS.items()}}


def test_an_unpaced_run_stalled_longer_than_the_daqs_hold_keeps_its_output():
    """A run as fast as possible stalled by a loaded machine between two periods must
    compute what an unstalled one does: the hold counts periods only."""
    backend = SimulationBackend(SIM, 2000.0, paced=False)
    backend.read()
    backend.write(50.0)
    time.sleep(20 * 1e-9 * period_ns({'sample_rate_hz': 2000.0}))  # twice the hold
    backend.read()
    backend.write(51.0)
    assert backend.output_v == 51.0 and not backend.watchdog_expired


def test_a_paced_run_stalled_longer_than_the_daqs_hold_gets_0_v():
    backend = SimulationBackend(SIM, 2000.0, paced=True)
    backend.read()
    backend.write(50.0)
    time.sleep(20 * 1e-9 * period_ns({'sample_rate_hz': 2000.0}))
    assert backend.watchdog_expired and backend.output_v == 0.0
