"""``shearpiezo experiment ...`` as a user runs it: the installed executable, the composed
lockstep graph on loopback, short options. Each command runs once per module; the tests
read what it wrote (summary.json with the documented keys, PNG plots) and check the
graph's figures against the model-only fast path, and against the same command run with
``--loop``: the loop computes the lockstep graph's samples, so its figures are the graph's to
the last bit (checked end to end, through the drivers, the bags and the analyses).
"""
import json
import os
import signal
import subprocess
import sys

import pytest

from harness.summaries import summary_keys
from shearpiezo_ros import topics
from shearpiezo_ros.bag.reader import open_bag
from shearpiezo_ros.experiments import summary, time_response
from shearpiezo_ros.experiments.graph import BAG_TOPICS

SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')
SHORT = {
    'identify': ['--period', '1'],
    'identify-low': ['--period', '2', '--zeta1', '0.01'],
    'gains': ['--period', '1', '--zeta1', '0.11', '--gains', '0.1,0.3'],
    'time-response': ['--switch-at', '2', '--duration', '4'],
    'tune': ['--period', '1'],
}
PNGS = {'identify': {'identify_frf.png'}, 'identify-low': {'identify_frf.png'},
        'gains': {'gains_table_zeta0.11.png', 'gains_zeta0.11.png', 'nyquist_zeta0.11.png'},
        'time-response': {'time_response.png'}, 'tune': {'tune.png', 'tune_nyquist.png'}}
BAGS = {'identify': {'bag_identify'}, 'identify-low': {'bag_identify'},
        'gains': {'bag_zeta0.11_g0', 'bag_zeta0.11_g0.1', 'bag_zeta0.11_g0.3'},
        'time-response': {'bag_switch', 'bag_settle_off', 'bag_settle_on'},
        'tune': {'bag_identify', 'bag_open_loop', 'bag_tuned', 'bag_paper'}}


ON_LOOP = ('time-response', 'identify', 'tune')  # tune also sets its settings by the services


