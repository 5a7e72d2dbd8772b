"""Speed of the node graph against this machine's floors, measured in one run (rates and
ratios; nothing is asserted).

The graph:
* lockstep steps per second, five separate processes and --composed, as sim_node reports
  them when it finishes (first sample to last, start-up excluded);
* real time at 2 kHz, composed, 30 s: deadline misses and the sensor-to-actuator latency
  (sim_node publishing a sample to receiving the driver's answer in time), p50 and p99;
* the highest real-time rate with under 0.1 % deadline misses, five processes and
  composed: a sweep of short runs at rising rates, up to the first that falls behind
  the clock.
The floors:
* the relay ring (``relay_ring.py``): the graph's message, QoS and executor passed round
  nodes that do no work, in separate processes and in one: the graph's shape (a loop of
  four, one node off it) and a loop of all five;
* a fixed piece of Python work (about the composed graph's cost per sample) once per
  period: at 2 kHz for 30 s, and swept like the graph.
The ratios graph/floor say how much of what this machine allows the graph uses, which
carries from one machine to another better than the absolute figures. The machine
(cpu, cores, load average at the start and the end) is printed with them.

Run as `make bench`; ``--quick`` (or BENCH_QUICK=1) is a smoke run of a minute or so.
DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
import functools
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

from machine import isolate_ros, load_average, machine, run  # bench/ is this script's directory

isolate_ros()

import relay_ring  # noqa: E402  (bench/ is this script's directory)
import yaml  # noqa: E402

SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')
RATE_HZ = 2000.0
MISS_LIMIT = 1e-3  # a rate is sustained below 0.1 % deadline misses ...
PACE_LIMIT = 0.99  # ... and when it keeps at least 99 % of its rate on the wall clock
WORK = 2500  # squares summed per sample by the fixed-work floor: about 90 us of Python
FINISHED = re.compile(r'finished: (\d+) samples in ([\d.]+) s wall .*?(\d+) deadline misses')


@dataclass(frozen=True)
class Plan:
    """How long each part runs [s] and which rates the sweeps try [Hz]."""
    lockstep_s: float = 10.0
    ring_s: float = 5.0
    realtime_s: float = 30.0
    sweep_s: float = 10.0
    rates_hz: tuple = (250.0, 500.0, 1000.0, 1500.0, 2000.0, 3000.0, 4000.0)
    floor_rates_hz: tuple = (250.0, 500.0, 1000.0, 1500.0, 2000.0, 3000.0, 4000.0, 6000.0,
                             8000.0)
    # (ring nodes, listeners): the graph's shape (a loop of 4, tip_laser off it), and all
    # five processes in the loop
    rings: tuple = ((4, 1), (5, 0))


QUICK = Plan(lockstep_s=1.0, ring_s=0.5, realtime_s=2.0, sweep_s=2.0,
             rates_hz=(500.0, 2000.0), floor_rates_hz=(500.0, 2000.0))


@dataclass(frozen=True)
class Run:
    """One run at ``rate_hz``: samples, deadline misses, first sample to last [s]."""
    rate_hz: float
    samples: int
    misses: int
    wall_s: float

    @property
    def pace(self):
        """Samples per wall second over the rate: below 1 the loop fell behind the clock."""
        return self.samples / self.wall_s / self.rate_hz

    @property
    def sustained(self):
        return self.misses < MISS_LIMIT * self.samples and self.pace >= PACE_LIMIT


# -- the graph -----------------------------------------------------------------------
def params_file(rate_hz, lockstep, directory):
    """A copy of config/sim_rig.yaml at ``rate_hz`` for every node and with ``lockstep``
    explicit (sample_rate_hz is read-only: it must be there at start)."""
    from shearpiezo_ros import paths
    document = yaml.safe_load(paths.config_path('sim_rig.yaml').read_text())
    document.setdefault('/**', {}).setdefault('ros__parameters', {})
    for section in document.values():
        section['ros__parameters']['sample_rate_hz'] = float(rate_hz)
    document['sim_node']['ros__parameters']['lockstep'] = bool(lockstep)
    path = os.path.join(directory, f'rig_{rate_hz:g}hz_{"lockstep" if lockstep else "rt"}.yaml')
    with open(path, 'w') as stream:
        yaml.safe_dump(document, stream)
    return path


@functools.lru_cache
def graph_up_options():
    shown = subprocess.run([SHEARPIEZO, 'graph', 'up', '--help'], capture_output=True,
                           text=True, check=True).stdout
    return set(re.findall(r'--[\w-]+', shown))


def mode_flags(lockstep):
    """The graph-up flag that selects the mode, where this version has one: the params
    file says it too, but the override a default mode writes would win over it."""
    flag = '--lockstep' if lockstep else '--realtime'
    return [flag] if flag in graph_up_options() else []


def graph_run(rate_hz, lockstep, composed, duration_s, attempts=2):
    """``shearpiezo graph up`` for ``duration_s`` of simulated time; sim_node's last line.

    A run that has not finished in ``60 + 10 * duration_s`` s wall is stopped with
    Ctrl-C, as a user would, and tried once more, saying so (once in a few dozen runs on
    the loaded machine, a five-process graph sat there without a line for minutes).
    """
    with tempfile.TemporaryDirectory() as directory:
        command = [SHEARPIEZO, 'graph', 'up', '--config',
                   params_file(rate_hz, lockstep, directory), '--duration', str(duration_s),
                   *mode_flags(lockstep), *(['--composed'] if composed else [])]
        graph = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                 text=True)
        try:
            output = graph.communicate(timeout=60 + 10 * duration_s)[0]
        except subprocess.TimeoutExpired:  # graph up stops its nodes on SIGINT
            graph.send_signal(signal.SIGINT)
            output = graph.communicate()[0] + '\n(timed out)'
            if attempts > 1:
                print(f'  (graph up {"lockstep" if lockstep else "real time"} at '
                      f'{rate_hz:g} Hz{", composed" if composed else ""} timed out; once more)')
                return graph_run(rate_hz, lockstep, composed, duration_s, attempts - 1)
    found = FINISHED.search(output)
    if graph.returncode or not found:
        tail = output.strip().splitlines()[-3:]
        raise RuntimeError(f'{" ".join(command)} -> exit {graph.returncode}: ' + ' | '.join(tail))
    samples, wall_s, misses = found.groups()
    return Run(rate_hz, int(samples), int(misses), float(wall_s))


def realtime_composed(duration_s):
    """Real time at 2 kHz in this process, for the latency only the node itself sees."""
    from shearpiezo_ros.nodes import common, graph_nodes

    with tempfile.TemporaryDirectory() as directory, graph_nodes.composed(
            params_file(RATE_HZ, False, directory),
            {'duration_s': duration_s, 'lockstep': False}) as nodes:
        common.spin_nodes(nodes, 'events')
        sim = nodes[-1]
        return sim.rig.k, sim.deadline_misses, [sim.latency.percentile(q) for q in (50, 99)]


# -- the fixed-work floor ------------------------------------------------------------
def fixed_work(rate_hz, duration_s, work=WORK):
    """A fixed piece of Python work once per period, started on the period's tick: a miss
    is work that ends after the next tick (sim_node's deadline: the answer must be back
    by then). Returns the Run and the work's p50 and p99 duration [s]."""
    period_s, samples = 1.0 / rate_hz, round(rate_hz * duration_s)
    durations, misses = [], 0
    begin = tick = time.perf_counter()
    for _ in range(samples):
        time.sleep(max(0.0, tick - time.perf_counter()))
        start = time.perf_counter()
        sum(j * j for j in range(work))
        end = time.perf_counter()
        tick += period_s  # late ticks are not skipped: a loop that falls behind misses
        durations.append(end - start)
        misses += end > tick
    wall_s = time.perf_counter() - begin
    durations.sort()
    return (Run(rate_hz, samples, misses, wall_s),
            *(durations[int(q * (samples - 1))] for q in (0.5, 0.99)))


