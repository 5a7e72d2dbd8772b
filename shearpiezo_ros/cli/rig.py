"""``shearpiezo rig loop``: the rig's closed loop in real time (see
:mod:`shearpiezo_ros.nodes.rig_loop`); also the ``rig_loop`` executable (``ros2 run``)."""
import argparse
import json
import math
import sys

from shearpiezo_ros import params_files, paths
from shearpiezo_ros.cli.bag import add_chunk_compression
from shearpiezo_ros.cli.graph import duration_s
from shearpiezo_ros.sample_sync import MAX_MISS_FRACTION

DEFAULT_RATE_HZ = 10000.0  # the paper's rig (cRIO-9039)
# Every sample is held until the bag is written (96 bytes a row), and the laser noise and a
# simulated disturbance are computed ahead (32 bytes a sample each): 576 MB at most.
MAX_SAMPLES = 3_600_000


def register(subparsers):
    parser = subparsers.add_parser('rig', help='the rig loop: the cores in real time')
    verbs = parser.add_subparsers(dest='verb', required=True)
    add_options(verbs.add_parser('loop', help='run the closed loop in real time, the four '
                                 'rig nodes\' cores called directly'))


def add_options(parser):
    parser.add_argument('--config', default=None, help='ROS parameter file (default: the '
                        'package\'s config/sim_rig.yaml)')
    parser.add_argument('--rate-hz', type=positive('Hz', 100000.0), default=DEFAULT_RATE_HZ,
                        help='loop rate [Hz], every node\'s sample_rate_hz (default %(default)g)')
    parser.add_argument('--duration', type=positive('s'), default=10.0,
                        help='run time [s] (default %(default)g); Ctrl-C ends it early')
    parser.add_argument('--record', metavar='DIR', default=None,
                        help='write every sample to a new bag DIR once the run is over')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing bag at DIR')
    add_chunk_compression(parser)
    parser.add_argument('--as-fast-as-possible', dest='pace', action='store_false',
                        help='no pacing: as fast as the cores run (simulation only)')
    parser.add_argument('--fifo-priority', type=int, default=None, metavar='P',
                        help='run the loop SCHED_FIFO at priority P (1-99; refused without '
                             'CAP_SYS_NICE or an rtprio limit, which is said)')
    parser.add_argument('--lock-memory', action='store_true',
                        help='mlockall the loop\'s memory (refusal is said)')
    parser.add_argument('--cpus', type=_cpus, default=None, metavar='LIST',
                        help='pin the loop to these CPUs, e.g. 1 or 0,1 (refusal is said)')
    parser.add_argument('--ros-timeout', type=positive('s', 60.0), default=1.0,
                        help='the loop ramps to 0 V when the ROS side is silent this long '
                             '[s] (default %(default)g)')
    parser.add_argument('--live-period', type=duration_s, default=0.05,
                        help='publish the latest sample on the per-sample topics this '
                             'often [s], 0 = never (default %(default)g)')
    parser.add_argument('--json', action='store_true', help='print the summary as one JSON '
                        'object')
    parser.set_defaults(func=run_loop, prog=parser.prog)


def positive(unit, top=math.inf):
    """An argparse type: a finite number in (0, ``top``] of ``unit``, refused in one line."""
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number of {unit}") from None
        if not (math.isfinite(value) and 0 < value <= top):
            raise argparse.ArgumentTypeError(f'must be > 0 and <= {top:g} {unit}, got {text}')
        return value
    return parse


def _cpus(text):
    try:
        cpus = {int(part) for part in text.split(',')}
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a comma-separated list of CPU "
                                         'numbers') from None
    if not cpus or min(cpus) < 0:
        raise argparse.ArgumentTypeError(f"'{text}': CPU numbers are >= 0")
    return sorted(cpus)


