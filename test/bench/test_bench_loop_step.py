"""bench/bench_loop_step.py runs end to end with tiny counts and reports every part; no
timing is asserted (``make bench`` prints them)."""
import json
import pathlib
import subprocess
import sys

import pytest

BENCH = pathlib.Path(__file__).resolve().parents[2] / 'bench' / 'bench_loop_step.py'
PARTS = {'backend.read', 'backend.write+settle', 'acquisition', 'laser', 'ppf', 'ticker+safety'}


def bench(*args):
    return subprocess.run([sys.executable, str(BENCH), *args], capture_output=True, text=True,
                          timeout=300)


def test_the_loop_bench_reports_each_part_the_step_and_the_floor_as_json():
    run = bench('--samples', '50', '--repeat', '1', '--json')
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert set(result['parts_us']) == PARTS
    assert all(us > 0 for us in result['parts_us'].values())
    assert result['step_us'] > 0 and result['floor_us'] > 0 and result['to_write_us'] > 0
    assert result['sum_of_parts_us'] == pytest.approx(sum(result['parts_us'].values()))


def test_the_loop_bench_prints_a_table():
    run = bench('--samples', '50', '--repeat', '1')
    assert run.returncode == 0, run.stderr
    assert {line.split()[0] for line in run.stdout.splitlines()} >= PARTS | {'RigLoop.step'}


@pytest.mark.parametrize('flag', ['--samples', '--repeat'])
def test_the_loop_bench_refuses_a_count_below_one_in_one_line(flag):
    run = bench(flag, '0')
    assert run.returncode == 2
    assert 'Traceback' not in run.stderr
    assert run.stderr.strip().splitlines()[-1].endswith('--samples and --repeat must be >= 1')
