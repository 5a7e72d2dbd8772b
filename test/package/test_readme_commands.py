"""Every command the README shows runs as written, from the installed executables.

The README's ``sh`` blocks are the source. Each command line in them (continuations joined,
comments dropped) must have an entry in ``COMMANDS`` below, and every entry must still be in
the README, so an example cannot change or appear without a test running it. Each entry is
run as typed, by bash, in a scratch directory with the venv's bin/ first on PATH (what
``source .venv/bin/activate`` gives), and a bad-input variant of it must fail with one line
on stderr and a non-zero exit, never a traceback.

A long experiment runs with its own options for a shorter run (``shorter``: the same code
path, fewer simulated seconds); the paper's sweep (``experiment identify --loop
--sample-rate 10000``) and ``make demo`` (test/system/test_demo.py) run exactly as written.

Commands that need the graph run against the graph that the README's own ``shearpiezo graph
up`` line starts, in the order the README lists them. A few commands cannot run inside the
suite (``make test`` is the suite); their entries name what covers them instead.
"""
import os
import pathlib
import re
import signal
import subprocess
import time

import pytest

from harness.commands import run_as_typed, user_environment
from harness.graph import STOP_BOUND_S
from harness.processes import wait_until
from shearpiezo_ros.param_client import ParameterClient, ParameterError
from shearpiezo_ros.params_files import NODE_NAMES

REPO = pathlib.Path(__file__).resolve().parents[2]


def readme_commands(text=None):
    """The command lines of the README's sh blocks, in order."""
    text = (REPO / 'README.md').read_text() if text is None else text
    commands = []
    for block in re.findall(r'```sh\n(.*?)```', text, flags=re.S):
        joined = re.sub(r'\\\n\s*', ' ', block)
        for line in joined.splitlines():
            command = re.sub(r'(^|\s)#.*$', '', line).strip()
            if command and not command.startswith(('source ', 'export ')):
                commands.append(re.sub(r'\s+', ' ', command))
    return commands


class Run:
    """Run as typed (then ``shorter``, the command's own options for a shorter run); expect
    ``exit`` and, for the ``bad`` variant, one line and non-zero."""

    def __init__(self, bad, exit=0, timeout=600, files=(), shorter=''):
        self.bad, self.exit, self.timeout, self.files = bad, exit, timeout, files
        self.shorter = shorter


class WithGraph(Run):
    """Run while the README's ``graph up`` runs; ``expect_out``: a regex for stdout."""

    def __init__(self, bad, exit=0, expect_out=None):
        super().__init__(bad, exit, timeout=180)
        self.expect_out = expect_out


class Background:
    """Long-running: started, seen working, stopped by SIGINT with exit 0 within STOP_BOUND_S
    (``in_session``: by the README's tuning session, which runs it for its other shell)."""

    def __init__(self, bad, ready, in_session=False):
        self.bad, self.ready, self.in_session = bad, ready, in_session


class Elsewhere:
    """Cannot run inside the suite; ``covered_by`` names what runs it."""

    def __init__(self, covered_by):
        self.covered_by = covered_by


def graph_ready(env, cwd):
    """Every node of the graph answers a parameter call, so each is built and spinning:
    `graph up`'s start-up, in which a Ctrl-C is an interrupted start (status 130), is over.
    (sim_node alone answering is not that: on a loaded machine another node was still
    being built.) Asked by the test process's probe node: five `shearpiezo param get`
    processes took 3 CPU s and seconds in which the graph kept both cores busy."""
    from harness import probe
    try:
        for name in NODE_NAMES:
            with ParameterClient(f'/{name}', timeout_s=5.0, node=probe.node()) as client:
                client.get('sample_rate_hz')
    except ParameterError:
        return False
    return True


def view_ready(env, cwd):
    """`shearpiezo view` answers a Foxglove client on its default port."""
    from harness.foxglove_client import serving
    return serving('ws://127.0.0.1:8765')


