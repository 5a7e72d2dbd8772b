"""Pacing of the rig loop on this machine (figures printed, nothing asserted), in one run:

* how to sleep, at 10 kHz with 30 us of Python work per period: time.sleep against
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME), the latter with the kernel's timer slack
  and with PR_SET_TIMERSLACK 1 ns, each sleeping until ``spin`` us before the period's
  start and busy-waiting the rest; these set rig.pacing's defaults;
* with those defaults at 2, 5, 10 and 20 kHz: the bare pacing (no work: the floor) and
  with 30 us of work, taking turns at each rate so the machine's load weighs on both.

Per run: deadline misses (a write after the period's end), wake-up lateness p50/p99/max,
the write's latency after the period's start, and the loop's CPU (process time / wall).
The work is a fixed count of Python operations calibrated to take ``--work-us`` here.
``--duration`` s per run (10 by default; BENCH_QUICK=1: 1 s); ``--fifo PRIORITY`` runs the
loops at SCHED_FIFO (rig.scheduling; where refused, time-shared, saying so); ``--json``
prints the figures as JSON instead of the tables.
"""
import argparse
import gc
import json
import os
import statistics
import sys
import time

from machine import load_average, machine, run  # bench/ is this script's directory

from shearpiezo_ros.rig import pacing, scheduling

RATES_HZ = (2000.0, 5000.0, 10000.0, 20000.0)
VARIANT_RATE_HZ = 10000.0
WORK_US = 30.0  # the rig loop's four cores, about
SPINS_US = (0.0, 10.0, 20.0, 50.0, 100.0)
# (label, sleeper, timer slack [ns], None: the kernel's)
SLEEPERS = (('time.sleep', 'sleep', None), ('clock_nanosleep', 'nanosleep', None),
            ('clock_nanosleep, slack 1 ns', 'nanosleep', 1))


def busy_work(iterations):
    """Python arithmetic that holds the GIL, as the rig's cores do."""
    x = 0.0
    for j in range(iterations):
        x = x * 0.5 + j
    return x


def calibrate_work(work_us, trials=200):
    """Iterations of busy_work that take ``work_us`` here (the median of ``trials``)."""
    probe = 1000
    durations = []
    for _ in range(trials):
        begin = time.perf_counter_ns()
        busy_work(probe)
        durations.append(time.perf_counter_ns() - begin)
    return max(1, round(probe * work_us * 1e3 / statistics.median(durations)))


def run_loop(rate_hz, duration_s, work_iterations, spin_us=pacing.DEFAULT_SPIN_US,
             sleeper=pacing.DEFAULT_SLEEPER, timer_slack_ns=pacing.DEFAULT_TIMER_SLACK_NS,
             fifo_priority=None):
    """The rig loop's shape, its cores replaced by ``work_iterations`` of busy_work;
    ``fifo_priority``: SCHED_FIFO for this thread while it runs, if the machine grants it.

    Returns LoopStats.summary() with cpu_process (process time / wall: the whole process,
    which is the loop when it is alone), cpu_loop (this thread's time / wall), pace
    (periods run / periods the wall clock allowed: below 1 the loop fell behind) and the
    scheduling granted.
    """
    granted = scheduling.apply_scheduling(fifo_priority=fifo_priority)
    try:
        return paced(rate_hz, duration_s, work_iterations, spin_us,
                     pacing.MonotonicClock(sleeper, timer_slack_ns)) | {
                         'scheduling': granted.as_dict()}
    finally:
        if fifo_priority is not None and granted.policy == 'SCHED_FIFO':  # back to normal
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def paced(rate_hz, duration_s, work_iterations, spin_us, clock):
    """run_loop's loop."""
    periods = max(1, round(rate_hz * duration_s))
    pacer = pacing.Pacer(rate_hz, spin_us, clock)
    stats = pacing.LoopStats(periods)
    now_ns = time.monotonic_ns
    gc.collect()
    gc.freeze()  # what exists now is not swept again while the loop runs
    process_s, thread_s = time.process_time(), time.thread_time()
    t0_ns = pacer.start()
    for _ in range(periods):
        lateness_ns = pacer.wait()
        busy_work(work_iterations)
        written_ns = now_ns()
        stats.record(lateness_ns, written_ns - pacer.period_start_ns,
                     written_ns > pacer.deadline_ns)
    wall_s = (now_ns() - t0_ns) / 1e9
    summary = stats.summary()
    summary.update(cpu_process=(time.process_time() - process_s) / wall_s,
                   cpu_loop=(time.thread_time() - thread_s) / wall_s,
                   pace=periods / (wall_s * rate_hz))
    return summary


