"""experiments.summary: the documented keys, strict JSON, atomic writes."""
import json

import numpy as np
import pytest

from shearpiezo_ros.experiments import summary

REQUIRED = ('f1_hz', 'zeta1', 'h0_v_per_v', 'peak_reduction_db', 'lf_gain_change_db_15hz',
            'tip_amplitude_off_m', 'tip_amplitude_on_m', 'settling_time_s', 'settling_bound_m',
            'peak_command_v', 'saturated_fraction')


def test_every_key_of_the_issue_is_documented_with_a_unit():
    for key in REQUIRED:
        assert key in summary.KEYS
        assert '[' in summary.KEYS[key]


def test_summary_round_trips_as_strict_json(tmp_path):
    s = summary.make('gains', {'zeta1': 0.11}, {
        'f1_hz': np.float64(29.5), 'gain_margin_db': np.inf,
        'rows': [{'gain': 0.3, 'predicted': {'peak_reduction_db': 3.5}}]}, ['a note'])
    path = tmp_path / 'out.json'
    summary.write(path, s)
    back = json.loads(path.read_text())
    assert back['f1_hz'] == 29.5 and back['gain_margin_db'] == 'inf'
    assert back['rows'][0]['predicted']['peak_reduction_db'] == 3.5
    assert back['settings'] == {'zeta1': 0.11} and back['notes'] == ['a note']
    assert back['experiment'] == 'gains'


@pytest.mark.parametrize('figures', [{'f1': 1.0}, {'rows': [{'bogus_m': 1.0}]},
                                     {'predicted': {'peakreduction': 1.0}}])
def test_an_undocumented_key_is_refused_by_name(figures):
    with pytest.raises(ValueError, match='undocumented summary key'):
        summary.make('gains', {}, figures)


def test_a_failed_write_leaves_the_old_file(tmp_path):
    path = tmp_path / 'out.json'
    path.write_text('old')
    with pytest.raises(TypeError):
        summary.write(path, {'x': object()})
    assert path.read_text() == 'old' and list(tmp_path.iterdir()) == [path]


# -- settings: what an experiment ran with, units in the names as in the figures ---------
def test_experiment_options_become_settings_with_units_in_their_names():
    options = {'model_only': True, 'zeta1': None, 'sample_rate': 2000.0, 'period': 4.0,
               'amplitude': 190.0, 'periods': 3}
    assert summary.settings('identify', options) == {
        'model_only': True, 'zeta1': None, 'sample_rate_hz': 2000.0, 'period_s': 4.0,
        'amplitude_v': 190.0, 'periods': 3}
    assert summary.settings('time-response', {'amplitude': 1.0, 'switch_at': 6.0,
                                              'duration': 12.0, 'gain': 0.3}) == {
        'amplitude_m_per_s2': 1.0, 'switch_at_s': 6.0, 'duration_s': 12.0, 'gain': 0.3}
    assert summary.settings('tune', {'amplitude': 150.0}) == {'amplitude_v': 150.0}


@pytest.mark.parametrize('experiment', ['identify', 'gains', 'time-response', 'tune'])
def test_every_setting_of_every_experiment_is_documented(experiment):
    """Parsed by the real command line: each option's setting is a documented key."""
    from shearpiezo_ros.cli import experiment as cli, main
    args = main.build_parser(['experiment']).parse_args(['experiment', experiment])
    cli._validate(args)
    settings = summary.settings(experiment, cli.options(args))
    assert settings and set(settings) <= set(summary.SETTINGS), sorted(settings)
    made = summary.make(experiment, settings, {})
    assert made['settings'] == settings


def test_an_undocumented_setting_is_refused_by_name():
    with pytest.raises(ValueError, match="undocumented setting 'amplitude'"):
        summary.make('identify', {'amplitude': 190.0}, {})


def test_the_demos_plan_is_documented_settings():
    import dataclasses

    from shearpiezo_ros.experiments import demo
    plan = dataclasses.asdict(demo.Plan())
    assert summary.make('demo', plan, {})['settings'] == plan