BAG = 'test/data/ppf_gain_step'
COMMANDS = {
    'make demo': Elsewhere('test/system/test_demo.py::make demo'),
    'make test': Elsewhere('.ci/run::make test'),
    'make check': Elsewhere('Makefile::test: check'),  # .ci/run's make test runs it first
    'shearpiezo graph up': Background('shearpiezo graph up --duration -1', graph_ready,
                                      in_session=True),
    'shearpiezo param list /ppf_controller': WithGraph(
        'shearpiezo param list /no_such_node --timeout 1', expect_out=r'(?m)^  gain$'),
    'shearpiezo param get /ppf_controller gain': WithGraph(
        'shearpiezo param get /ppf_controller gain --timeout 0',
        expect_out=r'^Double value is: 0\.3$'),
    'shearpiezo param set /ppf_controller enabled true': WithGraph(
        'shearpiezo param set /ppf_controller enabled', expect_out='Set parameter successful'),
    'shearpiezo param set /ppf_controller gain 0.5': WithGraph(
        "shearpiezo param set '/ppf controller' gain 0.5",
        expect_out='Set parameter successful'),
    'shearpiezo param set /ppf_controller gain 1.2': WithGraph(
        'shearpiezo param set /ppf_controller gain 1.2 --timeout 1', exit=1),
    'shearpiezo param set /ppf_controller frequency_hz 0': WithGraph(
        'shearpiezo param set /ppf_controller frequency_hz 0 1',
        expect_out='Set parameter successful'),
    'shearpiezo param get /ppf_controller frequency_hz': WithGraph(
        'shearpiezo param get /no_such_node frequency_hz --timeout 1',
        expect_out=r'^Double value is: 29\.49'),
    'shearpiezo view': Background('shearpiezo view --port 70000', view_ready),
    'shearpiezo graph up --composed --duration 5': Run(
        'shearpiezo graph up --composed --duration nan'),
    'shearpiezo graph up --realtime': Background(
        'shearpiezo graph up --realtime --lockstep', graph_ready),
    'shearpiezo rig loop --duration 2 --record runs/loop': Run(
        'shearpiezo rig loop --duration 2 --rate-hz 0', files=('runs/loop/metadata.yaml',)),
    'shearpiezo rig loop --rate-hz 2000 --duration 1 --as-fast-as-possible --json': Run(
        'shearpiezo rig loop --rate-hz 2000 --duration 1 --cpus x'),
    'shearpiezo bag replay runs/loop': Run('shearpiezo bag replay runs/no_such_bag'),
    f'shearpiezo bag info {BAG}': Run('shearpiezo bag info no_such_bag'),
    f'shearpiezo bag replay {BAG}': Run('shearpiezo bag replay config'),
    f'shearpiezo bag export {BAG} -o run.npz --topics /sensor/voltage /laser/tip_displacement':
        Run(f'shearpiezo bag export {BAG} -o run.npz --topics /no/such/topic',
            files=('run.npz',)),
    f'shearpiezo bag plot {BAG} -o run.png': Run(
        f'shearpiezo bag plot {BAG} -o no_such_dir/run.png', files=('run.png',)),
    f'shearpiezo bag play {BAG} --rate 4 --topics /sensor/voltage /laser/tip_displacement':
        Run(f'shearpiezo bag play {BAG} --topics /no/such/topic'),
    'shearpiezo bag record -o runs/today --duration 2': WithGraph(
        f'shearpiezo bag record -o {BAG} --duration 2'),
    'shearpiezo bag record -o runs/h --storage sqlite3 --metadata-version 8 --duration 1 '
    '/sensor/voltage /controller/actuator_command': WithGraph(
        'shearpiezo bag record -o runs/h --storage zip'),
    'shearpiezo model modes --json --plot plots': Run(
        'shearpiezo model modes --n-modes 0', files=('plots',)),
    'shearpiezo model shear-strain': Run('shearpiezo model shear-strain --reference-mode 99'),
    'shearpiezo model emcc --positions 40 --workers 2': Run(
        'shearpiezo model emcc --positions 0'),
    'shearpiezo model frf': Run('shearpiezo model frf --fmin -5'),
    'shearpiezo model calibrate --config config/beam.yaml --set '
    'stack.actuator_glue_stiffness_factor=0.1 --set stack.sensor_glue_stiffness_factor=0.005 '
    '--zeta 0.11,0.02 --output my_beam.yaml': Run(
        'shearpiezo model calibrate --config config --output my_beam.yaml',
        files=('my_beam.yaml',)),
    'shearpiezo model reduce --config my_beam.yaml --n-modes 5': Run(
        'shearpiezo model reduce --config my_beam.yaml --n-modes 0',
        files=('beam_model.npz',)),
    'shearpiezo experiment identify --model-only': Run(
        'shearpiezo experiment identify --model-only --zeta1 -1',
        files=('out/identify/summary.json',)),
    'shearpiezo experiment identify': Run(
        'shearpiezo experiment identify --sample-rate 0', files=('out/identify/summary.json',),
        shorter='--period 1'),
    'shearpiezo experiment identify --loop --sample-rate 10000': Run(
        'shearpiezo experiment identify --loop --sample-rate 1e6',
        files=('out/identify/summary.json',)),
    'shearpiezo experiment identify --loop --real-time --sample-rate 10000': Run(
        'shearpiezo experiment identify --real-time --sample-rate 10000',
        files=('out/identify/summary.json',), shorter='--period 1'),
    'shearpiezo experiment time-response --gain 0.3 --zeta1 0.11 --amplitude 1 --loop': Run(
        'shearpiezo experiment time-response --gain 1.5 --loop',
        files=('out/time-response/summary.json',), shorter='--switch-at 2 --duration 4'),
    'shearpiezo experiment gains --gains 0.3 --zeta1 0.11 --period 1 --loop': Run(
        'shearpiezo experiment gains --gains 0.3,2 --loop', files=('out/gains/summary.json',)),
    'shearpiezo experiment tune --zeta1 0.11 --loop': Run(
        'shearpiezo experiment tune --zeta1 1 --loop', files=('out/tune/summary.json',),
        shorter='--period 1'),
    'make bench': Elsewhere('test/bench/test_bench_smoke.py::bench_graph'),
    'BENCH_QUICK=1 make bench': Elsewhere('test/bench/test_bench_smoke.py::bench_graph'),
}


