"""What ``shearpiezo experiment ... --model-only`` prints and writes, in this process (no
ROS): settings under names with units, and each figure printed once."""
import argparse
import contextlib
import io
import json
import math
import os

import pytest

from harness.summaries import summary_keys
from shearpiezo_ros.cli import experiment, main
from shearpiezo_ros.experiments import summary


def run(tmp_path, *argv):
    """(exit status, stdout, summary.json) of ``shearpiezo experiment argv --model-only``."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        status = main.main(['experiment', *argv, '--model-only', '--out', str(tmp_path)])
    return status, out.getvalue(), json.loads((tmp_path / 'summary.json').read_text())


def leaves(value, path=()):
    """(path, value) of every number or string in a summary."""
    if isinstance(value, dict):
        for key, v in value.items():
            yield from leaves(v, (*path, key))
    elif isinstance(value, list) and value and isinstance(value[0], dict):
        for i, v in enumerate(value):
            yield from leaves(v, (*path, i))
    else:
        yield path, value


@pytest.mark.parametrize('argv', [['identify'], ['time-response'], ['tune']])
def test_each_figure_and_setting_is_printed_and_written_once(tmp_path, argv):
    """Found by a new user: identify --model-only printed every figure twice (under
    'predicted' and again at the top), time-response its gain and amplitude twice (as a
    setting and as a figure)."""
    status, text, written = run(tmp_path, *argv)
    assert status == 0
    settings = written['settings']
    top = {k: v for k, v in written.items() if k not in ('settings', 'notes', 'experiment')}
    blocks = [v for v in top.values() if isinstance(v, dict)]
    assert not [b for i, b in enumerate(blocks) if b in blocks[:i]]  # no block twice
    assert not [k for k, v in top.items() if k in settings and settings[k] == v]
    predicted = written.get('predicted', {})
    assert not [k for k, v in top.items() if k != 'predicted' and predicted.get(k) == v]
    assert text.count('\nsettings:\n') == 1 and text.count('\npredicted:\n') <= 1
    assert text.count('\nf1_hz:') <= 1


def test_settings_carry_their_units_as_the_figures_do(tmp_path):
    _, text, written = run(tmp_path, 'time-response', '--amplitude', '0.5')
    assert written['settings']['amplitude_m_per_s2'] == 0.5
    assert {'sample_rate_hz', 'switch_at_s', 'duration_s'} <= set(written['settings'])
    assert '  amplitude_m_per_s2: 0.5\n' in text


def _tip_row_at_f1(zeta1):
    """(f1, |H11 / H12| at f1) of the model file, from its FRF with the charge amplifier."""
    from shearpiezo_ros.experiments import model_only
    model = model_only.load(zeta1=zeta1)
    f1 = float(model.frequencies_hz[0])
    plant = model_only.plant_frf(model, [f1, 2 * f1])  # a PlantFrf needs two frequencies
    return f1, abs(plant.h11[0] / plant.h12[0])


def test_time_response_prints_the_voltage_bound_beside_the_reduction_when_it_saturates(
        tmp_path):
    """Issue 16 item 5: at the paper's 1 m/s^2 the 200 V loop saturates; the output says
    what 200 V can buy at all (the cancelling voltage, the best reduction of any bounded
    input), beside the reduction the limited loop gets, and the summary holds it."""
    status, text, written = run(tmp_path, 'time-response', '--amplitude', '1')
    assert status == 0
    f1, ratio = _tip_row_at_f1(0.11)
    bound = written['voltage_bound']
    assert bound['cancelling_voltage_v'] == pytest.approx(ratio, rel=1e-9)
    assert bound['voltage_limit_v'] == 200.0
    assert bound['max_reduction_db'] == pytest.approx(-20 * math.log10(
        1 - 4 / math.pi * 200.0 / ratio), rel=1e-9)
    assert bound['max_reduction_sine_db'] == pytest.approx(-20 * math.log10(
        1 - 200.0 / ratio), rel=1e-9)
    limited = written['saturating']
    assert limited['saturated_fraction'] > 0
    assert limited['amplitude_reduction_db'] <= bound['max_reduction_db']
    assert set(summary_keys(written['voltage_bound'])) <= set(summary.KEYS)
    (line,) = [n for n in written['notes'] if 'cancelling the steady tip motion' in n]
    assert f'note: {line}\n' in text
    assert line.startswith(f'at 1 m/s^2 and {f1:.3g} Hz, cancelling the steady tip motion '
                           f'takes {ratio:.0f} V')
    assert f'more than {bound["max_reduction_db"]:.2f} dB' in line
    assert line.endswith(f'measured {limited["amplitude_reduction_db"]:.2f} dB '
                         '(the model with the 200 V limit)')


def test_time_response_prints_no_bound_when_the_loop_stays_linear(tmp_path):
    status, text, written = run(tmp_path, 'time-response', '--amplitude', '0.1')
    assert status == 0 and written['saturating']['saturated_fraction'] == 0
    assert 'cancelling the steady tip motion' not in text
    assert any(n.startswith('no saturation') for n in written['notes'])
    assert written['voltage_bound']['cancelling_voltage_v'] == pytest.approx(
        0.1 * _tip_row_at_f1(0.11)[1], rel=1e-9)


@pytest.mark.parametrize('made', [0, 1, 2, 3])
def test_a_ctrl_c_while_the_output_directories_are_made_leaves_none_of_them(
        tmp_path, monkeypatch, made):
    """Found under load (a busy loop beside the suite): a Ctrl-C the moment `--out a/b/c`
    existed left `a` behind. Here the interrupt comes after ``made`` of the three."""
    def interrupted_makedirs(path, exist_ok=False):
        for depth in range(1, made + 1):
            os.mkdir(tmp_path.joinpath(*['a', 'b', 'c'][:depth]))
        raise KeyboardInterrupt

    monkeypatch.setattr(experiment.os, 'makedirs', interrupted_makedirs)
    args = argparse.Namespace(out=str(tmp_path / 'a' / 'b' / 'c'), name='identify')
    with pytest.raises(KeyboardInterrupt):
        with experiment.out_dir(args):
            pass
    assert list(tmp_path.iterdir()) == []
