"""How long `make test` takes here, beside this machine's floors measured in the same run
(figures printed, nothing asserted; not a bench_*.py, so `make bench` and its smoke test do
not run the suite inside the suite).

The floors, before and after the suite: the CPU floor, a fixed count of Python operations
on one core (the check tier is CPU-bound), and the start-up floor, a Python process that
imports rclpy and numpy and exits (the live tier is mostly such start-ups). The ratios
suite / floor say how the suite's time compares on a day when the shared machine is fast
or slow; the issue's targets are 8 min per distro and 60 s for `make check`.

    python bench/suite_time.py [--distro jazzy|kilted] [--log FILE] [--pytest-args ARGS]

``--pytest-args`` hands ARGS to both stages (``make test PYTEST_ARGS=...``), to time a part.
BENCH_QUICK=1 (a smoke run): each floor once, not the median of 3 and 5 trials.
"""
import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import time

from machine import load_average, machine, run, signals  # bench/ is this script's directory

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CPU_ITERATIONS = 20_000_000
STOP_BOUND_S = 60.0
SUMMARY = re.compile(r'^=+ (.*) in ([\d.]+)s', re.MULTILINE)  # pytest's last line


def count(summary, word):
    found = re.search(rf'(\d+) {word}', summary)
    return int(found[1]) if found else 0


def venv_dir(distro):
    """The venv that `make install DISTRO=distro` creates (Makefile: VENV)."""
    return '.venv' if distro == 'jazzy' else f'.venv-{distro}'


def cpu_floor_s(trials=3):
    """Seconds of a fixed Python arithmetic loop on one core (median of ``trials``)."""
    times = []
    for _ in range(trials):
        begin = time.perf_counter()
        x = 0.0
        for j in range(CPU_ITERATIONS):
            x = x * 0.5 + j
        times.append(time.perf_counter() - begin)
    return statistics.median(times)


def distro_environment():
    """This process's environment without what its venv's ros-wheels-bootstrapper added: the
    guard variable and the venv's library directories. Inherited, they make the other
    distro's Python load this venv's ROS libraries (rclpy's import then fails)."""
    env = dict(os.environ)
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    prefix = os.path.realpath(sys.prefix)
    kept = [part for part in env.pop('LD_LIBRARY_PATH', '').split(os.pathsep) if part
            and os.path.commonpath([os.path.realpath(part), prefix]) != prefix]
    if kept:
        env['LD_LIBRARY_PATH'] = os.pathsep.join(kept)
    return env


def rclpy_version(python, env):
    """The version of rclpy that ``python`` imports (that of its venv, not this one's)."""
    return subprocess.run([python, '-c', 'import importlib.metadata as m; '
                           'print(m.version("ros-rclpy"))'], env=env, capture_output=True,
                          text=True, check=True).stdout.strip()


def startup_floor_s(python, env=None, trials=5):
    """Wall seconds of ``python -c 'import rclpy, numpy'`` (median of ``trials``; ``env``:
    :func:`distro_environment` for another venv's Python, default this one's)."""
    times = []
    for _ in range(trials):
        begin = time.perf_counter()
        subprocess.run([python, '-c', 'import rclpy, numpy'], env=env, check=True)
        times.append(time.perf_counter() - begin)
    return statistics.median(times)


def floors(python, env):
    if os.environ.get('BENCH_QUICK'):
        return cpu_floor_s(trials=1), startup_floor_s(python, env, trials=1)
    return cpu_floor_s(), startup_floor_s(python, env)


def run_suite(distro, env, log_path, pytest_args=''):
    """(exit status, wall s, [(passed, failed, pytest s) per stage]) of `make test`."""
    begin = time.perf_counter()
    with open(log_path, 'w') as log:
        # a session of its own: a stop of this script reaches make and pytest once, from here
        make = subprocess.Popen(['make', 'test', f'DISTRO={distro}',
                                 f'PYTEST_ARGS={pytest_args}'], cwd=REPO, env=env, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        try:
            status = make.wait()
        except signals.Stopped as stopped:
            stop_suite(make, stopped.signum)
            raise
    wall_s = time.perf_counter() - begin
    with open(log_path) as log:
        stages = [(count(m[1], 'passed'), count(m[1], 'failed') + count(m[1], 'error'),
                   float(m[2])) for m in SUMMARY.finditer(log.read())]
    return status, wall_s, stages


def stop_suite(make, signum):
    """Hand ``signum`` to `make test` and everything it started; kill what is left after
    STOP_BOUND_S (pytest tears its live graphs down first)."""
    try:
        os.killpg(make.pid, signum)
        make.wait(STOP_BOUND_S)
    except subprocess.TimeoutExpired:
        os.killpg(make.pid, signal.SIGKILL)
        make.wait()
    except ProcessLookupError:  # make had ended already
        make.wait()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--distro', default='jazzy', choices=('jazzy', 'kilted'))
    parser.add_argument('--log', default='suite_time.log', help='make test output')
    parser.add_argument('--pytest-args', default='', help='PYTEST_ARGS for both stages')
    args = parser.parse_args()
    venv = venv_dir(args.distro)
    python = os.path.join(REPO, venv, 'bin', 'python')
    if not os.access(python, os.X_OK):
        parser.error(f'--distro {args.distro}: no {venv} here; run make install '
                     f'DISTRO={args.distro} first')
    env = distro_environment()
    print(f'{machine(rclpy_version(python, env))}; {args.distro}; load {load_average()} '
          'at the start')
    before = floors(python, env)
    status, wall_s, stages = run_suite(args.distro, env, args.log, args.pytest_args)
    after = floors(python, env)
    print(f'load {load_average()} at the end; make test exit status {status}')
    cpu = statistics.mean((before[0], after[0]))
    startup = statistics.mean((before[1], after[1]))
    print(f'CPU floor {before[0]:.2f} s before, {after[0]:.2f} s after; start-up floor '
          f'{before[1]:.3f} s before, {after[1]:.3f} s after')
    if len(stages) != 2:
        print(f'make test printed {len(stages)} pytest summaries, not 2: see {args.log}')
        return status or 1
    for name, (passed, failed, seconds) in zip(('make check', 'live tier'), stages):
        print(f'{name}: {passed} passed, {failed} failed in {seconds:.1f} s = '
              f'{seconds / cpu:.1f} CPU floors = {seconds / startup:.0f} start-up floors')
    total = sum(seconds for _, _, seconds in stages)
    print(f'make test: {total:.1f} s of pytest ({wall_s:.1f} s wall) = {total / cpu:.1f} CPU '
          f'floors = {total / startup:.0f} start-up floors; target 480 s')
    return status


if __name__ == '__main__':
    run(main)
