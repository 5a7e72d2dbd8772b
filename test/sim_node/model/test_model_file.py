"""Reduced-model file: round trip, atomic write, rejection of malformed files."""
import dataclasses
import pathlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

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


def _one_line_error(path, call=model_file.load_reduced_model):
    """The ValueError message of loading ``path``, checked to be one line naming it."""
    with pytest.raises(ValueError) as info:
        call(path)
    message = str(info.value)
    assert '\n' not in message and message.startswith(f'{path}: '), message
    return message


def test_missing_file_named(tmp_path):
    with pytest.raises(FileNotFoundError, match='nope.npz: no such reduced-model file'):
        model_file.load_reduced_model(tmp_path / 'nope.npz')


@pytest.mark.parametrize('content, message', [
    (b'', 'the file is empty'),
    (bytes(range(256)), 'not an npz (zip) archive'),
    (b'\x80\x04K\x01.', 'not an npz (zip) archive'),   # a pickle: never unpickled
])
def test_non_npz_rejected(tmp_path, content, message):
    path = tmp_path / 'm.npz'
    path.write_bytes(content)
    assert message in _one_line_error(path)
    assert 'pickle' not in _one_line_error(path)


def test_directory_and_npy_rejected(tmp_path):
    assert 'is a directory' in _one_line_error(tmp_path)
    npy = tmp_path / 'a.npy'
    np.save(npy, np.zeros(3))
    assert 'not an npz (zip) archive' in _one_line_error(npy)


def test_truncated_file_rejected(tmp_path, rm):
    path = tmp_path / 'm.npz'
    model_file.save_reduced_model(path, rm)
    data = path.read_bytes()
    for size in (4, 100, len(data) // 2, len(data) - 1):
        path.write_bytes(data[:size])
        assert 'not a readable reduced-model file' in _one_line_error(path)


class _Marker:
    """Unpickling this creates the file ``path``: proof that a loader unpickled it."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (pathlib.Path.touch, (self.path,))


def test_pickled_field_is_never_unpickled(tmp_path, rm):
    marker = tmp_path / 'unpickled'
    path = _tampered(tmp_path, rm, A=np.array([_Marker(marker)], dtype=object))
    assert "field 'A' (Object arrays cannot be loaded" in _one_line_error(path)
    assert not marker.exists()


@pytest.mark.parametrize('fields, message', [
    ({'A': np.array(['x'] * 36).reshape(6, 6)}, 'A must be a real numeric array'),
    ({'h0_v_per_v': np.array([1.0, 2.0])}, 'h0_v_per_v must be a scalar'),
    ({'h0_v_per_v': np.array(np.inf)}, 'h0_v_per_v is not finite'),
    ({'format_version': np.array([1, 1])}, 'format_version must be a scalar'),
    ({'source_config': np.array(3.0)}, 'source_config must be a text scalar'),
    ({'names_json': np.array('{')}, 'names_json must be JSON'),
    ({'names_json': np.array('{"inputs": [1, 2], "outputs": ["a", "b"], "units": {}}')},
     'needs 2 input and 2 output names'),
    ({'frequencies_hz': np.ones(2)}, 'frequencies_hz has shape (2,), expected (3,)'),
    ({'frequencies_hz': np.array([1.0, 2.0, -3.0])}, 'frequencies_hz must be > 0'),
    ({'damping_ratios': np.array([0.1, 0.02, 1.5])}, 'damping_ratios must be in [0, 1)'),
    ({'damping_ratios': np.array([0.1, 0.02, 0.03])}, 'A is not the modal matrix'),
    ({'D_static': np.ones((2, 2))}, 'D and D_static differ'),
    ({'charge_amplifier_feedback_capacitance_f': np.array(0.0)}, 'C_f and R_f must be > 0'),
])
def test_inconsistent_fields_rejected(tmp_path, rm, fields, message):
    assert message in _one_line_error(_tampered(tmp_path, rm, **fields))


@pytest.fixture(scope='module')
def good_bytes(rm, tmp_path_factory):
    path = tmp_path_factory.mktemp('good') / 'm.npz'
    model_file.save_reduced_model(path, rm)
    return path.read_bytes()


def _load_bytes(tmp_path_factory, content):
    """Load ``content`` as a model file: a model or a one-line ValueError naming the file."""
    path = tmp_path_factory.mktemp('prop') / 'm.npz'
    path.write_bytes(content)
    try:
        return model_file.load_reduced_model(path)
    except ValueError as exc:
        message = str(exc)
        assert '\n' not in message and message.startswith(f'{path}: '), message
        return None


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_damaged_files_never_escape_as_tracebacks(tmp_path_factory, good_bytes, data):
    """Random bytes, truncations and byte flips of a good file: a model or one line."""
    kind = data.draw(st.sampled_from(['random', 'truncate', 'flip']))
    if kind == 'random':
        content = data.draw(st.binary(max_size=2000))
    elif kind == 'truncate':
        content = good_bytes[:data.draw(st.integers(0, len(good_bytes) - 1))]
    else:   # a few bytes replaced anywhere (headers, directory, data)
        content = bytearray(good_bytes)
        for at, byte in data.draw(st.lists(st.tuples(st.integers(0, len(content) - 1),
                                                     st.integers(0, 255)),
                                           min_size=1, max_size=6)):
            content[at] = byte
        content = bytes(content)
    model = _load_bytes(tmp_path_factory, content)
    if kind != 'flip':
        assert model is None


FIELD_VALUES = st.one_of(
    st.none(), st.floats(), st.integers(-10, 10), st.text(max_size=5),
    st.lists(st.floats(), max_size=8).map(np.array),
    st.integers(0, 8).flatmap(lambda n: st.lists(st.floats(-1e3, 1e3), min_size=n * n,
                                                 max_size=n * n)
                              .map(lambda v, n=n: np.array(v).reshape(n, n))))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(changes=st.dictionaries(st.sampled_from(model_file._ARRAYS + model_file._SCALARS
                                               + model_file._TEXTS
                                               + ('names_json', 'format_version')),
                               FIELD_VALUES, min_size=1, max_size=3))
def test_tampered_fields_never_escape_as_tracebacks(tmp_path_factory, rm, changes):
    """Fields deleted (None) or replaced by values of any type and shape: a model or one
    line naming the file."""
    tmp = tmp_path_factory.mktemp('tamper')
    fields = {k: (None if v is None else np.asarray(v)) for k, v in changes.items()}
    path = _tampered(tmp, rm, **fields)
    _load_bytes(tmp_path_factory, path.read_bytes())
