"""Reduced-model file: round trip, atomic write, rejection of malformed files."""
import dataclasses
import pathlib

import numpy as np
import pytest

from sim_node.model import config, model_file, reduce

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / 'config'


@pytest.fixture(scope='module')
def rm():
    cfg = config.load(CONFIG_DIR / 'beam_calibrated.yaml')
    return reduce.reduce(config.replace(cfg, mesh={'elements_per_m': 150.0}), 3)


def _equal(a, b):
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            assert np.array_equal(va, vb) and vb.dtype == np.float64, f.name
        else:
            assert va == vb, f.name


def test_round_trip(tmp_path, rm):
    path = tmp_path / 'm.npz'
    model_file.save_reduced_model(path, rm)
    _equal(rm, model_file.load_reduced_model(path))
    assert list(tmp_path.iterdir()) == [path]


def test_failed_write_keeps_old_file(tmp_path, rm, monkeypatch):
    path = tmp_path / 'm.npz'
    model_file.save_reduced_model(path, rm)
    before = path.read_bytes()

    def broken(fh, **kw):
        fh.write(b'partial')
        raise OSError('disk full')
    monkeypatch.setattr(model_file.np, 'savez', broken)
    with pytest.raises(OSError):
        model_file.save_reduced_model(path, dataclasses.replace(rm, h0_v_per_v=1.0))
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]


def _tampered(tmp_path, rm, **fields):
    path = tmp_path / 'bad.npz'
    model_file.save_reduced_model(path, rm)
    data = dict(np.load(path))
    data.update(fields)
    for key in [k for k, v in fields.items() if v is None]:
        del data[key]
    np.savez(path, **data)
    return path


@pytest.mark.parametrize('fields, message', [
    ({'B': None}, 'missing field'),
    ({'D': np.zeros((3, 2))}, 'D has shape'),
    ({'A': np.zeros((3, 3))}, 'even size'),
    ({'source_sha256': np.array('0' * 64)}, 'source_sha256'),
    ({'C': np.full((2, 6), np.nan)}, 'non-finite'),
    ({'format_version': np.array(99)}, 'format_version'),
])
def test_malformed_rejected(tmp_path, rm, fields, message):
    with pytest.raises(ValueError, match=message):
        model_file.load_reduced_model(_tampered(tmp_path, rm, **fields))


def test_garbage_rejected(tmp_path):
    path = tmp_path / 'junk.npz'
    path.write_bytes(b'not a zip')
    with pytest.raises(ValueError, match='junk.npz: not a readable'):
        model_file.load_reduced_model(path)


def test_shipped_model_is_reduced_from_calibrated_config():
    rm = model_file.load_reduced_model(CONFIG_DIR / 'beam_model.npz')
    cal = config.load(CONFIG_DIR / 'beam_calibrated.yaml')
    assert rm.source_sha256 == cal.source_sha256
    assert rm.input_names == ('base_acceleration', 'actuator_voltage')
    assert rm.output_names == ('tip_displacement', 'sensor_charge')
    assert rm.damping_ratios[0] == cal.damping.ratios(1)[0]
