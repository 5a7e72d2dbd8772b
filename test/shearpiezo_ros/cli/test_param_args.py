"""The ``shearpiezo param`` command line: what parses, and one line for what does not.

The verbs' behaviour against a live graph is in test/system/test_param_cli.py; here only
the argument parser runs (in this process), over any argument list.
"""
import contextlib
import io
import math

import pytest
from hypothesis import given, settings, strategies as st

from shearpiezo_ros.cli.main import build_parser


def parse(*argv):
    """(namespace or None, exit status or None, stdout, stderr) of ``shearpiezo param argv``."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            return build_parser(['param']).parse_args(['param', *argv]), None, '', err.getvalue()
        except SystemExit as stop:
            return None, stop.code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize('argv', [('set', '/ppf_controller', 'h0', '-1e9'),
                                  ('set', '/ppf_controller', 'h0', '-inf'),
                                  ('set', '/ppf_controller', 'h0', '-.5'),
                                  ('set', '/ppf_controller', 'h0', '-1.0e-4', '--timeout', '2')])
def test_a_negative_value_is_a_value_not_an_option(argv):
    args, status, _, err = parse(*argv)
    assert status is None, err
    assert args.value == argv[3]


@pytest.mark.parametrize('argv, words', [
    ((), 'the following arguments are required: VERB'),
    (('sett', '/x'), "invalid choice: 'sett'"),
    (('set', '/x', 'gain'), 'the following arguments are required: value'),
    (('set', '/x', 'gain', '0.5', 'extra'), 'unrecognized arguments: extra'),
    (('--bogus', 'list', '/x'), 'unrecognized arguments: --bogus'),
    (('get', '/x', 'gain', '--timeout', 'abc'), "--timeout: must be a number of seconds > 0, got 'abc'"),
    (('get', '/x', 'gain', '--timeout', 'nan'), "--timeout: must be a number of seconds > 0, got 'nan'"),
    (('get', '/x', 'gain', '--timeout', '0'), "--timeout: must be a number of seconds > 0, got '0'"),
])
def test_a_malformed_command_is_one_line_and_exit_status_2(argv, words):
    args, status, _, err = parse(*argv)
    assert status == 2 and err.count('\n') == 1 and words in err, err


WORDS = st.sampled_from(['list', 'get', 'set', '/ppf_controller', 'ppf_controller', 'gain',
                         '0.5', '-1e9', '-x', '--timeout', '--timeout=1', '-h', '--', '',
                         'a\nb', '--t', '-inf'])


@settings(deadline=None)  # building the parser imports modules: slow on a loaded machine
@given(st.lists(st.one_of(WORDS, st.text(max_size=12)), max_size=6))
def test_any_argument_list_parses_or_is_one_line(argv):
    args, status, out, err = parse(*argv)
    if args is not None:
        assert args.verb in ('list', 'get', 'set')
        assert math.isfinite(args.timeout) and args.timeout > 0
    elif status == 0:  # -h / --help
        assert out and not err
    else:
        assert status == 2 and err.count('\n') == 1 and err.startswith('shearpiezo param'), err
