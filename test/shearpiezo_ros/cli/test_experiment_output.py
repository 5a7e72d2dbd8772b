"""What ``shearpiezo experiment ... --model-only`` prints and writes, in this process (no
ROS): settings under names with units, and each figure printed once."""
import contextlib
import io
import json

import pytest

from shearpiezo_ros.cli import main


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
