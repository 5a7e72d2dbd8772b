"""``shearpiezo graph up``: the five rig nodes without ``ros2 launch`` (not on PyPI).

Separate processes run the installed executables exactly as ``ros2 run`` would; with
``--composed`` all nodes share one process and one executor. Ctrl-C (SIGINT), SIGTERM and
SIGHUP stop everything cleanly (a node is killed only past its own teardown bound); the nodes
die with ``graph up`` however it dies (the parent-death signal); a second graph on the same
ROS domain is refused.
"""
import argparse
import math
import os
import signal
import subprocess
import sys
import time

from shearpiezo_ros import claims, params_files, paths, signals
from shearpiezo_ros.cli import discovery_check
from shearpiezo_ros.params_files import NODE_NAMES

# SIGTERM -> the clean exit of every node, then SIGKILL. A node ends a teardown that hangs
# itself, saying where (signals.TEARDOWN_BOUND_S): a SIGKILL before that would only cut
# short a node that a loaded machine made slow (seen: 1.5 s, at load 8.5 on two cores).
STOP_TIMEOUT_S = signals.TEARDOWN_BOUND_S + 1.0
PROG = 'shearpiezo graph'


def register(subparsers):
    parser = subparsers.add_parser('graph', help='run the node graph')
    verbs = parser.add_subparsers(dest='verb', required=True)
    up = verbs.add_parser('up', help='start sim_node and the four rig nodes')
    up.add_argument('--config', default=None,
                    help='ROS parameter file (default: the package\'s config/sim_rig.yaml)')
    up.add_argument('--duration', type=duration_s, default=0.0,
                    help='simulated time to run [s], 0 = until Ctrl-C (default %(default)g)')
    timing = up.add_mutually_exclusive_group()
    timing.add_argument('--lockstep', action='store_true',
                        help='sim_node waits for each answer: deterministic, as fast as '
                             'possible (what the simulated rig\'s config does by default)')
    timing.add_argument('--realtime', action='store_true',
                        help='sim_node steps on a 2 kHz wall-clock timer (needs more CPU '
                             'than a 2-core machine has for five processes)')
    up.add_argument('--composed', action='store_true',
                    help='all nodes in one process on one executor')
    up.add_argument('--discovery-wait', type=duration_s, default=discovery_check.WAIT_S,
                    metavar='S', help='how long to look on DDS for rig nodes of another '
                    'machine before starting (default %(default)g s; nodes on this machine '
                    'are seen at once)')
    up.add_argument('--no-strict', dest='strict', action='store_false',
                    help='warn about params-file entries no node uses, instead of refusing')
    up.set_defaults(func=run_up)


def duration_s(text):
    """argparse type: a finite number of seconds >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f'must be finite and >= 0 s, got {text}')
    return value


def sim_overrides(args):
    """Parameters of sim_node that the command line sets."""
    overrides = {'duration_s': float(args.duration)}
    if args.lockstep or args.realtime:
        overrides['lockstep'] = bool(args.lockstep)
    return overrides


def run_up(args):
    config = args.config or str(paths.config_path('sim_rig.yaml'))
    if not os.path.isfile(config):
        raise FileNotFoundError(f'--config {config}: no such file')
    signals.prepare_dds()
    check_sections(config, args.strict)
    params_files.check_sample_rates([config])
    with claims.claim_domain() as claim:
        refuse_beside(claims.nodes_running(NODE_NAMES))  # on this machine: known at once
        check = DiscoveryCheck(args.discovery_wait)
        try:
            if args.composed:
                return run_composed(config, sim_overrides(args), args.strict, check)
            return run_processes(config, sim_overrides(args), args.strict, claim.fileno(),
                                 check)
        finally:
            check.stop()


def check_sections(config, strict):
    """Refuse (strict) or warn about node sections of ``config`` that name no rig node;
    each node checks its own section's entries when it starts."""
    found = params_files.problems([config], {})
    if strict and found:
        raise ValueError(f'{found[0]}; fix the file, or use --no-strict')
    for line in found:
        print(f'{PROG}: warning: {line}', file=sys.stderr)


def refuse_beside(running):
    """Raise ValueError if rig nodes of these names run on the domain."""
    if running:
        raise ValueError(f"rig nodes are already running on ROS_DOMAIN_ID {claims.domain_id()} "
                         f"({', '.join(sorted(running))}); stop them first, or set "
                         f'another ROS_DOMAIN_ID')


class DiscoveryCheck:
    """Looks on DDS (``discovery_check``, a process of its own) for rig nodes started some
    other way, while the nodes of this graph import and build."""

    def __init__(self, wait_s):
        env = {**os.environ, signals.GRAPH_PID_ENV: str(os.getpid())}
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'shearpiezo_ros.cli.discovery_check', repr(wait_s)], env=env,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)

    def result(self, stop=()):
        """Wait for the look (or a stop signal in ``stop``); raise ValueError if rig nodes
        are there, or if the look could not start (rcl's reason)."""
        while self.proc.poll() is None and not stop:
            time.sleep(0.02)
        if stop:
            _signal_group(self.proc, signal.SIGTERM)  # stop() waits, after the nodes'
            return
        out, err = self.proc.communicate()
        if self.proc.returncode != 0:
            lines = (err.strip() or out.strip()).splitlines()  # Fast DDS says why on stdout
            raise ValueError(lines[-1] if lines else
                             f'the look for other rig nodes ended with {self.proc.returncode}')
        refuse_beside([name for name in out.split() if name in NODE_NAMES])  # DDS logs there

    def stop(self):
        """End the look if a stop cut it short (SIGTERM, then SIGKILL past STOP_TIMEOUT_S)."""
        if self.proc.poll() is None:
            stop_all({'the discovery check': self.proc})
        self.proc.communicate()


