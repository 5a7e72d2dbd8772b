"""experiments.modal: damping and f1 of known modes, H0 of a known plateau."""
import numpy as np
import pytest

from shearpiezo_ros.experiments import modal


def _receptance(f, fn, zeta, a=1.0):
    w, wn = 2 * np.pi * f, 2 * np.pi * fn
    return a / (wn**2 - w**2 + 2j * zeta * wn * w)


@pytest.mark.parametrize('zeta', [0.005, 0.01, 0.11, 0.3])
def test_half_power_is_exact_for_a_single_mode(zeta):
    f = np.linspace(1, 100, 200001)
    hp = modal.half_power(f, np.abs(_receptance(f, 29.5, zeta)))
    assert hp['zeta'] == pytest.approx(zeta, rel=1e-4)
    assert hp['natural_frequency_hz'] == pytest.approx(29.5, rel=1e-5)
    assert hp['peak_frequency_hz'] == pytest.approx(29.5 * np.sqrt(1 - 2 * zeta**2), abs=1e-3)


def test_half_power_looks_only_in_the_band():
    f = np.linspace(1, 200, 100001)
    h = _receptance(f, 29.5, 0.05) + 20 * _receptance(f, 143.0, 0.02)
    assert abs(modal.half_power(f, np.abs(h))['natural_frequency_hz'] - 143.0) < 1
    hp = modal.half_power(f, np.abs(h), (15, 60))
    assert hp['natural_frequency_hz'] == pytest.approx(29.5, rel=0.01)


@pytest.mark.parametrize('zeta', [0.01, 0.11])
def test_modal_fit_recovers_a_mode_on_a_residual_that_biases_half_power(zeta):
    f = np.linspace(1, 100, 4001)
    h = _receptance(f, 29.5, zeta, a=2.0 + 0.1j) + (3e-6 - 1e-7j) + 2e-7 * (f / 29.5) ** 2
    hp = modal.half_power(f, np.abs(h), (15, 60))
    fit = modal.modal_fit(f, h, hp['natural_frequency_hz'], hp['zeta'])
    assert fit['natural_frequency_hz'] == pytest.approx(29.5, rel=1e-7)
    assert fit['zeta'] == pytest.approx(zeta, rel=1e-6)
    assert fit['modal_constant'] == pytest.approx(2.0 + 0.1j, rel=1e-6)
    assert fit["residual"] == pytest.approx(3e-6 - 1e-7j, rel=1e-5)
    assert fit['rms_misfit_rel'] < 1e-8
    assert abs(hp['zeta'] / zeta - 1) > 1e-3  # the residual does bias half power


def test_h0_from_a_plateau_under_the_charge_amplifier_and_mode_1():
    f = np.geomspace(1, 100, 2000)
    h0, share, fc = -3.6e-5, 0.25, 3.6
    wn = 2 * np.pi * 29.5
    shape = share * h0 * wn**2 * _receptance(f, 29.5, 0.11) + (1 - share) * h0
    h22 = shape * modal.charge_amplifier_high_pass(f, fc)
    out = modal.h0_from_plateau(f, h22, 29.5, 0.11, fc)
    assert out['h0_v_per_v'] == pytest.approx(h0, rel=1e-9)
    assert out['mode1_share_of_h0'] == pytest.approx(share, rel=1e-9)
    assert out['band_hz'] == (fc, 0.8 * 29.5)
    with pytest.raises(ValueError, match='H0 band'):
        modal.h0_from_plateau(f, h22, 29.5, 0.11, fc, band=(10, 5))


def test_fits_refuse_too_few_points():
    f = np.array([1.0, 2.0])
    with pytest.raises(ValueError, match='half-power'):
        modal.half_power(f, [1.0, 2.0])
    with pytest.raises(ValueError, match='modal fit'):
        modal.modal_fit(f, [1.0, 2.0], 1.5, 0.1)
