"""The identification analysis on signals whose answer is known (no ROS)."""
import math

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings, strategies as st

from shearpiezo_ros.experiments import identify, model_only as mo, time_response

FS = 2000.0


def _resonator(f_hz, zeta, fs=FS):
    """A discrete 2nd-order resonator (impulse invariant poles), b, a for lfilter."""
    r = math.exp(-zeta * 2 * math.pi * f_hz / fs)
    theta = 2 * math.pi * f_hz * math.sqrt(1 - zeta**2) / fs
    return np.array([0.0, 1.0]), np.array([1.0, -2 * r * math.cos(theta), r * r])


@settings(max_examples=25, deadline=None)
@given(amplitude=st.floats(1.0, 200.0), slew=st.floats(1e4, 1e6))
def test_actuator_chirp_stays_within_amplitude_and_slew_and_starts_and_ends_at_rest(
        amplitude, slew):
    u = identify.actuator_chirp(FS, 1.0, amplitude, 800.0, 2, slew)
    assert np.max(np.abs(u)) <= amplitude * (1 + 1e-12)
    # The DAC-rate slew of the sampled chirp, with the margin of SLEW_MARGIN left over.
    assert np.max(np.abs(np.diff(u))) * FS <= slew
    assert u[0] == pytest.approx(0.0, abs=1e-9) and abs(u[1999]) < 1e-9 * amplitude + 1e-12


def test_estimate_of_a_resonator_is_exact_on_the_period_grid_and_finds_f1_and_zeta():
    n = 2000
    u = identify.actuator_chirp(FS, n / FS, 100.0, 800.0, 4, 1e5)
    b, a = _resonator(30.0, 0.05)
    y = scipy.signal.lfilter(b, a, u)
    est = identify.estimate(u, y, y, FS, n)
    f = est['h12'].frequencies_hz
    _, expected = scipy.signal.freqz(b, a, worN=f, fs=FS)
    band = (f > 2) & (f < 600)
    # What is left of the start-up transient after one period: exp(-zeta w T) ~ 1e-4.
    assert np.allclose(est['h12'].response[band], expected[band], rtol=1e-3)
    assert np.all(est['h12'].coherence[band] > 0.999999)
    hp_guess = identify.f1_guess(f, est['h12'].response, 1.0)
    assert hp_guess == pytest.approx(30.0, abs=1.0)


def test_estimate_refuses_missing_samples_and_too_few_periods():
    u = np.ones(6000)
    with pytest.raises(ValueError, match='at least 3 chirp periods'):
        identify.estimate(u, u, u, FS, 2500)
    y = u.copy()
    y[4000] = np.nan
    with pytest.raises(ValueError, match='tip displacement'):
        identify.estimate(u, u, y, FS, 2000)


def test_f1_guess_takes_the_lowest_resonance_not_the_largest():
    f = np.linspace(0, 300, 3001)
    s = 2j * np.pi * f
    w1, w2 = 2 * np.pi * 30, 2 * np.pi * 140
    h = w1**2 / (s**2 + 0.2 * w1 * s + w1**2) + 3 * w2**2 / (s**2 + 0.02 * w2 * s + w2**2)
    # A start value for the fits (mode 2's residual shifts the peak a little).
    assert identify.f1_guess(f, h, 3.6) == pytest.approx(30.0, rel=0.1)


def test_f1_guess_without_a_resonance_says_so():
    f = np.linspace(0, 300, 301)
    with pytest.raises(ValueError, match='no resonance'):
        identify.f1_guess(f, 1 / (1 + 1j * f / 10), 3.6)


def test_transient_frf_of_a_record_that_decays_is_exact_on_a_padded_grid():
    b, a = _resonator(30.0, 0.05)
    t = np.arange(4000) / FS
    u = np.where(t < 1.0, scipy.signal.chirp(t, 1, 1.0, 500, method='log', phi=-90), 0)
    y = scipy.signal.lfilter(b, a, u)
    est = identify.transient_frf(u, y, FS, 16000)
    _, expected = scipy.signal.freqz(b, a, worN=est.frequencies_hz, fs=FS)
    band = (est.frequencies_hz > 2) & (est.frequencies_hz < 400)
    assert np.allclose(est.response[band], expected[band], rtol=1e-4)
    assert np.all(np.isnan(est.coherence))


def test_on_samples_places_values_by_stamp_and_leaves_gaps_nan():
    out = identify.on_samples([0.0, 0.0015, 0.001], [1.0, 4.0, 3.0], FS, 5)
    assert out[0] == 1.0 and out[2] == 3.0 and out[3] == 4.0
    assert np.isnan(out[1]) and np.isnan(out[4])


def test_identify_figures_of_the_model_at_both_damping_levels():
    for zeta in (0.11, 0.01):
        m = mo.load(zeta1=zeta)
        p = mo.plant_frf(m)
        fig = identify.figures(p.frequencies_hz, p.h12, p.h22, mo.corner_hz(m))
        assert fig['f1_hz'] == pytest.approx(29.5, rel=1e-3)
        assert fig['zeta1'] == pytest.approx(zeta, rel=0.02)
        assert fig['h0_v_per_v'] == pytest.approx(m.h0_v_per_v, rel=0.02)


def test_time_response_saturation_is_read_on_the_command_not_the_dac_grid():
    t = np.arange(4000) / FS
    command = np.clip(300 * np.sin(2 * np.pi * 30 * t), -200, 200)
    applied = np.clip(command, -199.95, 199.95)  # the DAC's last code below the limit
    run = {'time_s': t, 'tip_m': 1e-4 * np.sin(2 * np.pi * 30 * t), 'command_v': command,
           'applied_v': applied}
    fig = time_response.figures(run, run, run, 1.0, 2.0, 200.0)
    assert fig['saturated_fraction'] == pytest.approx(np.mean(np.abs(command) >= 200))
    assert fig['saturated_fraction'] > 0.3