def executable(name):
    """The path ``ros2 run shearpiezo_ros <name>`` would run, else the venv's script."""
    try:
        from ament_index_python.packages import get_package_prefix
        candidate = os.path.join(get_package_prefix('shearpiezo_ros'), 'lib', 'shearpiezo_ros',
                                 name)
        if os.access(candidate, os.X_OK):
            return candidate
    except (ImportError, LookupError, ValueError, OSError):  # no ament index here
        pass
    return os.path.join(os.path.dirname(sys.executable), name)


def overrides_fd(overrides):
    """sim_node's overrides as a params file in memory (a memfd, not a file on disk: it
    cannot be left behind however ``graph up`` ends). The nodes read it at
    /proc/self/fd/<fd>."""
    fd = os.memfd_create('shearpiezo_overrides')
    os.write(fd, params_files.dump({'sim_node': overrides}).encode())
    return fd


def node_command(name, config, strict, override_fd):
    command = [executable(name), *(['--strict'] if strict else []),
               '--ros-args', '--params-file', config]
    if name == 'sim_node':
        command += ['--params-file', f'/proc/self/fd/{override_fd}']
    return command


def run_processes(config, overrides, strict, claim_fd, check):
    """Start the nodes (they wait on the go pipe while ``check`` looks for another graph),
    then wait until a stop signal or until one exits, and stop all. Start-up lasts until
    every node has said on the started pipe that it is built: a stop signal before that
    raises signals.Stopped, as in the composed graph."""
    override_fd = overrides_fd(overrides)
    go_read, go_write = os.pipe()
    started_read, started_write = os.pipe()
    os.set_blocking(started_read, False)
    env = {**os.environ, signals.GRAPH_PID_ENV: str(os.getpid()),
           signals.GO_FD_ENV: str(go_read), signals.STARTED_FD_ENV: str(started_write)}
    procs, stop, ended, started = {}, [], {}, 0
    previous = signals.install(lambda signum, _: stop.append(signum))
    try:
        for name in NODE_NAMES:
            if not stop:
                procs[name] = subprocess.Popen(
                    node_command(name, config, strict, override_fd), env=env,
                    pass_fds=(override_fd, claim_fd, go_read, started_write),
                    start_new_session=True)
        os.close(go_read)
        os.close(started_write)
        check.result(stop)
        if not stop:
            os.write(go_write, b'1' * len(procs))
        while not stop and all(p.poll() is None for p in procs.values()):
            started += _bytes_waiting(started_read)
            time.sleep(0.02)
        started += _bytes_waiting(started_read)
        ended = {name: p.returncode for name, p in procs.items() if p.returncode is not None}
    finally:
        os.close(go_write)  # a node still waiting for "start" exits now
        killed = stop_all(procs)
        signals.restore(previous)
        os.close(override_fd)
        os.close(started_read)
    starting = started < len(NODE_NAMES)
    if stop and starting:
        raise signals.Stopped(stop[0])
    return report(ended if not stop else {}, killed, starting)


def _bytes_waiting(fd):
    """How many bytes the non-blocking pipe ``fd`` holds now (read and dropped)."""
    try:
        return len(os.read(fd, 64))
    except BlockingIOError:
        return 0


def stop_all(procs, timeout_s=STOP_TIMEOUT_S):
    """SIGTERM every node's process group; SIGKILL what is left after ``timeout_s``.
    Returns the names of the nodes that had to be killed."""
    running = {name: p for name, p in procs.items() if p.poll() is None}
    for proc in running.values():
        _signal_group(proc, signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    killed = []
    for name, proc in running.items():
        try:
            proc.wait(max(deadline - time.monotonic(), 0.0))
        except subprocess.TimeoutExpired:
            _signal_group(proc, signal.SIGKILL)
            proc.wait()
            killed.append(name)
    return killed


def _signal_group(proc, sig):
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def report(ended, killed, starting=False):
    """Exit status of the graph: 0 when sim_node finished or the user stopped it; 2 when a
    node refused to start (it said why in one line, as the composed graph does); else one
    line per node that ended on its own (the node printed why)."""
    if starting and 2 in ended.values():
        return 2
    failed = {name: code for name, code in ended.items()
              if not (name == 'sim_node' and code == 0)}
    for name, code in failed.items():
        print(f'{PROG}: {name} exited with status {code}; stopped the graph', file=sys.stderr)
    for name in killed:
        print(f'{PROG}: {name} did not stop within {STOP_TIMEOUT_S} s; killed', file=sys.stderr)
    return 1 if failed or killed else 0


def run_composed(config, overrides, strict, check):
    """The five nodes in this process; a node that refuses to start is one line named
    after it and status 2, as the node's own process says it."""
    from shearpiezo_ros.nodes import common, graph_nodes  # while ``check`` looks
    check.result()
    try:
        with graph_nodes.composed(config, overrides, strict=strict, prog=PROG,
                                  sections=False) as nodes:  # check_sections did them
            common.spin_nodes(nodes, nodes[0].get_parameter('executor').value)
    except graph_nodes.NodeRefused as refused:
        print(f'{refused.node}: error: {refused.reason}', file=sys.stderr)
        return 2
    return 0
