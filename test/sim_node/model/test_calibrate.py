"""Calibration: fit within bounds, record the residual, keep the shipped config consistent."""
import pathlib

import pytest
import yaml

from sim_node.model import calibrate, config

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / 'config'


def _coarse_data():
    data = yaml.safe_load((CONFIG_DIR / 'beam.yaml').read_text())
    data['mesh']['elements_per_m'] = 150.0
    return data


def test_fit_reaches_target_and_writes_record(tmp_path):
    data = _coarse_data()
    fit = [('core.foam.shear_modulus_pa', 1e4, 1e8)]
    fitted, result = calibrate.calibrate(data, fit, {1: 29.5})
    assert abs(result['relative_residuals'][1]) < 1e-6
    value = result['parameters']['core.foam.shear_modulus_pa']['fitted']
    assert 1e4 <= value <= 1e8
    assert data['core']['foam']['shear_modulus_pa'] != value   # input untouched
    out = tmp_path / 'cal.yaml'
    calibrate.write_calibrated(out, fitted, result, 'beam.yaml', 'abc', {}, 'hdr')
    reloaded = config.load(out)
    assert calibrate.frequencies_hz(reloaded, 1)[0] == pytest.approx(29.5, rel=1e-6)
    assert yaml.safe_load(out.read_text())['calibration']['rms_relative_residual'] < 1e-6


def test_bound_limited_fit_reports_residual():
    fit = [('core.foam.shear_modulus_pa', 5e6, 1e8)]   # cannot soften enough
    _, result = calibrate.calibrate(_coarse_data(), fit, {1: 29.5})
    assert result['parameters']['core.foam.shear_modulus_pa']['fitted'] == pytest.approx(5e6)
    assert result['relative_residuals'][1] > 0.01


def test_bad_requests_rejected():
    with pytest.raises(ValueError, match='within bounds'):
        calibrate.calibrate(_coarse_data(), [('core.foam.shear_modulus_pa', 1, 10)], {1: 29.5})
    with pytest.raises(ValueError, match='unknown config key'):
        calibrate.calibrate(_coarse_data(), [('core.nope', 1, 10)], {1: 29.5})


def test_shipped_calibrated_config_reproduces_its_record():
    path = CONFIG_DIR / 'beam_calibrated.yaml'
    record = yaml.safe_load(path.read_text())['calibration']
    cfg = config.load(path)
    for mode, target in record['targets_hz'].items():
        f = calibrate.frequencies_hz(cfg, mode)[mode - 1]
        assert f == pytest.approx(record['model_hz'][mode], rel=1e-9)
        assert f == pytest.approx(target, rel=1e-4)
    assert cfg.damping.kind == 'modal_damping_ratios'