def shearpiezo(*args, cwd=None, timeout=900):
    return subprocess.run([SHEARPIEZO, *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout)


@pytest.fixture(scope='module')
def results(tmp_path_factory):
    """{case: (completed process, output dir, summary from --json)}, run lazily."""
    cache = {}

    def get(case, *extra):
        if (case, extra) not in cache:
            out = tmp_path_factory.mktemp(case)
            command = case.replace('-low', '')
            proc = shearpiezo('experiment', command, *SHORT[case], '--out', str(out),
                              '--json', *extra)
            assert proc.returncode == 0, proc.stderr[-3000:]
            cache[case, extra] = (proc, out, json.loads(proc.stdout))
        return cache[case, extra]
    return get


@pytest.mark.parametrize('case', list(SHORT))
def test_command_writes_its_summary_with_documented_keys_and_its_plots(results, case):
    proc, out, printed = results(case)
    written = json.loads((out / 'summary.json').read_text())
    assert written == printed
    assert written['experiment'] == case.replace('-low', '')
    figures = {k: v for k, v in written.items() if k not in ('experiment', 'settings',
                                                               'notes')}
    assert set(summary_keys(figures)) <= set(summary.KEYS)
    assert PNGS[case] <= {p.name for p in out.iterdir()}
    assert all((out / p).stat().st_size > 1000 for p in PNGS[case])
    assert '100%' in proc.stderr  # the progress bar ran to its end
    assert written['wall_s'] > 0


@pytest.mark.parametrize('case', list(SHORT))
def test_progress_under_a_pipe_is_a_few_whole_lines_without_carriage_returns(results, case):
    proc, _, _ = results(case)
    assert '\r' not in proc.stderr
    bars = [line for line in proc.stderr.splitlines() if line.startswith(case.replace(
        '-low', '') + ' [')]
    assert 1 <= len(bars) <= 5 and bars[-1].endswith('100%')


@pytest.mark.parametrize('case', list(SHORT))
def test_each_graph_run_leaves_its_bag_in_the_output_directory(results, case):
    _, out, printed = results(case)
    names = {p.name for p in out.iterdir()}
    assert {n for n in names if n.startswith('bag_')} == BAGS[case]
    assert not [n for n in names if n.startswith('.')]  # no staging or scratch left
    rate = printed['settings']['sample_rate_hz']
    for name in BAGS[case]:
        bag = open_bag(out / name)
        assert bag.damage is None
        assert set(bag.topics) == {t.name for t in BAG_TOPICS}
        assert bag.topics[topics.PARAMETER_LOG.name].count > 0  # what each node ran with
        # Every sample of the run, the last one too (lockstep: one message per sample).
        tip = bag.scalars(topics.TIP_LASER.name)
        k = tip.stamp_ns / (1e9 / rate)
        assert sorted(k.round()) == list(range(bag.topics[topics.SENSOR_VOLTAGE.name].count))


def test_the_time_response_figures_are_read_from_its_bags(results):
    _, out, printed = results('time-response')
    switch, duration = printed['settings']['switch_at_s'], printed['settings']['duration_s']
    rate = printed['settings']['sample_rate_hz']
    tip = open_bag(out / 'bag_switch').scalars(topics.TIP_LASER.name)
    t = (tip.stamp_ns / (1e9 / rate)).round() / rate
    assert time_response.steady_amplitude(t, tip.value, switch - 1, switch) == pytest.approx(
        printed['measured']['tip_amplitude_off_m'], rel=1e-9)
    assert time_response.steady_amplitude(t, tip.value, duration - 1, duration) == \
        pytest.approx(printed['measured']['tip_amplitude_on_m'], rel=1e-9)
    command = open_bag(out / 'bag_switch').scalars(topics.ACTUATOR_COMMAND.name)
    assert time_response.peak_abs(command.value) <= printed['measured']['peak_command_v']


def test_identify_on_the_graph_agrees_with_the_model_only_path(results):
    """Item 7: f1 within 1 %, zeta within 10 %, at both damping levels."""
    for case, zeta in (('identify', 0.11), ('identify-low', 0.01)):
        _, _, measured = results(case)
        model = shearpiezo('experiment', 'identify', '--model-only', '--json', '--out',
                           str(results(case)[1] / 'model'), *SHORT[case][2:])
        predicted = json.loads(model.stdout)['predicted']
        assert measured['f1_hz'] == pytest.approx(predicted['f1_hz'], rel=0.01)
        assert measured['zeta1'] == pytest.approx(predicted['zeta1'], rel=0.10)
        assert measured['zeta1'] == pytest.approx(zeta, rel=0.10)
        assert 'sweep stops at 800 Hz' in ' '.join(measured['notes'])


def test_gains_peak_reduction_on_the_graph_agrees_with_the_prediction(results):
    """Item 7: peak reduction within 0.5 dB where the actuator does not saturate (at two
    settings, g = 0.1 and 0.3); the 15 Hz rise within 0.5 dB too."""
    _, _, out = results('gains')
    assert [row['gain'] for row in out['rows']] == [0.1, 0.3]
    for row in out['rows']:
        assert row['measured']['peak_command_v'] < 200.0
        assert row['measured']['peak_reduction_db'] == pytest.approx(
            row['predicted']['peak_reduction_db'], abs=0.5)
        assert row['measured']['lf_gain_change_db_15hz'] == pytest.approx(
            row['predicted']['lf_gain_change_db_15hz'], abs=0.5)


def test_time_response_on_the_graph_matches_the_saturating_model(results):
    """At 1 m/s^2 the PPF asks for more than 200 V: the graph must saturate as the model
    with the limit does, and say so."""
    _, _, out = results('time-response')
    measured, model = out['measured'], out['saturating']
    assert measured['saturated_fraction'] > 0
    assert out['predicted']['peak_command_v'] > 200.0
    assert out['linear_limit_m_per_s2'] < 1.0
    for key in ('tip_amplitude_off_m', 'tip_amplitude_on_m'):
        assert measured[key] == pytest.approx(model[key], rel=0.02)
    assert measured['tip_amplitude_on_m'] < measured['tip_amplitude_off_m']
    assert any('saturates' in note for note in out['notes'])
    # Issue 16 item 5: what 200 V can buy at all, beside the graph's reduction.
    assert measured['amplitude_reduction_db'] <= out['voltage_bound']['max_reduction_db']
    (line,) = [n for n in out['notes'] if 'cancelling the steady tip motion' in n]
    assert line.endswith(f'measured {measured["amplitude_reduction_db"]:.2f} dB (on the simulated rig)')


def test_tune_applies_its_setting_to_the_live_controller_and_measures_it(results):
    _, _, out = results('tune')
    for key in ('tuned', 'paper'):
        applied = out[key]['applied']
        assert applied['enabled'] is True
        assert applied['gain'] == pytest.approx(out[key]['gain'])
        assert applied['damping'] == pytest.approx(out[key]['filter_damping'])
        assert applied['frequency_hz'] == pytest.approx(out[key]['filter_frequency_hz'])
        assert out[key]['measured']['peak_reduction_db'] > 0
    # The tuner's own constraint: no more 15 Hz rise than the paper's setting predicts.
    assert out['tuned']['predicted']['lf_gain_change_db_15hz'] <= \
        out['paper']['predicted']['lf_gain_change_db_15hz'] + 1e-6


def without_run_facts(result):
    """The figures and notes: neither the wall time nor the setting that says where."""
    return {**{k: v for k, v in result.items() if k != 'wall_s'},
            'settings': {k: v for k, v in result['settings'].items() if k != 'loop'}}


def bag_names(out):
    return sorted(p.name for p in out.iterdir() if p.name.startswith('bag_'))


@pytest.mark.parametrize('case', ON_LOOP)
def test_an_experiment_on_the_loop_gives_the_graphs_figures(results, case):
    _, graph_out, on_graph = results(case)
    _, loop_out, on_loop = results(case, '--loop')
    assert on_loop['settings']['loop'] is True and on_graph['settings']['loop'] is False
    assert without_run_facts(on_loop) == without_run_facts(on_graph)
    assert bag_names(loop_out) == bag_names(graph_out) and bag_names(loop_out)


def test_an_experiment_on_the_loop_in_real_time_takes_its_time_and_says_its_misses(results):
    """Paced to the sample rate, the same samples (so the same figures) unless a stall
    outlasted the DAQ's hold, which the note says; the misses are in figures and notes."""
    _, _, as_fast = results('time-response', '--loop')
    _, out, paced = results('time-response', '--loop', '--real-time')
    samples = 3 * 4 * 2000  # three runs of --duration 4 s at 2 kHz
    assert paced['settings']['real_time'] is True and paced['settings']['loop'] is True
    counts = paced['real_time']
    assert counts['samples'] == samples and 0 <= counts['deadline_misses'] <= samples
    assert counts['miss_fraction'] == counts['deadline_misses'] / samples
    assert paced['wall_s'] >= 3 * 4.0  # each run took its simulated time
    *notes, real_time_note = paced['notes']
    assert f'{counts["deadline_misses"]} of {samples} deadlines missed' in real_time_note
    assert real_time_note.startswith('NOT REAL TIME' if counts['miss_fraction'] > 0.01
                                     else 'real time at 2000 Hz')
    if counts['watchdog_trips']:
        assert "the DAQ's watchdog cut the output" in real_time_note
    else:
        unpaced = {k: v for k, v in paced.items() if k != 'real_time'}
        unpaced['notes'] = notes
        unpaced['settings'] = {k: v for k, v in paced['settings'].items() if k != 'real_time'}
        assert without_run_facts(unpaced) == without_run_facts(
            {**as_fast, 'settings': {k: v for k, v in as_fast['settings'].items()
                                     if k != 'real_time'}})
    assert bag_names(out) == sorted(f'bag_{n}' for n in ('settle_off', 'settle_on', 'switch'))


@pytest.mark.parametrize('args, field', [
    (['time-response', '--real-time'], '--real-time'),
    (['time-response', '--gain', '1.5'], '--gain'),
    (['gains', '--gains', '0.1,1.2'], '--gains'),
    (['identify', '--zeta1', '-1'], '--zeta1'),
    (['identify', '--amplitude', '250'], '--amplitude'),
    (['identify', '--sample-rate', 'fast'], '--sample-rate'),
    (['tune', '--periods', '2'], '--periods'),
])
def test_bad_input_is_one_line_naming_the_option_and_nothing_is_written(tmp_path, args,
                                                                      field):
    out = tmp_path / 'out'
    proc = shearpiezo('experiment', *args, '--out', str(out), timeout=60)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], proc.stderr
    assert not out.exists()


def test_unwritable_out_is_one_line_and_nothing_runs(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    proc = shearpiezo('experiment', 'identify', '--model-only', '--out',
                      str(blocker / 'sub'), timeout=60)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and '--out' in lines[0], proc.stderr
    assert blocker.read_text() == 'x'


def test_ctrl_c_stops_the_whole_experiment_with_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / 'out'
    proc = subprocess.Popen([SHEARPIEZO, 'experiment', 'gains', '--zeta1', '0.11',
                             '--period', '2', '--out', str(out)], stderr=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    seen = ''
    while '%' not in seen:  # the first run is spinning
        seen += proc.stderr.read(1)
        assert seen or proc.poll() is None
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=60)
    assert proc.returncode == 130
    lines = [line for line in (seen + rest).replace('\r', '\n').splitlines()
             if line.strip() and '%' not in line and '[INFO]' not in line]
    assert lines == ['shearpiezo experiment gains: interrupted, nothing written']
    assert not out.exists()
