"""``shearpiezo demo`` (what ``make demo`` runs): the whole story on the composed lockstep
graph. The model's headline figures; then at the rig's damping zeta1 = 0.11 and the paper's
lowered 0.01: identify the plant (actuator chirp), tune PPF on the identified FRFs against
the hand setting (g, zeta_f = 0.3, f_f = f1), and run the time response (base sine at f1,
PPF switched on half-way; the settling once the sine stops) with both settings. Prints a
short table and leaves the summary (JSON), the plots (PNG) and each run's bag in ``--out``.
"""
import argparse
import dataclasses
import math
import os
import sys
import time

from shearpiezo_ros import paths, signals
from shearpiezo_ros.cli.bag import add_chunk_compression
from shearpiezo_ros.cli.experiment import (MAX_DURATION_S, add_real_time, check_real_time,
                                           out_dir)

# Each half of a time-response run: a transient of this many time constants
# 1/(zeta_1 w_1) of the fundamental (e^-5 < 1 % left), then a window as long in which the
# amplitude is measured; at the lowest damping the demo runs (zeta1 = 0.01).
SETTLE_TIME_CONSTANTS = 5.0


def register(subparsers):
    parser = subparsers.add_parser('demo', help='identify, tune and the time response, on '
                                   'the simulated graph at both damping levels')
    parser.add_argument('--duration', type=seconds, default=12.0,
                        help='simulated time of each time-response run [s], PPF switched '
                             'on half-way (default %(default)g, the paper\'s switch at 6 s; '
                             'at least 4 x 5 time constants of the fundamental at zeta1 = '
                             f'0.01, about 11 s; at most {MAX_DURATION_S:g} s)')
    parser.add_argument('--gain', type=ppf_gain, default=0.3,
                        help='PPF gain g [-] of the hand setting the tuner must beat '
                             '(zeta_f = 0.3, f_f = f1), 0 <= g < 1 (default %(default)g)')
    parser.add_argument('--amplitude', type=amplitude, default=0.1,
                        help='base sine amplitude [m/s^2] of the time response (default '
                             '0.1, the tuner\'s design level; the paper\'s 1 saturates the '
                             '200 V amplifier)')
    parser.add_argument('--loop', action='store_true',
                        help='run on the rig loop instead of the composed graph: the same '
                             'samples bit for bit, as fast as the cores go')
    add_real_time(parser)
    parser.add_argument('--out', help='output directory (default out/demo/)')
    add_chunk_compression(parser)
    parser.set_defaults(func=run, name='demo')