def describe(run):
    """One table cell row: misses, lateness p50/p99/max [us], cpu."""
    lateness = run['wake_lateness_us']
    return (f'{run["misses"]:>6d} {run["miss_fraction"]:>8.3%} '
            f'{lateness["p50"]:>7.1f} {lateness["p99"]:>8.1f} {lateness["max"]:>9.1f} '
            f'{run["write_latency_us"]["p99"]:>9.1f} {run["cpu_process"]:>5.0%}')


HEADER = (f'{"misses":>6s} {"miss":>8s} {"late p50":>7s} {"late p99":>8s} {"late max":>9s} '
          f'{"write p99":>9s} {"cpu":>5s}')


def variants(duration_s, work_iterations, fifo_priority):
    """Each sleeper at each spin, at VARIANT_RATE_HZ with the work."""
    runs = []
    for spin_us in SPINS_US:
        for label, sleeper, slack_ns in SLEEPERS:
            run = run_loop(VARIANT_RATE_HZ, duration_s, work_iterations, spin_us, sleeper,
                           slack_ns, fifo_priority)
            runs.append({'sleeper': label, 'spin_us': spin_us, **run})
    return runs


def rates(duration_s, work_us, work_iterations, fifo_priority):
    """The defaults at each rate, bare (the floor) and with the work."""
    return [{'rate_hz': rate_hz, 'work_us': work,
             **run_loop(rate_hz, duration_s, iterations, fifo_priority=fifo_priority)}
            for rate_hz in RATES_HZ
            for work, iterations in ((0.0, 0), (work_us, work_iterations))]


def scheduled(runs):
    """The loops' scheduling, as granted: 'SCHED_OTHER', 'SCHED_FIFO 10', or each kind."""
    kinds = {f'{run["scheduling"]["policy"]} {run["scheduling"]["priority"] or ""}'.strip()
             for run in runs}
    return ', '.join(sorted(kinds))


def print_tables(report):
    print(f'machine: {report["machine"]}')
    print(f'load average at start: {report["load_average_start"]}')
    print(f'work: {report["work_iterations"]} iterations = {report["work_us"]:g} us here; '
          f'{report["duration_s"]:g} s per run; lateness and write latency in us; '
          f'scheduling {scheduled(report["rates"])}')
    print(f'sleepers and spin at {VARIANT_RATE_HZ / 1e3:g} kHz with the work:')
    print(f'  {"sleeper":<28s} {"spin":>5s} {HEADER}')
    for run in report['variants']:
        print(f'  {run["sleeper"]:<28s} {run["spin_us"]:>5g} {describe(run)}')
    print(f'defaults ({pacing.DEFAULT_SLEEPER}, slack {pacing.DEFAULT_TIMER_SLACK_NS} ns, '
          f'spin {pacing.DEFAULT_SPIN_US:g} us); work 0 is the floor:')
    print(f'  {"rate [kHz]":<10s} {"work":>5s} {HEADER}')
    for run in report['rates']:
        print(f'  {run["rate_hz"] / 1e3:<10g} {run["work_us"]:>5g} {describe(run)}')
    print(f'load average at end: {report["load_average_end"]}')



def finish(report, as_json, print_text):
    """The load average at the end, then ``report`` as JSON or by ``print_text``."""
    report['load_average_end'] = load_average()
    if as_json:
        print(json.dumps(report, indent=1))
    else:
        print_text(report)


def check_arguments(parser, args):
    """Exit 2 with one line on a duration, work or priority out of range."""
    low, high = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not args.duration > 0:
        parser.error(f'--duration {args.duration:g}: must be > 0 s')
    if not getattr(args, 'work_us', 0) >= 0:
        parser.error(f'--work-us {args.work_us:g}: must be >= 0 us')
    if args.fifo is not None and not low <= args.fifo <= high:
        parser.error(f'--fifo {args.fifo}: a SCHED_FIFO priority is {low}..{high}')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float,
                        default=1.0 if os.environ.get('BENCH_QUICK') else 10.0,
                        help='seconds per run (default 10; BENCH_QUICK=1: 1)')
    parser.add_argument('--work-us', type=float, default=WORK_US,
                        help='Python work per period [us] (default 30)')
    parser.add_argument('--fifo', type=int, metavar='PRIORITY',
                        help='run each loop at SCHED_FIFO PRIORITY, if the machine grants it')
    parser.add_argument('--json', action='store_true', help='print JSON, not the tables')
    args = parser.parse_args(argv)
    check_arguments(parser, args)
    report = {'machine': machine(), 'load_average_start': load_average(),
              'duration_s': args.duration, 'work_us': args.work_us}
    report['work_iterations'] = calibrate_work(args.work_us) if args.work_us else 0
    report['variants'] = variants(args.duration, report['work_iterations'], args.fifo)
    report['rates'] = rates(args.duration, args.work_us, report['work_iterations'], args.fifo)
    finish(report, args.json, print_tables)


if __name__ == '__main__':
    run(main)
