"""experiments.frf: H1 and coherence on a known system, the chirp within the DAC limit."""
import numpy as np
import pytest
import scipy.signal

from shearpiezo_ros.experiments import frf

RATE = 2000.0


def _sdof_discrete(fn=30.0, zeta=0.05, rate=RATE):
    wn = 2 * np.pi * fn
    b, a, _ = scipy.signal.cont2discrete(([wn**2], [1, 2 * zeta * wn, wn**2]), 1 / rate, 'zoh')
    return np.ravel(b), a


def test_h1_of_a_known_second_order_system_on_noise_and_coherence_one():
    b, a = _sdof_discrete()
    u = np.random.default_rng(0).standard_normal(2**17)
    y = scipy.signal.lfilter(b, a, u)
    est = frf.h1_estimate(u, y, RATE, nperseg=4096)
    _, exact = scipy.signal.freqz(b, a, worN=est.frequencies_hz, fs=RATE)
    band = (est.frequencies_hz > 2) & (est.frequencies_hz < 400)
    rel = np.abs(est.response[band] - exact[band]) / np.abs(exact[band])
    assert np.median(rel) < 0.01 and rel.max() < 0.15  # leakage only at the sharp peak
    assert np.all(est.coherence[band] > 0.97)


def test_periodic_chirp_with_a_period_window_gives_the_exact_response_and_coherence_1():
    b, a = _sdof_discrete()
    period = 4096
    u = frf.chirp(RATE, period / RATE, 100.0, 1.0, 700.0, periods=6)
    y = scipy.signal.lfilter(b, a, u)
    est = frf.h1_estimate(u[period:], y[period:], RATE, nperseg=period, window='boxcar',
                          noverlap=0)
    _, exact = scipy.signal.freqz(b, a, worN=est.frequencies_hz, fs=RATE)
    band = (est.frequencies_hz >= 2) & (est.frequencies_hz <= 600)
    np.testing.assert_allclose(est.response[band], exact[band], rtol=2e-3)
    np.testing.assert_allclose(est.coherence[band], 1.0, atol=1e-9)


def test_output_noise_lowers_coherence_but_h1_stays_unbiased():
    b, a = _sdof_discrete()
    rng = np.random.default_rng(1)
    u = rng.standard_normal(2**17)
    clean = scipy.signal.lfilter(b, a, u)
    noisy = clean + rng.standard_normal(u.size) * 0.5 * clean.std()
    est = frf.h1_estimate(u, noisy, RATE, nperseg=4096)
    ref = frf.h1_estimate(u, clean, RATE, nperseg=4096)
    f = est.frequencies_hz
    weak = (f > 100) & (f < 300)  # |H| < 0.1: the noise dominates
    assert np.median(est.coherence[weak]) < 0.9 < np.min(ref.coherence[weak])
    strong = (f > 20) & (f < 40)
    assert np.median(np.abs(est.response[strong] / ref.response[strong] - 1)) < 0.02


def test_chirp_stays_within_the_dac_limit_and_sweeps_the_band():
    u = frf.chirp(10000.0, 2.0, 200.0, 1.0, 1000.0)
    assert np.abs(u).max() <= 200.0 and np.abs(u).max() > 199.0
    assert u.size == 20000
    with pytest.raises(ValueError, match='amplitude_v'):
        frf.chirp(10000.0, 2.0, 200.5)
    with pytest.raises(ValueError, match='f_stop_hz'):
        frf.chirp(2000.0, 2.0, 100.0, 1.0, 1000.0)


@pytest.mark.parametrize('window, noverlap', [('hann', None), ('hann', 1000), ('boxcar', 0)])
def test_h1_and_coherence_are_those_of_scipys_welch_spectra(window, noverlap):
    """The estimator's own spectra give what scipy.signal's welch and csd give."""
    b, a = _sdof_discrete()
    rng = np.random.default_rng(2)
    u = rng.standard_normal(20000)
    y = scipy.signal.lfilter(b, a, u) + 0.1 * rng.standard_normal(u.size)
    est = frf.h1_estimate(u, y, RATE, nperseg=2048, window=window, noverlap=noverlap)
    kw = dict(fs=RATE, window=window, nperseg=2048, noverlap=noverlap)
    f, s_uu = scipy.signal.welch(u, **kw)
    _, s_yy = scipy.signal.welch(y, **kw)
    _, s_uy = scipy.signal.csd(u, y, **kw)
    np.testing.assert_array_equal(est.frequencies_hz, f)
    excited = s_uu > 1e-12 * s_uu.max()  # not DC, which each segment's mean removal empties
    np.testing.assert_allclose(est.response[excited], (s_uy / s_uu)[excited], rtol=1e-9)
    np.testing.assert_allclose(est.coherence[excited],
                               (np.abs(s_uy) ** 2 / (s_uu * s_yy))[excited], rtol=1e-9)
    assert not est.response[~excited].any() and not est.coherence[~excited].any()


def test_chirp_is_scipys_logarithmic_sweep_from_0_v():
    u = frf.chirp(2000.0, 1.5, 100.0, 1.0, 700.0, periods=2)
    t = np.arange(3000) / 2000.0
    one = 100.0 * scipy.signal.chirp(t, 1.0, 1.5, 700.0, method='logarithmic', phi=-90.0)
    np.testing.assert_allclose(u, np.tile(one, 2), rtol=0, atol=1e-9)
    assert u[0] == 0.0


def test_h1_refuses_a_window_or_overlap_it_does_not_have():
    with pytest.raises(ValueError, match="window must be 'hann' or 'boxcar', got 'hamming'"):
        frf.h1_estimate(np.ones(100), np.ones(100), RATE, 32, window='hamming')
    with pytest.raises(ValueError, match='noverlap must be in 0..31, got 32'):
        frf.h1_estimate(np.ones(100), np.ones(100), RATE, 32, noverlap=32)


def test_sweep_is_capped_at_0_4_of_the_rate_and_says_so():
    assert frf.sweep_stop_hz(1000.0, 10000.0) == (1000.0, None)
    stop, note = frf.sweep_stop_hz(1000.0, 2000.0)
    assert stop == 800.0 and '0.4' in note and '800' in note


def test_h1_refuses_unequal_or_non_finite_signals():
    with pytest.raises(ValueError, match='same length'):
        frf.h1_estimate(np.ones(100), np.ones(99), RATE, 32)
    with pytest.raises(ValueError, match='y must be finite'):
        frf.h1_estimate(np.ones(100), np.r_[np.ones(99), np.nan], RATE, 32)


def test_plant_frf_checks_shapes_and_grid():
    f = np.array([0.0, 1.0, 2.0])
    h = np.ones((3, 2, 2), dtype=complex)
    plant = frf.PlantFrf.from_matrix(f, h)
    assert plant.h21.dtype == complex
    with pytest.raises(ValueError, match='h22'):
        frf.PlantFrf(f, h[:, 0, 0], h[:, 0, 1], h[:, 1, 0], np.ones(2))
    with pytest.raises(ValueError, match='increasing'):
        frf.PlantFrf.from_matrix(f[::-1], h)