# -- sweeps and report ---------------------------------------------------------------
def sweep(columns):
    """Run each of ``columns`` ({label: (run_at(rate) -> Run, rates)}) at rising rates.

    All columns take their turn at one rate before the next rate, so that the load of a
    shared machine weighs on the graph and on its floor alike. A column ends at its first
    rate behind the clock (the CPU is short: higher rates fall further) or at a failed
    run. Misses alone do not end it: under load they are not monotonic in the rate.
    Returns {label: [Run, ...]}.
    """
    runs, ended = {label: [] for label in columns}, set()
    for rate_hz in sorted({rate for _, rates in columns.values() for rate in rates}):
        for label, (run_at, rates) in columns.items():
            if label in ended or rate_hz not in rates:
                continue
            try:
                runs[label].append(run_at(rate_hz))
            except RuntimeError as error:  # keep what the sweep has; say why it ends here
                print(f'  {label} at {rate_hz:g} Hz failed, its sweep ends: {error}')
                ended.add(label)
                continue
            if runs[label][-1].pace < PACE_LIMIT:
                ended.add(label)
    return runs


def highest_sustained(runs):
    """The highest rate [Hz] of ``runs`` that was sustained, None if none was."""
    return max((run.rate_hz for run in runs if run.sustained), default=None)


def describe_run(run):
    cell = f'{run.misses}/{run.samples} ({run.misses / run.samples:.2%})'
    return cell if run.pace >= PACE_LIMIT else f'{cell} behind, pace {run.pace:.2f}'