def amplitude(text):
    """argparse type: a base amplitude 0 < A <= 100 [m/s^2]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of m/s^2") from None
    if not (math.isfinite(value) and 0 < value <= 100):
        raise argparse.ArgumentTypeError(f'must be > 0 and <= 100 m/s^2, got {text}')
    return value


def seconds(text):
    """argparse type: a duration 0 < T <= MAX_DURATION_S [s], the cap of `experiment
    time-response` (its lower bound is checked against the model in ``run``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not (math.isfinite(value) and 0 < value <= MAX_DURATION_S):
        raise argparse.ArgumentTypeError(f'must be > 0 and <= {MAX_DURATION_S:g} s, '
                                         f'got {text}')
    return value


def ppf_gain(text):
    """argparse type: a gain the PPF core accepts (its own check, 0 <= g < 1)."""
    from shearpiezo_ros.ppf import PPFParameters
    try:
        value = float(text)
        PPFParameters(gain=value, damping=0.3, frequency_hz=1.0, h0=1.0)
    except ValueError as error:
        message = str(error) if 'gain' in str(error) else f"'{text}' is not a number"
        raise argparse.ArgumentTypeError(message) from None
    return value


def minimum_duration_s():
    """Shortest time-response run in which both halves settle at the lowest damping the
    demo runs, from the model's fundamental [s]."""
    from shearpiezo_ros.experiments import demo, model_only
    model = model_only.load()
    time_constant_s = 1.0 / (2 * math.pi * model.frequencies_hz[0] * min(demo.ZETAS))
    return float(4 * SETTLE_TIME_CONSTANTS * time_constant_s)


class Stages:
    """One progress bar per stage of the story, on stdout (stderr is for errors), ended
    by the stage's wall time."""

    def __init__(self, stream=sys.stdout):
        self.stream, self.bar, self.started = stream, None, None

    def __call__(self, label, runs):
        from shearpiezo_ros.cli.progress import ProgressBar
        from shearpiezo_ros.experiments.drivers import Progress
        self.close()
        self.bar, self.started = ProgressBar(f'  {label:<28}', self.stream), time.monotonic()
        return Progress(self.bar, runs)

    def close(self):
        if self.bar is not None:
            self.stream.write(f'  {time.monotonic() - self.started:5.1f} s')
            self.bar.close()
            self.bar = None


def run(args):
    check_real_time(args)
    shortest = minimum_duration_s()
    if args.duration < shortest:
        raise ValueError(f'--duration {args.duration:g} s is too short for the response to '
                         f'settle before and after PPF is switched on; give at least '
                         f'{math.ceil(shortest * 10) / 10:g} s')
    with out_dir(args) as out:
        from sim_node.model import headline
        figures = headline(paths.config_path('beam_calibrated.yaml'))
        print('Reduced model of the calibrated rig (config/beam_calibrated.yaml):')
        for key, value in figures.items():
            print(f'  {key}: {value}')
        from shearpiezo_ros.experiments import demo, drivers
        plan = demo.Plan(amplitude_m_per_s2=args.amplitude, event_s=args.duration / 2,
                         duration_s=args.duration, hand_gain=args.gain,
                         loop=drivers.on_loop(args))
        _print_plan(plan)
        started = time.monotonic()
        try:
            written = _run(plan, out, args.chunk_compression)
        except KeyboardInterrupt:
            print('shearpiezo demo: stopped before the run was over', file=sys.stderr)
            return 130
    print(f'\nwrote {out}/: {", ".join(written)} ({time.monotonic() - started:.0f} s)')
    return 0


def _print_plan(plan):
    from shearpiezo_ros.experiments import demo, frf, tuner
    f_stop = frf.sweep_stop_hz(1000.0, plan.sample_rate_hz)[0]
    bounds = tuner.Constraints()
    from shearpiezo_ros.experiments.real_time import REAL_TIME
    where = ('the rig loop in real time (the lockstep graph\'s samples bit for bit, paced to '
             'the sample rate)' if plan.loop == REAL_TIME else
             'the rig loop (the lockstep graph\'s samples bit for bit, as fast as the cores '
             'go)' if plan.loop else 'the composed lockstep graph')
    print(f'\nOn {where} at {plan.sample_rate_hz:g} Hz, at zeta1 = '
          f'{demo.ZETAS[0]:g} (the rig) and {demo.ZETAS[1]:g} (the paper\'s lowered damping):')
    print(f'  identify: actuator log chirp {plan.identify_amplitude_v:g} V, 1 to {f_stop:g} Hz '
          f'(at most 0.4 x the sample rate; the paper swept to 1000 Hz at 10 kHz), '
          f'{plan.identify_periods} periods of {plan.identify_period_s:g} s, then a base chirp')
    print(f'  tune on the identified FRFs against the hand setting g = {plan.hand_gain:g}, '
          f'zeta_f = 0.3, f_f = f1: no more rise at 15 Hz than it, at most '
          f'{bounds.voltage_limit_v:g} V at {bounds.disturbance_m_per_s2:g} m/s^2, a gain '
          f'margin of {bounds.min_gain_margin_db:g} dB')
    print(f'  time response: base sine {plan.amplitude_m_per_s2:g} m/s^2 at f1 for '
          f'{plan.duration_s:g} s, PPF on at {plan.event_s:g} s; the settling after the sine '
          f'stops at {plan.event_s:g} s, with and without PPF')
    sys.stdout.flush()


def _run(plan, out, chunk_compression):
    """Run the story; print its table and notes; returns the names written in ``out``."""
    with signals.deferred():  # a Ctrl-C now is an interrupt once numpy is in, not a traceback
        from shearpiezo_ros.experiments import demo, outputs, real_time, summary
    stages = Stages()
    with outputs.staged(out) as staging:
        try:
            with real_time.tally(plan.sample_rate_hz) as paced:
                figures, notes, draw = demo.run_demo(
                    plan, stages, lambda label: outputs.BagOut(
                        os.path.join(staging, f'bag_{label}'), chunk_compression))
        finally:
            stages.close()
        if plan.loop == real_time.REAL_TIME:
            figures['real_time'] = paced.figures()
            notes.append(paced.note())
        result = summary.make('demo', dataclasses.asdict(plan), figures, notes)
        pngs = [os.path.basename(p) for p in draw(staging)]
        bags = [n for n in os.listdir(staging) if n.startswith('bag_')]
        summary.write(os.path.join(staging, 'summary.json'), result)
    print('\n' + demo.table(figures))
    for note in result['notes']:
        print(f'note: {note}')
    return ['summary.json', *pngs, f'{len(bags)} bags (bag_zeta<zeta1>_<run>/)']
