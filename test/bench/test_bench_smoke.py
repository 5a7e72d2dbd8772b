"""The bench code runs end to end with tiny counts, so it cannot rot between bench runs.

Only that it completes and reports is asserted here, never a rate or a timing target
(those are printed by ``make bench``).
"""
import os
import pathlib
import re
import signal
import subprocess
import sys

import pytest
import yaml

BENCH = pathlib.Path(__file__).resolve().parents[2] / 'bench'
sys.path.insert(0, str(BENCH))
from harness.processes import group_members, wait_until  # noqa: E402

import bench_graph  # noqa: E402  (bench/ is not a package)
import suite_time as suite_time_script  # noqa: E402


def ring(*args):
    return subprocess.run([sys.executable, str(BENCH / 'relay_ring.py'), *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize('extra, what', [
    ([], '3 nodes, 3 processes'),
    (['--listeners', '1'], '3 nodes \\+ 1 off it, 4 processes'),
    (['--in-process', '--listeners', '1'], '3 nodes \\+ 1 off it, in one process')])
def test_relay_ring_completes_and_prints_a_rate(extra, what):
    run = ring('--ring', '3', '--seconds', '0.2', *extra)
    assert run.returncode == 0, run.stderr
    assert re.fullmatch(rf'relay ring of {what}: \d+ rounds/s, longest round [\d.]+ ms\n',
                        run.stdout)


def test_relay_ring_refuses_a_ring_of_one_in_one_line():
    run = ring('--ring', '1')
    assert run.returncode == 2
    assert 'Traceback' not in run.stderr
    assert run.stderr.strip().splitlines()[-1].endswith('--ring 1: a ring needs at least 2 nodes')


def test_params_file_sets_the_rate_of_every_node_and_the_mode(tmp_path):
    document = yaml.safe_load(open(bench_graph.params_file(750.0, False, tmp_path)))
    assert {'/**', 'sim_node', 'sensor_acquisition', 'tip_laser', 'ppf_controller',
            'actuator_driver'} <= set(document)
    assert all(s['ros__parameters']['sample_rate_hz'] == 750.0 for s in document.values())
    assert document['sim_node']['ros__parameters']['lockstep'] is False
    lockstep = yaml.safe_load(open(bench_graph.params_file(750.0, True, tmp_path)))
    assert lockstep['sim_node']['ros__parameters']['lockstep'] is True


@pytest.mark.parametrize('lockstep', [False, True])
def test_graph_run_reports_the_samples_of_the_rate_asked(lockstep):
    run = bench_graph.graph_run(250.0, lockstep, True, 0.2)
    assert run.samples == 50  # 0.2 s at 250 Hz: the rate reached sim_node
    assert run.wall_s > 0 and 0 <= run.misses <= run.samples


def test_fixed_work_runs_its_samples():
    run, p50_s, p99_s = bench_graph.fixed_work(1000.0, 0.01)
    assert run.samples == 10 and 0 <= run.misses <= 10
    assert 0 < p50_s <= p99_s


def test_sweep_ends_a_column_at_its_first_rate_behind_the_clock():
    def behind_from(limit_hz):  # keeps pace below limit_hz, then falls behind
        return lambda rate_hz: bench_graph.Run(
            rate_hz, 1000, 0, 1000 / rate_hz * (1 if rate_hz < limit_hz else 2))
    runs = bench_graph.sweep({'graph': (behind_from(1000), (250.0, 500.0, 1000.0, 2000.0)),
                              'floor': (behind_from(1e9), (500.0, 2000.0, 4000.0))})
    assert [r.rate_hz for r in runs['graph']] == [250.0, 500.0, 1000.0]
    assert [r.rate_hz for r in runs['floor']] == [500.0, 2000.0, 4000.0]
    assert bench_graph.highest_sustained(runs['graph']) == 500.0
    assert bench_graph.highest_sustained(runs['floor']) == 4000.0


def test_sweep_runs_every_column_at_a_rate_before_the_next_rate():
    order = []

    def run_at(label):
        def run(rate_hz):
            order.append((rate_hz, label))
            return bench_graph.Run(rate_hz, 1000, 0, 1000 / rate_hz)
        return run
    bench_graph.sweep({'a': (run_at('a'), (250.0, 500.0)), 'b': (run_at('b'), (250.0, 500.0))})
    assert order == [(250.0, 'a'), (250.0, 'b'), (500.0, 'a'), (500.0, 'b')]


def test_highest_sustained_is_the_highest_rate_under_the_miss_limit():
    runs = [bench_graph.Run(250.0, 1000, 5, 4.0), bench_graph.Run(500.0, 1000, 0, 2.0),
            bench_graph.Run(1000.0, 1000, 1, 1.0)]  # 0.5 %, 0, 0.1 % (not under it)
    assert bench_graph.highest_sustained(runs) == 500.0
    assert bench_graph.highest_sustained(runs[:1]) is None


def test_sweep_keeps_a_columns_runs_when_a_run_fails(capsys):
    def run_at(rate_hz):
        if rate_hz > 500:
            raise RuntimeError('sim_node exited with 1')
        return bench_graph.Run(rate_hz, 1000, 0, 1000 / rate_hz)
    runs = bench_graph.sweep({'graph': (run_at, (250.0, 500.0, 1000.0, 2000.0))})
    assert [r.rate_hz for r in runs['graph']] == [250.0, 500.0]
    assert 'graph at 1000 Hz failed, its sweep ends: sim_node exited with 1' in \
        capsys.readouterr().out


def test_mode_flags_follow_what_graph_up_offers(monkeypatch):
    monkeypatch.setattr(bench_graph, 'graph_up_options', lambda: {'--config', '--realtime'})
    assert bench_graph.mode_flags(False) == ['--realtime']
    assert bench_graph.mode_flags(True) == []  # lockstep is then the default
    monkeypatch.setattr(bench_graph, 'graph_up_options', lambda: {'--config', '--lockstep'})
    assert bench_graph.mode_flags(True) == ['--lockstep']
    assert bench_graph.mode_flags(False) == []


REPO = BENCH.parent


def other_distro():
    """The distro of the other venv, where it is installed (run from this venv's Python,
    suite_time's Pythons of that venv inherited this one's ROS library path, and failed);
    else this venv's own."""
    mine = 'kilted' if sys.prefix.endswith('-kilted') else 'jazzy'
    other = 'jazzy' if mine == 'kilted' else 'kilted'
    return other if (REPO / suite_time_script.venv_dir(other) / '.installed').exists() else mine


def suite_time(distro, *args):
    """suite_time's smoke run: each floor measured once (BENCH_QUICK=1)."""
    return subprocess.run([sys.executable, str(BENCH / 'suite_time.py'), '--distro', distro,
                           *args], capture_output=True, text=True, timeout=600,
                          env={**os.environ, 'BENCH_QUICK': '1'})


def test_suite_time_runs_both_stages_of_make_test_and_gives_them_in_floors(tmp_path):
    # one fast file: the live stage then selects nothing, as make test allows
    distro = other_distro()
    run = suite_time(distro, '--log', str(tmp_path / 'make.log'),
                     '--pytest-args', 'test/shearpiezo_ros/test_claims.py')
    assert run.returncode == 0, run.stdout + run.stderr
    python = REPO / suite_time_script.venv_dir(distro) / 'bin' / 'python'
    version = subprocess.run([str(python), '-c',
                              'import importlib.metadata as m; print(m.version("ros-rclpy"))'],
                             capture_output=True, text=True).stdout.strip()
    assert f'rclpy {version}; {distro};' in run.stdout, run.stdout  # that venv's, named
    assert re.search(r'CPU floor [\d.]+ s before, [\d.]+ s after; start-up floor [\d.]+ s '
                     r'before, [\d.]+ s after', run.stdout), run.stdout
    assert re.search(r'make check: 3 passed, 0 failed in [\d.]+ s = [\d.]+ CPU floors',
                     run.stdout), run.stdout
    assert re.search(r'make test: [\d.]+ s of pytest .* target 480 s', run.stdout), run.stdout


# A test for suite_time's make stage that holds it there: it says it runs (with its process
# group, make's), then waits for a signal (the Ctrl-C that the test sends).
HOLDING_TEST = '''import os, pathlib, signal
def test_holds():
    pathlib.Path({started!r}).write_text(str(os.getpgid(0)))
    while True:
        signal.pause()
'''


def interrupted(run, condition, what):
    """(exit status, stderr) of ``run`` given SIGINT (Ctrl-C) once ``condition()`` holds."""
    wait_until(condition, 120, what=what)
    os.killpg(run.pid, signal.SIGINT)
    _, err = run.communicate(timeout=120)
    return run.returncode, err


@pytest.mark.parametrize('stage', ['floors', 'make test'])
def test_suite_time_stops_on_ctrl_c_in_one_line_with_make_test_and_its_processes(
        tmp_path, stage):
    started = tmp_path / 'started'
    holding = tmp_path / 'test_holding.py'
    holding.write_text(HOLDING_TEST.format(started=str(started)))
    out = tmp_path / 'out'
    with open(out, 'w') as stdout:
        run = subprocess.Popen([sys.executable, str(BENCH / 'suite_time.py'), '--log',
                                str(tmp_path / 'make.log'), '--pytest-args', str(holding)],
                               stdout=stdout, stderr=subprocess.PIPE, text=True,
                               start_new_session=True, env={
                                   **os.environ, 'PYTHONUNBUFFERED': '1',
                                   # the floors stage at its full length, to be stopped in
                                   **({} if stage == 'floors' else {'BENCH_QUICK': '1'})})
    if stage == 'floors':  # its header is printed, then the floors are measured
        status, err = interrupted(run, lambda: 'at the start' in out.read_text(),
                                  'the header of suite_time')
    else:
        status, err = interrupted(run, lambda: started.exists() and started.read_text(),
                                  'a test of the make stage running')
        make_group = int(started.read_text())
        assert make_group != run.pid  # make had a session of its own, so it got SIGINT from
        assert group_members(make_group) == []  # suite_time, and nothing of it is left
        assert 'Interrupt' in (tmp_path / 'make.log').read_text()
    assert (status, err) == (128 + signal.SIGINT, 'suite_time.py: interrupted\n')


def test_suite_time_refuses_a_distro_without_its_venv_in_one_line():
    run = subprocess.run([sys.executable, str(BENCH / 'suite_time.py'), '--distro', 'nosuch'],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and 'Traceback' not in run.stderr
    assert "invalid choice: 'nosuch'" in run.stderr.strip().splitlines()[-1]


def test_bench_discovery_times_both_settings_beside_the_floor():
    run = subprocess.run([sys.executable, str(BENCH / 'bench_discovery.py'), '--calls', '1',
                          '--runs', '1'], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    for setting in ('package profile', 'Fast DDS defaults'):
        assert re.search(rf'^{setting}: param get median [\d.]+ s, max [\d.]+ s \(1 runs\) = '
                         r'[\d.]+ start-up floors; graph up exit after finished: median',
                         run.stdout, re.M), run.stdout
    assert re.search(r'^start-up floor [\d.]+ s', run.stdout, re.M), run.stdout
