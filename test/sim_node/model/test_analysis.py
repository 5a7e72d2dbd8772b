"""Plant, FRF, H0 and reduction."""
import pathlib

import numpy as np
import pytest

from sim_node.model import analysis, config, fe, reduce

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / 'config'


@pytest.fixture(scope='module')
def cfg():
    return config.load(CONFIG_DIR / 'beam_calibrated.yaml')


@pytest.fixture(scope='module')
def full(cfg):
    return reduce.plant(cfg)


def test_reciprocity(cfg):
    """Charge at the sensor per actuator volt equals charge at the actuator per sensor volt;
    sensor charge per tip force equals tip displacement per sensor volt."""
    model = fe.build(cfg)
    th_a, th_s = model.patches['actuator'].theta, model.patches['sensor'].theta
    tip = np.eye(model.n_dofs)[model.tip_index]
    for w in (0.0, 2 * np.pi * 77.0, 2 * np.pi * 480.0):
        dyn = model.K - w**2 * model.M
        assert th_s @ np.linalg.solve(dyn, th_a) == pytest.approx(
            th_a @ np.linalg.solve(dyn, th_s), rel=1e-9)
        assert th_s @ np.linalg.solve(dyn, tip) == pytest.approx(
            tip @ np.linalg.solve(dyn, th_s), rel=1e-9)


def test_reduced_matches_full_to_1khz(cfg, full):
    rm = reduce.reduce(cfg, full=full)
    err = reduce.reduction_error(cfg, rm, 1000.0, full=full)
    assert err['H12']['max_rel_to_peak'] < 0.01
    assert err['H22']['max_rel_to_peak'] < 0.01


def test_fewer_modes_worse(cfg, full):
    errs = [reduce.reduction_error(cfg, reduce.reduce(cfg, n, full=full), full=full)['H22']
            ['max_rel_to_peak'] for n in (2, 3, 5)]
    assert errs[0] > errs[1] > errs[2]


def test_static_residual_keeps_static_gain(cfg, full):
    for n in (1, 3, 5):
        rm = reduce.reduce(cfg, n, full=full)
        assert np.allclose(rm.frequency_response([1e-9])[0].real, full.static, rtol=1e-9)
        assert np.array_equal(rm.D, rm.D_static)


def test_h0_is_low_frequency_h22_with_passband_gain(cfg, full):
    """With R_f -> infinity the charge amplifier is -1/C_f at all frequencies; then H22 at
    low frequency equals H0."""
    ideal = config.replace(cfg.charge_amplifier, feedback_resistance_ohm=1e15)
    h22 = analysis.frf(full, [1e-3], ideal)[0, 1, 1]
    assert h22.real == pytest.approx(analysis.h0_v_per_v(full, cfg.charge_amplifier), rel=1e-6)
    assert abs(analysis.frf(full, [1e-3], cfg.charge_amplifier)[0, 1, 1]) < abs(h22)


def test_mode_contributions_sum_to_static(full):
    total = sum(full.mode_static(i) for i in range(len(full.omega_rad_s)))
    assert np.allclose(total, full.static, rtol=1e-6)
    assert 0 < analysis.mode1_share_of_h0(full) < 1


def test_shear_strain_normalisation(cfg):
    out = analysis.shear_strain(config.replace(cfg, mesh={'elements_per_m': 150.0}), 3, 3)
    assert np.allclose(np.abs(out['normalised_per_mode']).max(axis=1), 1.0)
    assert np.abs(out['normalised_to_reference'][2]).max() == pytest.approx(1.0)
    for i, x in enumerate(out['x_max_m']):
        assert np.abs(out['normalised_per_mode'][i][out['x_m'] == x]).max() == pytest.approx(1)
