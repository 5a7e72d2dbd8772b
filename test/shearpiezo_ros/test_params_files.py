"""The params-file checker: what rcl would silently ignore is found, bad files are one
ValueError line, and no document makes it raise anything else."""
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from shearpiezo_ros import params_files

SCHEMA = {'ppf_controller': {'gain', 'damping', 'use_sim_time'},
          'sim_node': {'disturbance.mode', 'lockstep', 'use_sim_time'}}
EVERY_NODE = {name: SCHEMA.get(name, {'use_sim_time'}) for name in params_files.NODE_NAMES}


def write(tmp_path, document, name='f.yaml'):
    path = tmp_path / name
    path.write_text(document if isinstance(document, str) else yaml.safe_dump(document))
    return str(path)


def section(**params):
    return {'ros__parameters': params}


def test_a_misspelt_parameter_is_found_with_a_suggestion(tmp_path):
    path = write(tmp_path, {'ppf_controller': section(gian=0.5, damping=0.3)})
    assert params_files.problems([path], SCHEMA) == [
        f"params file {path}: 'ppf_controller' has no parameter 'gian' (did you mean 'gain'?)"]


def test_a_misspelt_node_section_is_found_without_knowing_that_node(tmp_path):
    path = write(tmp_path, {'ppf_controler': section(gain=0.5)})
    found = params_files.problems([path], {})
    assert found == [f"params file {path}: section 'ppf_controler' names no node of the rig "
                     "(did you mean 'ppf_controller'?)"]


def test_sections_of_other_rig_nodes_are_not_checked_by_one_node(tmp_path):
    path = write(tmp_path, {'tip_laser': section(anything=1), 'sim_node': section(lockstep=True)})
    assert params_files.problems([path], {'sim_node': SCHEMA['sim_node']}) == []


def test_nested_groups_and_namespaces_are_flattened_as_rcl_does(tmp_path):
    path = write(tmp_path, {'/rig/sim_node': section(disturbance={'mode': 'sine', 'mdoe': 1})})
    assert params_files.sections(path) == [
        ('/rig/sim_node', {'disturbance.mode': 'sine', 'disturbance.mdoe': 1})]
    assert params_files.problems([path], SCHEMA) == [
        f"params file {path}: '/rig/sim_node' has no parameter 'disturbance.mdoe' "
        "(did you mean 'disturbance.mode'?)"]


def test_wildcard_entries_are_checked_only_against_every_node(tmp_path):
    path = write(tmp_path, {'/**': section(use_sim_time=True, lockstep=True, sampel=1)})
    assert params_files.problems([path], SCHEMA) == []  # not every node at hand
    assert params_files.problems([path], EVERY_NODE) == [
        f"params file {path}: '/**' has no parameter 'sampel'"]


def test_the_shipped_config_has_no_problem_for_the_section_check():
    from shearpiezo_ros import paths
    assert params_files.problems([str(paths.config_path('sim_rig.yaml'))], {}) == []


@pytest.mark.parametrize('text, words', [
    ('ppf_controller: [1\n', 'not YAML'),
    ('- 1\n- 2\n', 'expected node sections'),
    ('ppf_controller:\n  gain: 0.5\n', "'ppf_controller/gain' is not a node section"),
    ('ppf_controller:\n  ros__parameters: 3\n', 'must be a mapping'),
])
def test_a_malformed_file_is_one_line_naming_the_file(tmp_path, text, words):
    path = write(tmp_path, text)
    with pytest.raises(ValueError) as error:
        params_files.sections(path)
    assert words in str(error.value) and path in str(error.value)
    assert '\n' not in str(error.value)


def test_names_from_the_file_are_shown_on_one_line(tmp_path):
    path = write(tmp_path, {'ppf\ncontroller': section(gain=1)})
    assert params_files.problems([path], {}) == [
        f"params file {path}: section 'ppf\\ncontroller' names no node of the rig "
        "(did you mean 'ppf_controller'?)"]
    path = write(tmp_path, {'sim_node': {'a\nb': 1}})
    with pytest.raises(ValueError, match=r"'sim_node/a\\nb' is not a node section"):
        params_files.sections(path)


def test_a_missing_file_is_one_line(tmp_path):
    with pytest.raises(ValueError, match='params file .*nope.yaml'):
        params_files.sections(str(tmp_path / 'nope.yaml'))


def test_params_file_paths_are_taken_from_the_ros_args_only():
    argv = ['x', '--params-file', 'no.yaml', '--ros-args', '-p', 'a:=1', '--params-file',
            'a.yaml', '--params-file', 'b.yaml', '--', '--params-file', 'c.yaml']
    assert params_files.paths_in(argv) == ['a.yaml', 'b.yaml']


def test_dump_round_trips_through_sections(tmp_path):
    path = write(tmp_path, params_files.dump({'sim_node': {'duration_s': 2.0}, 'tip_laser': {}}))
    assert params_files.sections(path) == [('sim_node', {'duration_s': 2.0})]


scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8))
keys = st.one_of(st.sampled_from(['ros__parameters', 'ppf_controller', 'gain', '/**',
                                  'sim_node', 'disturbance']),
                 st.text(max_size=8), st.integers())
documents = st.recursive(scalars, lambda children: st.one_of(
    st.lists(children, max_size=3), st.dictionaries(keys, children, max_size=4)), max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(documents)
def test_no_document_raises_anything_but_a_one_line_value_error(tmp_path_factory, document):
    path = tmp_path_factory.mktemp('p') / 'f.yaml'
    path.write_text(yaml.safe_dump(document))
    try:
        found = params_files.problems([str(path)], EVERY_NODE)
    except ValueError as error:
        assert '\n' not in str(error)
    else:
        assert all(isinstance(line, str) and '\n' not in line for line in found)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=64))
