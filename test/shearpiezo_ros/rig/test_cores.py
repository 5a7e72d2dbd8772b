"""shearpiezo_ros.rig.cores: a node's per-sample path gives the array path's bits."""
import numpy as np
from hypothesis import given, strategies as st

from shearpiezo_ros.rig.cores import Acquisition, Laser
from shearpiezo_ros.signal_chain import Adc, ChargeAmplifier, LaserSensor

ACQUISITION = {'sample_rate_hz': 2000.0, 'feedback_capacitance_f': 22e-9,
               'feedback_resistance_ohm': 2e6, 'adc_bits': 12, 'adc_range_v': 10.0}
LASER = {'sample_rate_hz': 2000.0, 'measuring_range_m': 10e-3, 'resolution_m': 0.4e-6,
         'noise_rms_m': 0.4e-6, 'seed': 1}
PERIOD_NS = 500_000


def charges(max_c):
    return st.lists(st.one_of(st.floats(-max_c, max_c), st.floats(allow_nan=True),
                              st.sampled_from([0.0, -0.0])), max_size=40)


@given(q=charges(1e-6))  # up to 45 V out of the amplifier: the ADC clips some
def test_acquisition_steps_as_the_amplifier_and_adc_blocks(q):
    core = Acquisition(ACQUISITION)
    stepped = [core.step(c) for c in q]
    amplifier = ChargeAmplifier(2000.0, 22e-9, 2e6)
    adc = Adc(12, 10.0)
    volts, clipped = adc.sample(amplifier.process_block(np.array(q, dtype=float)))
    assert np.array([v for v, _ in stepped], dtype=float).tobytes() == volts.tobytes()
    assert [c for _, c in stepped] == clipped.tolist()
    assert (core.adc.samples, core.adc.clipped_samples) == (adc.samples, adc.clipped_samples)


@given(z=charges(6e-3), first=st.integers(0, 10_000))
def test_laser_measures_each_stamp_as_the_sensors_block(z, first):
    core = Laser(LASER)
    measured = [core.measure((first + i) * PERIOD_NS, zi) for i, zi in enumerate(z)]
    values, in_range = LaserSensor(10e-3, 0.4e-6, 0.4e-6, 1).measure(np.array(z, dtype=float),
                                                                      first)
    assert np.array([v for v, _ in measured], dtype=float).tobytes() == values.tobytes()
    assert [r for _, r in measured] == in_range.tolist()
    assert core.out_of_range == int(np.count_nonzero(~in_range))


def test_the_diagnostics_levels_are_diagnostic_msgs_own():
    """The cores name the levels without importing ROS; /diagnostics must carry them as the
    message type defines them (an int there was published as a wrong byte)."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from shearpiezo_ros.rig import cores
    assert (cores.OK, cores.WARN, cores.ERROR) == (
        DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)
