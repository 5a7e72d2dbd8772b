"""``shearpiezo experiment``: the paper's experiments on the live node graph (composed,
lockstep) or, with ``--model-only``, straight from the reduced model.

Each writes ``summary.json`` (documented keys, SI units), PNG plots and the bag of each graph
run (``bag_<run>/``, MCAP) to ``--out`` (default out/<experiment>/), all at once when it
succeeded, prints the summary (``--json``: as JSON) and shows a progress bar on stderr
while the graph runs (redrawn on a terminal, a few whole lines elsewhere: ``progress``).
"""
import contextlib
import json
import math
import os
import sys

from shearpiezo_ros import signals
from shearpiezo_ros.cli.bag import add_chunk_compression
from shearpiezo_ros.cli.progress import ProgressBar

MIN_SAMPLE_RATE_HZ, MAX_SAMPLE_RATE_HZ = 100.0, 20000.0
MAX_DURATION_S = 600.0  # of simulated time per graph run (demo and time-response)


def _number(text, what, low=None, high=None, low_open=False, high_open=False):
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    ok = math.isfinite(value) and (
        low is None or (value > low if low_open else value >= low)) and (
        high is None or (value < high if high_open else value <= high))
    if not ok:
        lo = '' if low is None else f'{low:g} {"<" if low_open else "<="} '
        hi = '' if high is None else f' {"<" if high_open else "<="} {high:g}'
        raise ValueError(f'{what} must be a number with {lo}{what}{hi}, got {text!r}')
    return value


def _gain(text):
    return _number(text, '--gain', 0.0, 1.0, high_open=True)


def _zeta(text):
    return _number(text, '--zeta1', 0.0, 1.0, low_open=True, high_open=True)


def _gains(text):
    return [_number(g, '--gains', 0.0, 1.0, high_open=True) for g in text.split(',')]


# --zeta1's default and what --sample-rate changes, per experiment
ZETA1_DEFAULT = {'identify': "the model file's, 0.11", 'gains': 'both 0.11 and 0.01',
                 'time-response': '0.11', 'tune': '0.11'}
SWEEP = ('; the chirps sweep to 0.4 x it, at most 1000 Hz (10000 for the paper\'s '
         '1-1000 Hz)')
RATE_EFFECT = {'identify': SWEEP, 'gains': SWEEP, 'time-response': '', 'tune': SWEEP}


def register(subparsers):
    parser = subparsers.add_parser('experiment', help="the paper's experiments on the graph")
    sub = parser.add_subparsers(dest='experiment', required=True, metavar='EXPERIMENT')
    helps = {'identify': 'actuator chirp: H12, H22, f1, zeta, H0, a proposed PPF setting',
             'gains': 'closed loop for several g at both damping levels, model vs graph',
             'time-response': 'base sine at f1: PPF on at the switch; settling',
             'tune': 'tune PPF on identified FRFs, apply it live and verify it'}
    for name, text in helps.items():
        p = sub.add_parser(name, help=text)
        p.add_argument('--model-only', action='store_true',
                       help='figures from the reduced model, no graph (fast)')
        p.add_argument('--loop', action='store_true',
                       help='run on the rig loop instead of the graph: the same samples bit '
                            'for bit, as fast as the cores go (simulation)')
        add_real_time(p)
        p.add_argument('--json', action='store_true', help='print the summary as JSON')
        p.add_argument('--out', help=f'output directory (default out/{name}/)')
        add_chunk_compression(p)
        p.add_argument('--zeta1', type=str, default=None,
                       help=f'damping ratio of mode 1 [-], 0 < zeta1 < 1: sim_node\'s '
                            f'damping.zeta1 (default {ZETA1_DEFAULT[name]})')
        p.add_argument('--sample-rate', type=str, default='2000',
                       help=f'graph sample rate [Hz], {MIN_SAMPLE_RATE_HZ:g} to '
                            f'{MAX_SAMPLE_RATE_HZ:g} (default %(default)s){RATE_EFFECT[name]}')
        if name != 'time-response':  # the time response has no chirp
            p.add_argument('--period', type=str, default='4',
                           help='chirp period [s], 0.5 to 60: the frequency resolution is '
                                '1/period (default %(default)s)')
        if name in ('identify', 'tune'):
            p.add_argument('--amplitude', type=str, default='190',
                           help='actuator chirp amplitude [V], 0 < A <= 200 (DAC limit 1 V '
                                'x 200; lowered where the slew limit needs it; default '
                                '%(default)s)')
            p.add_argument('--periods', type=str, default='3',
                           help='number of actuator chirp periods, 3 to 100 (the first is '
                                'dropped; default %(default)s)')
        if name == 'gains':
            p.add_argument('--gains', type=str, default='0,0.1,0.2,0.3,0.5',
                           help='comma-separated PPF gains g [-], 0 <= g < 1 (default '
                                '%(default)s)')
        if name == 'time-response':
            p.add_argument('--gain', type=str, default='0.3',
                           help='PPF gain g [-], 0 <= g < 1 (default %(default)s)')
            p.add_argument('--amplitude', type=str, default='1.0',
                           help='base sine amplitude [m/s^2], 0 < A <= 100 (default '
                                '%(default)s, the paper\'s)')
            p.add_argument('--switch-at', type=str, default='6',
                           help='PPF switch-on and sine stop time [s], 1 to --duration - 1 '
                                '(default %(default)s)')
            p.add_argument('--duration', type=str, default='12',
                           help=f'length of each run [s], 2 to {MAX_DURATION_S:g} (default '
                                '%(default)s)')
        p.set_defaults(func=run, name=name)


