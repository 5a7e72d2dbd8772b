"""Config parsing: defaults load, bad values are rejected with the field named."""
import copy
import pathlib

import pytest
import yaml
from hypothesis import given, settings, strategies as st

from sim_node.model import config

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / 'config'
PRINTED, CALIBRATED = CONFIG_DIR / 'beam.yaml', CONFIG_DIR / 'beam_calibrated.yaml'


def printed_data():
    return yaml.safe_load(PRINTED.read_text())


def _numeric_paths(data, prefix=''):
    for key, value in data.items():
        path = f'{prefix}{key}'
        if isinstance(value, dict):
            yield from _numeric_paths(value, path + '.')
        elif isinstance(value, float) and not path.startswith('damping'):
            yield path


def _set(data, path, value):
    node = data
    *head, last = path.split('.')
    for part in head:
        node = node[part]
    node[last] = value


def _parse(data):
    return config.from_dict(data, name='beam.yaml')


NUMERIC = sorted(_numeric_paths(printed_data()))


def test_shipped_configs_load_and_differ():
    printed, calibrated = config.load(PRINTED), config.load(CALIBRATED)
    assert printed.foam.shear_modulus_pa != calibrated.foam.shear_modulus_pa
    assert calibrated.damping.kind == 'modal_damping_ratios'
    assert printed.source_sha256 != calibrated.source_sha256


def test_scientific_strings_are_numbers():
    data = printed_data()
    data['facing']['youngs_modulus_pa'] = '197e9'
    assert _parse(data).facing.youngs_modulus_pa == 197e9


@pytest.mark.parametrize('path', NUMERIC)
def test_missing_field_named(path):
    data = printed_data()
    *head, last = path.split('.')
    node = data
    for part in head:
        node = node[part]
    del node[last]
    with pytest.raises(ValueError, match=f'beam.yaml: {path} is missing'):
        _parse(data)


@settings(max_examples=40, deadline=None)
@given(path=st.sampled_from([p for p in NUMERIC if p != 'piezo.d15_m_per_v']),
       value=st.floats(max_value=-1e-9, allow_nan=False,
                                                       allow_infinity=False))
def test_negative_value_names_field(path, value):
    data = printed_data()
    _set(data, path, value)
    with pytest.raises(ValueError, match=path.replace('.', r'\.')):
        _parse(data)


@settings(max_examples=30, deadline=None)
@given(path=st.sampled_from(NUMERIC),
       value=st.one_of(st.text(alphabet='abcxyz ', min_size=1), st.booleans(), st.none(),
                       st.just(float('nan')), st.just([1.0])))
def test_non_numeric_value_names_field(path, value):
    data = printed_data()
    _set(data, path, value)
    with pytest.raises(ValueError, match=path.replace('.', r'\.')):
        _parse(data)


def test_message_format():
    data = printed_data()
    data['facing']['thickness_m'] = -1
    with pytest.raises(ValueError, match=r'^beam.yaml: facing.thickness_m must be > 0, got -1$'):
        _parse(data)


@pytest.mark.parametrize('centre, field', [
    (0.215, 'piezo.actuator_centre_m'),      # sensor leaves the beam
    (0.010, 'piezo.actuator_centre_m'),      # actuator overlaps the spacer
    (0.004, 'piezo.actuator_centre_m'),      # actuator starts before the clamp
])
def test_patch_placement_rejected(centre, field):
    data = printed_data()
    data['piezo']['actuator_centre_m'] = centre
    with pytest.raises(ValueError, match=field.replace('.', r'\.')):
        _parse(data)


def test_overlapping_spacers_rejected():
    data = printed_data()
    data['core']['spacers']['centres_m'] = [0.005, 0.012]
    with pytest.raises(ValueError, match=r'core\.spacers\.centres_m\[1\] overlaps'):
        _parse(data)


@settings(max_examples=30, deadline=None)
@given(zeta=st.floats(allow_nan=False).filter(lambda z: not 0 <= z < 1))
def test_damping_ratio_out_of_range(zeta):
    data = printed_data()
    data['damping'] = {'modal_damping_ratios': [0.1, zeta]}
    with pytest.raises(ValueError, match=r'damping\.modal_damping_ratios\[1\]'):
        _parse(data)


@pytest.mark.parametrize('damping', [
    {}, {'modal_damping_ratios': [0.1], 'structural_loss_factor': 0.02},
    {'structural_loss_factor': 2.5}, {'modal_damping_ratios': []}])
def test_bad_damping_blocks(damping):
    data = printed_data()
    data['damping'] = damping
    with pytest.raises(ValueError, match='damping'):
        _parse(data)


def test_loss_factor_is_twice_zeta():
    data = printed_data()
    data['damping'] = {'structural_loss_factor': 0.04}
    assert _parse(data).damping.ratios(3) == (0.02, 0.02, 0.02)
    data['damping'] = {'modal_damping_ratios': [0.11, 0.03]}
    assert _parse(data).damping.ratios(3) == (0.11, 0.03, 0.03)


def test_invalid_yaml_and_non_mapping():
    with pytest.raises(ValueError, match='not valid YAML'):
        config.loads('a: [1, 2', name='x.yaml')
    with pytest.raises(ValueError, match='must be a mapping'):
        config.loads('- 1\n- 2\n', name='x.yaml')


def test_coupling_above_one_rejected():
    data = copy.deepcopy(printed_data())
    data['piezo']['d15_m_per_v'] = 1e-9
    with pytest.raises(ValueError, match=r'piezo\.d15_m_per_v'):
        _parse(data)
    assert yaml.safe_dump(data)