def sweep_table(runs):
    """Lines: one per rate, a column per label (deadline misses / samples)."""
    width = 38
    rates = sorted({run.rate_hz for column in runs.values() for run in column})
    lines = ['  rate [Hz] ' + ''.join(f'{label:<{width}s}' for label in runs)]
    for rate_hz in rates:
        cells = [next((describe_run(r) for r in column if r.rate_hz == rate_hz), '-')
                 for column in runs.values()]
        lines.append(f'  {rate_hz:<9g} ' + ''.join(f'{cell:<{width}s}' for cell in cells))
    return [line.rstrip() for line in lines]


def describe_highest(label, runs):
    best = highest_sustained(runs)
    if best is None:
        return f'{label}: none of the rates tried'
    tried_all = best == runs[-1].rate_hz  # the list ran out first: the limit is higher
    return f'{label}: {best:g} Hz' + (' (the highest tried)' if tried_all else '')


def ratio(graph, floor):
    return f'{graph / floor:.2f}' if graph and floor else 'n/a'


def report_lockstep(plan):
    """Lockstep steps/s beside the relay rings, in separate processes and in one."""
    runs = {composed: graph_run(RATE_HZ, True, composed, plan.lockstep_s)
            for composed in (False, True)}
    rings = {}
    for in_process in (False, True):
        for ring, listeners in plan.rings:
            rate, longest_s = relay_ring.rounds_per_s(ring, plan.ring_s, listeners, in_process)
            rings[(ring, listeners), in_process] = rate
            print(f'floor, relay ring of {relay_ring.describe(ring, listeners, in_process)}: '
                  f'{rate:.0f} rounds/s, longest round {longest_s * 1e3:.1f} ms')
    for in_process, label in ((False, 'five processes'), (True, 'composed')):
        run = runs[in_process]
        steps = run.samples / run.wall_s
        ratios = ', '.join(f'{ratio(steps, rate)} x ring '
                           f'({relay_ring.describe(*shape, in_process)})'
                           for (shape, where), rate in rings.items() if where == in_process)
        print(f'lockstep, {label}: {steps:.0f} steps/s = {steps / RATE_HZ:.2f} x real time '
              f'at {RATE_HZ:.0f} Hz ({run.misses} steps on the lockstep timeout); '
              f'graph/floor = {ratios}')


def report_realtime(plan):
    """Composed at 2 kHz beside the fixed work at 2 kHz, for the same time."""
    samples, misses, latency = realtime_composed(plan.realtime_s)
    print(f'real time {RATE_HZ:.0f} Hz composed, {samples} samples: {misses} deadline misses '
          f'({misses / samples:.2%}), latency of the answers in time p50 '
          f'{latency[0] * 1e6:.0f} us, p99 {latency[1] * 1e6:.0f} us')
    run, p50, p99 = fixed_work(RATE_HZ, plan.realtime_s)
    print(f'floor, fixed Python work once per {RATE_HZ:.0f} Hz period, {run.samples} '
          f'samples: takes p50 {p50 * 1e6:.0f} us, p99 {p99 * 1e6:.0f} us; '
          f'{run.misses} misses ({run.misses / run.samples:.2%})')


def report_sweeps(plan):
    """The highest sustained real-time rate of the graph and of the fixed-work floor."""
    columns = {
        'five processes': (lambda r: graph_run(r, False, False, plan.sweep_s), plan.rates_hz),
        'composed': (lambda r: graph_run(r, False, True, plan.sweep_s), plan.rates_hz),
        'floor: fixed work': (lambda r: fixed_work(r, plan.sweep_s)[0], plan.floor_rates_hz)}
    runs = sweep(columns)
    print(f'real-time sweep, {plan.sweep_s:g} s per rate, deadline misses / samples '
          f'(load average before it: {load_average()}):')
    print('\n'.join(sweep_table(runs)))
    print('highest rate with under 0.1 % misses, keeping pace with the clock:')
    for label, column in runs.items():
        print('  ' + describe_highest(label, column))
    floor = highest_sustained(runs['floor: fixed work'])
    for label in ('five processes', 'composed'):
        print(f'  {label}: graph/floor = {ratio(highest_sustained(runs[label]), floor)} '
              'of the fixed-work floor\'s rate')


def main(argv=None):
    sys.stdout.reconfigure(line_buffering=True)  # in order with the nodes' log lines
    quick = '--quick' in (sys.argv[1:] if argv is None else argv)
    plan = QUICK if quick or os.environ.get('BENCH_QUICK') else Plan()
    print(f'machine: {machine()}')
    print(f'load average at start: {load_average()}')
    report_lockstep(plan)
    report_realtime(plan)
    report_sweeps(plan)
    print(f'load average at end: {load_average()}')


if __name__ == '__main__':
    run(main)