def add_real_time(parser):
    parser.add_argument('--real-time', action='store_true',
                        help='with --loop: pace the loop to the sample rate, as on the rig '
                             '(the same samples; each run takes its simulated time, and the '
                             'deadline misses are in the summary and its notes)')


def check_real_time(args):
    """ValueError unless --real-time comes with --loop (the graph runs in lockstep)."""
    if args.real_time and not args.loop:
        raise ValueError('--real-time paces the rig loop: give --loop too')


def _validate(args):
    """Parse the numeric options in place; ValueError names the option."""
    check_real_time(args)
    args.zeta1 = None if args.zeta1 is None else _zeta(args.zeta1)
    args.sample_rate = _number(args.sample_rate, '--sample-rate', MIN_SAMPLE_RATE_HZ,
                               MAX_SAMPLE_RATE_HZ)
    if args.name != 'time-response':
        args.period = _number(args.period, '--period', 0.5, 60.0)
    if args.name in ('identify', 'tune'):
        args.amplitude = _number(args.amplitude, '--amplitude', 0.0, 200.0, low_open=True)
        periods = _number(args.periods, '--periods', 3, 100)
        if periods != int(periods):
            raise ValueError(f'--periods must be a whole number, got {args.periods!r}')
        args.periods = int(periods)
    if args.name == 'gains':
        args.gains = _gains(args.gains)
    if args.name == 'time-response':
        args.gain = _gain(args.gain)
        args.amplitude = _number(args.amplitude, '--amplitude', 0.0, 100.0, low_open=True)
        args.duration = _number(args.duration, '--duration', 2.0, MAX_DURATION_S)
        args.switch_at = _number(args.switch_at, '--switch-at', 1.0, args.duration - 1.0)


def options(args):
    """The options the experiment runs with, ``{dest: value}`` (not where and how it writes
    nor how it prints)."""
    return {k: v for k, v in vars(args).items()
            if k not in ('func', 'json', 'out', 'chunk_compression', 'command', 'experiment',
                         'name')}


@contextlib.contextmanager
def out_dir(args):
    """The output directory ``args.out`` (default out/<args.name>/), created now (so a bad
    --out fails before any run); on the way out, the directories created here are removed
    again if nothing was written into them (a failed or interrupted run leaves nothing)."""
    out = args.out or os.path.join('out', args.name)
    created = _missing_directories(out)
    try:  # a Ctrl-C inside makedirs, between two of its directories, is cleaned up too
        try:
            os.makedirs(out, exist_ok=True)
        except OSError as error:
            raise ValueError(f'--out {out}: cannot create the directory ({error.strerror})')
        if not os.access(out, os.W_OK | os.X_OK):
            raise ValueError(f'--out {out}: the directory is not writable')
        yield out
    finally:
        for path in created:  # innermost first; a directory with anything in it stays
            try:
                os.rmdir(path)
            except FileNotFoundError:  # interrupted before makedirs got to it
                continue
            except OSError:
                break


def _missing_directories(path):
    """The directories that creating ``path`` would create, innermost first."""
    missing = []
    path = os.path.abspath(path)
    while not os.path.exists(path):
        missing.append(path)
        path = os.path.dirname(path)
    return missing


def _print(summary, stream=None):
    stream = stream or sys.stdout  # the one in force now (a caller may have redirected it)

    def walk(value, indent):
        for key, v in value.items():
            if isinstance(v, dict):
                print(f'{indent}{key}:', file=stream)
                walk(v, indent + '  ')
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                print(f'{indent}{key}:', file=stream)
                for row in v:
                    print(f'{indent}  -', file=stream)
                    walk(row, indent + '    ')
            else:
                shown = f'{v:.6g}' if isinstance(v, float) else v
                print(f'{indent}{key}: {shown}', file=stream)
    walk({k: v for k, v in summary.items() if k != 'notes'}, '')
    for note in summary['notes']:
        print(f'note: {note}', file=stream)


def run(args):
    _validate(args)
    with out_dir(args) as out:
        try:
            return _run(args, out)
        except KeyboardInterrupt:
            print(f'shearpiezo experiment {args.name}: interrupted, nothing written',
                  file=sys.stderr)
            return 130


def _run(args, out):
    with signals.deferred():  # a Ctrl-C now is an interrupt once numpy is in, not a traceback
        from shearpiezo_ros.experiments import drivers, outputs, real_time, summary
    bar = ProgressBar(args.name)  # on stderr
    settings = summary.settings(args.name, options(args))
    with outputs.staged(out) as staging:
        args.out = staging  # everything gathers here, moved into out once it is all done
        try:
            with real_time.tally(args.sample_rate) as paced:
                figures, notes, draw = drivers.DRIVERS[args.name](args, bar)
        finally:
            bar.close()
        if args.real_time:
            figures['real_time'] = paced.figures()
            notes.append(paced.note())
        result = summary.make(args.name, settings, figures, notes)
        bags = sorted(os.listdir(staging))
        pngs = draw(staging)
        summary.write(os.path.join(staging, 'summary.json'), result)
    if args.json:
        print(json.dumps(result, indent=2, sort_keys=True))
    else:
        _print(result)
        print(f'wrote {os.path.join(out, "summary.json")}' +
              ''.join(f', {os.path.basename(p)}' for p in pngs + bags))
    return 0