def run_loop(args):
    from shearpiezo_ros.nodes import rig_loop
    samples = round(args.rate_hz * args.duration)
    if samples > MAX_SAMPLES:
        raise ValueError(f'--duration {args.duration:g} s at {args.rate_hz:g} Hz is {samples} '
                         f'samples; at most {MAX_SAMPLES} are held until the bag is written')
    if samples < 1:
        raise ValueError(f'--duration {args.duration:g} s at {args.rate_hz:g} Hz is no sample')
    config = paths.config_path('sim_rig.yaml') if args.config is None else args.config
    params_files.sections(config)  # a missing or broken file in one line, before the run
    if args.record is not None:  # refused now, not after the run
        from shearpiezo_ros.bag.store import check_free
        check_free(args.record, args.overwrite)
    scheduling = {'fifo_priority': args.fifo_priority, 'lock_memory': args.lock_memory,
                  'cpus': args.cpus}
    try:
        result = rig_loop.run(config, args.rate_hz, args.duration, args.record, args.pace,
                              args.ros_timeout, args.live_period, scheduling, args.overwrite,
                              getattr(args, 'ros_args', ()), args.chunk_compression)
    except rig_loop.LoopFailed as failed:
        kept = f'; the samples run are in {failed.bag}' if getattr(failed, 'bag', None) else ''
        print(f'{args.prog}: error: {failed}{kept}', file=sys.stderr)
        return 1
    print(json.dumps(result) if args.json else describe(result), flush=True)
    if result['paced'] and result['miss_fraction'] > MAX_MISS_FRACTION:
        print(f'{args.prog}: NOT REAL TIME: {result["deadline_misses"]} of '
              f'{result["samples"]} deadlines missed ({100 * result["miss_fraction"]:.2f} %, '
              f'more than {100 * MAX_MISS_FRACTION:g} %)', file=sys.stderr)
    if result['driver_faults'] and result['ended'] != 'ROS side lost':
        print(f'{args.prog}: the driver latched {result["driver_faults"]} fault(s) during '
              f'the run and ramped to 0 V (the last: {result["last_fault"]})',
              file=sys.stderr)
    if result['ended'] == 'ROS side lost':
        print(f'{args.prog}: the ROS side was silent for {args.ros_timeout:g} s: the loop '
              'ramped to 0 V and ended the run', file=sys.stderr)
        return 3
    return 130 if result['stop_signal'] else 0


def describe(result):
    """The summary in a few lines."""
    lines = [f'rig loop: {result["samples"]} samples at {result["rate_hz"]:g} Hz in '
             f'{result["wall_s"]:.3f} s ({result["samples_per_s"]:.0f} samples/s'
             f'{"" if result["paced"] else ", as fast as possible"})']
    if result['paced']:
        late, write = result['wake_late_us'], result['write_latency_us']
        lines.append(f'  deadline misses {result["deadline_misses"]} '
                     f'({100 * result["miss_fraction"]:.3f} %); wake-up late p50 '
                     f'{late["p50"]:.1f} us, p99 {late["p99"]:.1f} us, max {late["max"]:.1f} us;'
                     f' write after period start p99 {write["p99"]:.1f} us')
    lines.append(f'  loop CPU {100 * result["loop_cpu_fraction"]:.0f} %; driver '
                 f'{result["driver_state"]}, at 0 V {result["ramp_to_zero_periods"]} periods '
                 'after the run')
    for change in result['parameter_changes']:
        lines.append(f'  {change["node"]}: a change acted from sample {change["sample"]}')
    if result['ended'] == 'stopped':
        lines.append(f'  stopped early: {result["samples"]} of {result["samples_asked"]} '
                     'samples')
    if result['bag']:
        lines.append(f'  bag {result["bag"]}: {sum(result["bag_messages"].values())} messages')
    return '\n'.join(lines)


def main(argv=None):
    """The ``rig_loop`` executable: ``shearpiezo rig loop`` by another name, which also
    takes ROS arguments after ``--ros-args`` (``--params-file F``, ``-p name:=value``), as
    ``ros2 run shearpiezo_ros rig_loop`` passes them: they come after ``--config``'s file,
    so they win over it."""
    from shearpiezo_ros.cli.main import ros_executable
    return ros_executable('rig_loop', add_options, __doc__, argv)