@pytest.fixture(scope='module')
def scratch(tmp_path_factory):
    """Where a user types the README's commands: the repository's config/ and test/data/
    at hand, the outputs in a directory of their own, shared in README order."""
    directory = tmp_path_factory.mktemp('readme')
    (directory / 'config').symlink_to(REPO / 'config')
    (directory / 'test').mkdir()
    (directory / 'test' / 'data').symlink_to(REPO / 'test' / 'data')
    return directory


def assert_one_line_error(result, command):
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode != 0, f'{command!r} was accepted:\n{result.stdout}'
    assert 'Traceback' not in result.stderr, f'{command!r}:\n{result.stderr}'
    assert len(lines) == 1, f'{command!r} gave {len(lines)} lines:\n{result.stderr}'


def test_every_readme_command_has_a_test_and_every_test_a_command():
    shown = readme_commands()
    missing = [c for c in shown if c not in COMMANDS]
    stale = [c for c in COMMANDS if c not in shown]
    assert not missing, f'README commands no test runs: {missing}'
    assert not stale, f'tests of commands the README no longer shows: {stale}'


def test_the_readme_parser_joins_continuations_and_drops_comments():
    text = ('```sh\nsource .venv/bin/activate\nexport A=1\nfoo --x 1 \\\n    --y 2   # why\n'
            '# a comment\nbar\n```\n```python\nnot_a_command\n```\n')
    assert readme_commands(text) == ['foo --x 1 --y 2', 'bar']


PLAIN = [c for c, spec in COMMANDS.items() if type(spec) is Run]


