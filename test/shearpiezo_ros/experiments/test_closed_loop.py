"""experiments.closed_loop: figures of PPF on a plant with a known closed loop."""
import numpy as np
import pytest

from shearpiezo_ros.experiments import closed_loop
from shearpiezo_ros.experiments.frf import PlantFrf
from shearpiezo_ros.ppf import PPFParameters

FN, ZETA = 30.0, 0.05


def _collocated_plant(f):
    """One mode, H11 = H12 = H21 = H22 = wn^2 / (wn^2 - w^2 + 2 j zeta wn w) (H0 = 1)."""
    w, wn = 2 * np.pi * f, 2 * np.pi * FN
    h = wn**2 / (wn**2 - w**2 + 2j * ZETA * wn * w)
    return PlantFrf(f, h, h, h, h)


def test_closed_loop_matches_the_algebra_of_positive_feedback():
    f = np.linspace(0, 200, 4001)
    plant = _collocated_plant(f)
    p = PPFParameters(gain=0.3, damping=0.3, frequency_hz=FN, h0=1.0)
    s = 2j * np.pi * f
    wf = 2 * np.pi * FN
    k = 0.3 * wf**2 / (s**2 + 2 * 0.3 * wf * s + wf**2)
    h = plant.h22
    np.testing.assert_allclose(closed_loop.tip_response(p, plant), h / (1 - h * k), rtol=1e-12)
    np.testing.assert_allclose(closed_loop.sensor_response(p, plant), h / (1 - h * k),
                               rtol=1e-12)
    np.testing.assert_allclose(closed_loop.command_per_base(p, plant), k * h / (1 - h * k),
                               rtol=1e-12)
    np.testing.assert_allclose(closed_loop.loop_gain(p, plant), h * k, rtol=1e-12)


def test_peak_and_low_frequency_figures():
    f = np.linspace(0, 200, 40001)
    plant = _collocated_plant(f)
    p = PPFParameters(gain=0.3, damping=0.3, frequency_hz=FN, h0=1.0)
    out = closed_loop.predict(p, plant, FN)
    closed = closed_loop.tip_response(p, plant)
    band = (f >= 15) & (f <= 60)
    expected = 20 * np.log10(np.abs(plant.h11[band]).max() / np.abs(closed[band]).max())
    assert out['peak_reduction_db'] == pytest.approx(expected, rel=1e-12)
    assert out['peak_reduction_db'] > 10  # PPF on a lightly damped collocated mode
    i = np.flatnonzero(f == 15.0)[0]
    assert out['lf_gain_change_db_15hz'] == pytest.approx(
        20 * np.log10(abs(closed[i] / plant.h11[i])), rel=1e-9)
    assert out['gain_margin_db'] == pytest.approx(-20 * np.log10(0.3), rel=1e-9)  # 1/g at DC
    assert 0 < out['phase_margin_frequency_hz'] < 2 * FN  # |L| = 10 g at f1: a crossover


def test_gain_zero_changes_nothing():
    f = np.linspace(0, 200, 2001)
    plant = _collocated_plant(f)
    out = closed_loop.predict(PPFParameters(0.0, 0.3, FN, 1.0), plant, FN)
    assert out['peak_reduction_db'] == 0.0 and out['lf_gain_change_db_15hz'] == 0.0
    assert out['command_v_per_m_per_s2_peak'] == 0.0


def test_interpolated_15_hz_reading_off_grid():
    f = np.linspace(0, 200, 2002)  # 15 Hz is not on this grid
    plant = _collocated_plant(f)
    p = PPFParameters(0.3, 0.3, FN, 1.0)
    fine = _collocated_plant(np.sort(np.r_[f, 15.0]))
    a = closed_loop.predict(p, plant, FN)['lf_gain_change_db_15hz']
    b = closed_loop.predict(p, fine, FN)['lf_gain_change_db_15hz']
    assert a == pytest.approx(b, abs=1e-4)


def test_empty_peak_band_is_refused():
    f = np.linspace(0, 10, 11)
    with pytest.raises(ValueError, match='peak band'):
        closed_loop.band_peak(f, np.ones(11), 30.0)
