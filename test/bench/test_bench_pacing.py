"""bench_pacing.py and bench_gil.py run end to end with tiny durations and report every
run; no timing is asserted (``make bench`` prints the figures)."""
import json
import pathlib
import subprocess
import sys

import pytest

BENCH = pathlib.Path(__file__).resolve().parents[2] / 'bench'
sys.path.insert(0, str(BENCH))

import bench_pacing  # noqa: E402  (bench/ is not a package)


def bench(script, *args, timeout=300):
    return subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True,
                          text=True, timeout=timeout)


def test_run_loop_runs_the_periods_of_its_duration_and_reports_them():
    run = bench_pacing.run_loop(5000.0, 0.02, bench_pacing.calibrate_work(5.0), spin_us=10)
    assert run['periods'] == 100 and 0 <= run['misses'] <= 100
    assert run['wake_lateness_us']['p50'] <= run['wake_lateness_us']['max']
    assert run['cpu_process'] > 0 and run['pace'] > 0
    assert run['scheduling']['policy'] == 'SCHED_OTHER'  # nothing asked, nothing changed


def test_bench_pacing_reports_every_variant_and_rate_as_json():
    done = bench('bench_pacing.py', '--duration', '0.01', '--json')
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert [(run['sleeper'], run['spin_us']) for run in report['variants']] == [
        (label, spin) for spin in bench_pacing.SPINS_US for label, _, _ in bench_pacing.SLEEPERS]
    assert [(run['rate_hz'], run['work_us']) for run in report['rates']] == [
        (rate, work) for rate in bench_pacing.RATES_HZ for work in (0.0, 30.0)]
    assert all(run['periods'] == round(run.get('rate_hz', 10_000.0) * 0.01)
               for run in report['variants'] + report['rates'])


def test_bench_pacing_prints_its_tables():
    done = bench('bench_pacing.py', '--duration', '0.01')
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith('machine: ') and lines[-1].startswith('load average at end: ')
    assert sum(line.startswith('  clock_nanosleep, slack 1 ns') for line in lines) == len(
        bench_pacing.SPINS_US)


@pytest.mark.parametrize('script', ['bench_pacing.py', 'bench_gil.py'])
@pytest.mark.parametrize('args, message', [
    (['--duration', '0'], '--duration 0: must be > 0 s'),
    (['--fifo', '0'], '--fifo 0: a SCHED_FIFO priority is 1..99')])
def test_bad_arguments_are_one_line_and_exit_2(script, args, message):
    done = bench(script, *args)
    assert done.returncode == 2 and 'Traceback' not in done.stderr
    assert done.stderr.strip().splitlines()[-1].endswith(message)


def test_bench_gil_runs_each_part_with_the_storm_on():
    done = bench('bench_gil.py', '--duration', '0.3', '--json')
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    labels = [label for label, _ in report['runs']]
    assert [label[:3] for label in labels] == ['(a)', '(b)', '(b)', '(b)', '(c)', '(a)']
    for label, result in report['runs']:
        assert result['loop']['periods'] == 3000, label
    for label, result in report['runs'][1:5]:
        assert result['storm']['answered'] >= 1, label  # the loop ran during the storm
        assert result['node']['ticks'] > 0, label
    assert report['runs'][4][1]['node']['sets'] >= 1  # (c): the node counts its whole life
