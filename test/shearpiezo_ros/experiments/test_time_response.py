"""experiments.time_response: settling, saturation and the linear limit on known signals."""
import math

import numpy as np
import pytest

from shearpiezo_ros.experiments import time_response as tr


def test_settling_time_of_a_decaying_sine_is_the_envelope_crossing():
    rate, zeta, wn, a0 = 10000.0, 0.01, 2 * np.pi * 30, 1e-3
    t = np.arange(0, 6, 1 / rate)
    z = np.where(t < 1, a0 * np.sin(wn * t), a0 * np.exp(-zeta * wn * (t - 1)) * np.sin(
        wn * (t - 1)))
    bound = 0.05 * a0
    envelope = math.log(20) / (zeta * wn)  # where a0 exp(-zeta wn t) = bound
    assert tr.settling_time(t, z, 1.0, bound) == pytest.approx(envelope, abs=1 / 30)
    assert tr.settling_time(t, z, 1.0, 2 * a0) == 0.0
    assert tr.settling_time(t[:20000], z[:20000], 1.0, bound) == math.inf  # still ringing
    assert tr.settling_time(t[:20000], z[:20000], 1.0, bound, hold_s=0.0) < 1.0
    with pytest.raises(ValueError, match='bound'):
        tr.settling_time(t, z, 1.0, 0.0)


def test_saturated_fraction_and_peaks():
    v = np.array([0.0, 100.0, 200.0, -200.0, 199.0])
    assert tr.saturated_fraction(v, 200.0) == pytest.approx(0.4)
    assert tr.peak_abs([1.0, np.nan, -3.0]) == 3.0


def test_linear_limit_scales_the_amplitude_to_the_voltage_limit():
    assert tr.linear_limit_amplitude(1.0, 400.0, 200.0) == 0.5
    assert tr.linear_limit_amplitude(2.0, 100.0) == 4.0
    assert tr.linear_limit_amplitude(1.0, 0.0) == math.inf