def test_no_bytes_raise_anything_but_a_value_error(tmp_path_factory, data):
    path = tmp_path_factory.mktemp('p') / 'f.yaml'
    path.write_bytes(data)
    try:
        params_files.problems([str(path)], SCHEMA)
    except ValueError as error:
        assert '\n' not in str(error)


@pytest.mark.parametrize('text, words', [
    ('ppf_controller:\n  ros__parameters:\n    gain: 0.3\n    damping: 0.3\n    gain: 0.5\n',
     ("'ppf_controller'", "'gain'", 'lines 3 and 5')),
    ('ppf_controller:\n  ros__parameters:\n    gain: 0.3\n'
     'ppf_controller:\n  ros__parameters:\n    damping: 0.5\n',
     ("'ppf_controller'", 'lines 1 and 4')),
    ('sim_node:\n  ros__parameters:\n    disturbance:\n      mode: sine\n      mode: off\n',
     ("'sim_node'", "'disturbance.mode'", 'lines 4 and 5')),
    ('sim_node:\n  ros__parameters:\n    disturbance.mode: sine\n    disturbance:\n'
     '      mode: off\n', ("'sim_node'", "'disturbance.mode'", 'twice')),
    ('ppf_controller:\n  ros__parameters:\n    gain: 0.3\n'
     '/ppf_controller:\n  ros__parameters:\n    damping: 0.5\n',
     ("'/ppf_controller'", "'ppf_controller'", 'twice')),
])
def test_a_key_given_twice_is_refused_naming_file_node_and_key(tmp_path, text, words):
    """rcl and a plain YAML loader take the last of two equal keys: the first is lost."""
    path = write(tmp_path, text)
    with pytest.raises(ValueError) as error:
        params_files.sections(path)
    message = str(error.value)
    assert message.startswith(f'params file {path}:') and '\n' not in message, message
    for word in words:
        assert word in message, message


def test_equal_names_in_different_sections_are_no_duplicates(tmp_path):
    path = write(tmp_path, 'ppf_controller:\n  ros__parameters:\n    seed: 1\n'
                           'tip_laser:\n  ros__parameters:\n    seed: 1\n'
                           'sim_node:\n  ros__parameters:\n    seed: 2\n'
                           '    disturbance:\n      seed: 3\n')
    assert [name for name, _ in params_files.sections(path)] == [
        'ppf_controller', 'tip_laser', 'sim_node']


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(['gain', 'damping', 'h0', 'enabled']), min_size=1, max_size=6))
def test_a_section_is_refused_exactly_when_a_name_repeats(tmp_path_factory, names):
    path = tmp_path_factory.mktemp('p') / 'f.yaml'
    path.write_text('ppf_controller:\n  ros__parameters:\n'
                    + ''.join(f'    {name}: {i}\n' for i, name in enumerate(names)))
    repeated = len(set(names)) < len(names)
    try:
        found = params_files.sections(str(path))
    except ValueError as error:
        assert repeated and 'twice' in str(error), str(error)
    else:
        assert not repeated and found == [('ppf_controller', {n: names.index(n) for n in names})]


@pytest.mark.parametrize('text, disagreeing', [
    ('ppf_controller:\n  ros__parameters:\n    sample_rate_hz: 1000\n', 'ppf_controller 1000 Hz'),
    ('/**:\n  ros__parameters:\n    sample_rate_hz: 1000.0\n'
     'sim_node:\n  ros__parameters:\n    sample_rate_hz: 2000.0\n', 'actuator_driver 1000 Hz'),
    ('sim_node:\n  ros__parameters:\n    sample_rate_hz: 10000.0\n', 'tip_laser 2000 Hz'),
])
def test_rates_that_disagree_with_the_scan_clock_are_refused_naming_both(tmp_path, text,
                                                                         disagreeing):
    path = write(tmp_path, text)
    with pytest.raises(ValueError) as error:
        params_files.check_sample_rates([path])
    message = str(error.value)
    assert message.startswith(f'params file {path}: sample_rate_hz disagrees')
    assert disagreeing in message and 'scan clock (sim_node) runs at' in message, message


@pytest.mark.parametrize('text', [
    '/**:\n  ros__parameters:\n    sample_rate_hz: 1000\n',
    'sim_node:\n  ros__parameters:\n    sample_rate_hz: 500.0\n'
    '/**:\n  ros__parameters:\n    sample_rate_hz: 500.0\n',
])
def test_one_rate_for_every_node_is_accepted(tmp_path, text):
    params_files.check_sample_rates([write(tmp_path, text)])


def test_a_later_file_and_a_nodes_own_section_win_as_in_rcl(tmp_path):
    first = write(tmp_path, '/**:\n  ros__parameters:\n    sample_rate_hz: 1000.0\n'
                            'tip_laser:\n  ros__parameters:\n    sample_rate_hz: 500.0\n', 'a.yaml')
    second = write(tmp_path, 'tip_laser:\n  ros__parameters:\n    sample_rate_hz: 250.0\n',
                   'b.yaml')
    assert params_files.sample_rates([first, second]) == {
        'actuator_driver': 1000.0, 'ppf_controller': 1000.0, 'sensor_acquisition': 1000.0,
        'tip_laser': 250.0, 'sim_node': 1000.0}


def test_the_shipped_config_gives_every_node_one_rate():
    from shearpiezo_ros import paths
    params_files.check_sample_rates([str(paths.config_path('sim_rig.yaml'))])
