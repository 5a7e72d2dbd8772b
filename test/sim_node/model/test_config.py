"""Config parsing: defaults load, bad values are rejected with the field named."""
import copy
import pathlib

import pytest
import yaml
from hypothesis import example, given, settings, strategies as st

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


def _one_line_error(data, name='beam.yaml'):
    """The ValueError of parsing ``data``, checked to be one line starting with the name."""
    with pytest.raises(ValueError) as info:
        config.from_dict(data, name=name)
    message = str(info.value)
    assert '\n' not in message and message.startswith(f'{name}: '), message
    return message


@pytest.mark.parametrize('path, key, message', [
    ('beam', 'widht_m', 'beam.widht_m is not a known key (did you mean width_m?)'),
    ('', 'dampign', 'dampign is not a known key (did you mean damping?)'),
    ('stack.glue', 'colour', 'stack.glue.colour is not a known key (known: thickness_m, '),
    ('core', 3, 'core.3 is not a known key'),
])
def test_unknown_key_rejected(path, key, message):
    data = printed_data()
    node = data
    for part in filter(None, path.split('.')):
        node = node[part]
    node[key] = 1.0
    assert message in _one_line_error(data)


def test_shipped_configs_have_no_unknown_keys():
    # beam_calibrated.yaml carries its calibration record; it is allowed and not read.
    assert 'calibration' in yaml.safe_load(CALIBRATED.read_text())
    for path in (PRINTED, CALIBRATED):
        config.load(path)


@pytest.mark.parametrize('value, message', [
    (10 ** 400, 'must be a number, got 1000000'),
    ({'a': 1}, "must be a number, got {'a': 1}"),
    ('x' * 500, 'must be a number, got ' + repr('x' * 500)[:57] + '...'),
])
def test_odd_values_named_in_one_line(value, message):
    data = printed_data()
    data['beam']['length_m'] = value
    assert f'beam.length_m {message}' in _one_line_error(data)


def test_huge_mesh_rejected_before_assembly():
    data = printed_data()
    data['mesh']['elements_per_m'] = 1e300
    assert 'mesh gives 2.19e+299 elements, more than the 2000' in _one_line_error(data)
    data['mesh']['elements_per_m'] = 400.0
    data['mesh']['min_elements_per_segment'] = 10 ** 6
    assert 'mesh gives 6e+06 elements' in _one_line_error(data)


def test_file_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match='nope.yaml: no such config file'):
        config.load(tmp_path / 'nope.yaml')
    with pytest.raises(ValueError, match='is a directory, not a config file'):
        config.load(tmp_path)
    binary = tmp_path / 'b.yaml'
    binary.write_bytes(b'beam: \xff\n')
    with pytest.raises(ValueError, match=r'b.yaml: not a UTF-8 text file \(byte 6\)'):
        config.load(binary)


@pytest.mark.parametrize('text, message', [
    ('a: [1, 2', 'x.yaml: not valid YAML at line 1, column 9: expected'),
    ('a: b: c', 'x.yaml: not valid YAML at line 1, column 5: mapping values are not allowed'),
    ('a: "\x07"', 'x.yaml: not valid YAML'),
    ('a: *missing', 'x.yaml: not valid YAML at line 1, column 4: found undefined alias'),
])
def test_yaml_errors_are_one_line(text, message):
    with pytest.raises(ValueError) as info:
        config.loads(text, name='x.yaml')
    assert '\n' not in str(info.value) and str(info.value).startswith(message), info.value


YAML_KEYS = st.one_of(st.text(max_size=6), st.integers(), st.booleans())
YAML_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8),
              st.sampled_from([10 ** 400, -10 ** 400])),   # beyond the float range
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(YAML_KEYS, inner, max_size=3)),
    max_leaves=6)


def _paths(data, prefix=()):
    for key, value in data.items():
        yield prefix + (key,)
        if isinstance(value, dict):
            yield from _paths(value, prefix + (key,))


ALL_PATHS = sorted(_paths(printed_data()))


@settings(max_examples=150, deadline=None)
@given(changes=st.lists(st.tuples(st.sampled_from(ALL_PATHS),
                                  st.one_of(st.just('delete'), YAML_VALUES)),
                        min_size=1, max_size=4),
       extra=st.one_of(st.none(), st.tuples(st.sampled_from([()] + ALL_PATHS),
                                            YAML_KEYS, YAML_VALUES)))
@example(changes=[], extra=(('beam',), 'x\ny', 1))  # found by the suite: a two-line error
def test_mutated_config_is_parsed_or_one_line_error(changes, extra):
    """Any field deleted or replaced by any YAML value, any key added anywhere: the loader
    returns a config or raises one ValueError line that names the file."""
    data = printed_data()
    for path, value in changes:
        node = data
        for part in path[:-1]:
            node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, dict):
            continue
        if value == 'delete':
            node.pop(path[-1], None)
        else:
            node[path[-1]] = value
    if extra:
        node = data
        for part in extra[0]:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node[extra[1]] = extra[2]
    text = yaml.safe_dump(data)
    try:
        config.loads(text, name='beam.yaml')
    except ValueError as exc:
        assert '\n' not in str(exc) and str(exc).startswith('beam.yaml: '), exc


@settings(max_examples=150, deadline=None)
@given(text=st.one_of(st.text(max_size=200),
                      st.integers(0, 2000).map(lambda n: PRINTED.read_text()[:n])))
def test_any_text_is_parsed_or_one_line_error(text):
    """Random text and every truncation of the shipped YAML: a config or one line."""
    try:
        config.loads(text, name='beam.yaml')
    except ValueError as exc:
        assert '\n' not in str(exc) and str(exc).startswith('beam.yaml: '), exc
