"""``shearpiezo param list|get|set``: a thin client of the standard parameter services,
the same ones ``ros2 param`` calls (rcl_interfaces/srv/{List,Get,Set,Describe}Parameters).

The output is ``ros2 param``'s: ``  name`` lines for list, ``Double value is: 0.5`` for get,
``Set parameter successful`` or ``Setting parameter failed: <reason>`` for set. Every failure
is one line on stderr and exit status 1 (a refused set too, where ``ros2 param set`` exits
0); a malformed command line is one line and exit status 2.
"""
import argparse
import math
import re
import sys

from shearpiezo_ros import param_values
from shearpiezo_ros.cli.main import OneLineParser


class _VerbParser(OneLineParser):
    """A verb's parser: negative numbers (``-1e9``, ``-inf``) are values, not options."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # argparse takes an argument that starts with '-' for an option unless it matches
        # this (by default only '-1' and '-1.5'); no option of ours looks like a number.
        self._negative_number_matcher = re.compile(r'^-(\.?[0-9]|inf|nan)', re.IGNORECASE)


def _seconds(text):
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be a number of seconds > 0, got {text!r}')
    return value


POSITIONAL_HELP = {'name': 'parameter name, e.g. gain',
                   'value': 'the new value as YAML text, e.g. 0.5, true, sine, [1, 2]'}


def register(subparsers):
    parser = subparsers.add_parser('param', help='list, get or set a running node\'s parameters')
    verbs = parser.add_subparsers(dest='verb', required=True, metavar='VERB',
                                  parser_class=_VerbParser)
    for verb, extra, help_text in (('list', (), 'the names of the node\'s parameters'),
                                   ('get', ('name',), 'a parameter\'s value and type'),
                                   ('set', ('name', 'value'), 'set a parameter (YAML text)')):
        p = verbs.add_parser(verb, help=help_text, description=help_text)
        p.add_argument('node', help='node name, e.g. /ppf_controller')
        for arg in extra:
            p.add_argument(arg, help=POSITIONAL_HELP[arg])
        p.add_argument('--timeout', type=_seconds, default=5.0, metavar='SECONDS',
                       help='wait this long [s] for the node and each answer (default '
                            '%(default)g)')
        p.set_defaults(func=run)


def run(args):
    """Run one verb; returns the exit status."""
    from shearpiezo_ros.param_client import ParameterClient, ParameterError
    try:
        with ParameterClient(args.node, args.timeout) as client:
            return _VERBS[args.verb](client, args)
    except ParameterError as error:
        print(error, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


def _list(client, args):
    for name in client.list():
        print(f'  {name}')
    return 0


def _get(client, args):
    print(param_values.describe(*client.get_typed(args.name)))
    return 0


def _set(client, args):
    ok, reason = client.set(args.name, args.value)
    if ok:
        print('Set parameter successful' + (f': {reason}' if reason else ''))
        return 0
    print('Setting parameter failed' + (f': {reason}' if reason else ''), file=sys.stderr)
    return 1


_VERBS = {'list': _list, 'get': _get, 'set': _set}