@pytest.mark.parametrize('command', PLAIN)
def test_readme_command_runs_as_written(command, scratch):
    spec, env = COMMANDS[command], user_environment()
    result = run_as_typed(f'{command} {spec.shorter}'.strip(), scratch, env, spec.timeout)
    assert result.returncode == spec.exit, f'{command!r}:\n{result.stdout}\n{result.stderr}'
    assert 'Traceback' not in result.stderr, result.stderr
    for name in spec.files:
        assert (scratch / name).exists(), f'{command!r} did not write {name}'


@pytest.mark.parametrize('command', [c for c, s in COMMANDS.items()
                                     if not isinstance(s, Elsewhere)])
def test_readme_command_with_bad_input_gives_one_line(command, scratch):
    bad = COMMANDS[command].bad
    result = run_as_typed(bad, scratch, user_environment(), 120)
    assert_one_line_error(result, bad)


@pytest.mark.parametrize('command', [c for c, s in COMMANDS.items()
                                     if isinstance(s, Elsewhere)])
def test_readme_command_covered_elsewhere_exists(command):
    """The named cover (a test file or CI's script) exists and mentions the command."""
    path, _, needle = COMMANDS[command].covered_by.partition('::')
    assert needle in (REPO / path).read_text(), COMMANDS[command].covered_by


def start(command, cwd, env):
    return subprocess.Popen(['bash', '-c', f'exec {command}'], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def stop_within(proc, seconds):
    """SIGINT ``proc``; the exit code and the seconds it took (SIGKILL after ``seconds``)."""
    started = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(seconds)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return None, seconds
    return proc.returncode, time.monotonic() - started


def descendants_alive(pid):
    """PIDs of processes whose session is ``pid`` (the command's children)."""
    alive = []
    for stat in pathlib.Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == pid and fields[0] != 'Z':  # field 6 of stat: the session
            alive.append(int(stat.parent.name))
    return alive


@pytest.mark.parametrize('command', [c for c, s in COMMANDS.items()
                                     if isinstance(s, Background) and not s.in_session])
def test_readme_background_command_stops_on_ctrl_c(command, scratch):
    spec, env = COMMANDS[command], user_environment()
    proc = start(command, scratch, env)
    try:
        wait_working(proc, command, spec, scratch, env)
        assert_stops_on_ctrl_c(proc, command)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


def wait_working(proc, command, spec, scratch, env):
    wait_until(lambda: spec.ready(env, scratch) or proc.poll() is not None, 120,
               interval=0.5, what=f'{command!r} working')
    assert proc.poll() is None, proc.communicate()


def assert_stops_on_ctrl_c(proc, command):
    """A SIGINT ends ``proc`` with exit 0 within STOP_BOUND_S, and its children with it."""
    code, _ = stop_within(proc, STOP_BOUND_S)
    assert code == 0, f'{command!r} exit {code} after SIGINT: {proc.communicate()}'
    wait_until(lambda: not descendants_alive(proc.pid), 2.0, what='its children gone')


def test_readme_graph_session_as_written(scratch):
    """The README's tuning session: `graph up`, then each command of the other shell, then
    Ctrl-C on `graph up`: its Background test, here, where the graph is up anyway."""
    env, graph_up = user_environment(), 'shearpiezo graph up'
    proc = start(graph_up, scratch, env)
    try:
        wait_working(proc, graph_up, COMMANDS[graph_up], scratch, env)
        for command, spec in COMMANDS.items():
            if not isinstance(spec, WithGraph):
                continue
            result = run_as_typed(command, scratch, env, spec.timeout)
            assert result.returncode == spec.exit, (command, result.stdout, result.stderr)
            assert 'Traceback' not in result.stderr, result.stderr
            if spec.exit:
                assert_one_line_error(result, command)
            if spec.expect_out:
                assert re.search(spec.expect_out, result.stdout), (command, result.stdout)
        assert_stops_on_ctrl_c(proc, graph_up)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)

