"""``shearpiezo graph up``: the five rig nodes without ``ros2 launch`` (not on PyPI).

Separate processes run the installed executables exactly as ``ros2 run`` would; with
``--composed`` all nodes share one process and one executor. Ctrl-C stops everything.
"""
import os
import signal
import subprocess
import sys
import time

from shearpiezo_ros import params_files, paths

NODE_ORDER = ('actuator_driver', 'ppf_controller', 'sensor_acquisition', 'tip_laser',
              'sim_node')  # sim_node last: it waits for the others before it steps


def register(subparsers):
    parser = subparsers.add_parser('graph', help='run the node graph')
    verbs = parser.add_subparsers(dest='verb', required=True)
    up = verbs.add_parser('up', help='start sim_node and the four rig nodes')
    up.add_argument('--config', default=None,
                    help='ROS parameter file (default: the package\'s config/sim_rig.yaml)')
    up.add_argument('--duration', type=float, default=0.0,
                    help='simulated seconds to run, 0 = until Ctrl-C')
    up.add_argument('--lockstep', action='store_true',
                    help='sim_node waits for each answer: deterministic, as fast as possible')
    up.add_argument('--composed', action='store_true',
                    help='all nodes in one process on one executor')
    up.set_defaults(func=run_up)


def sim_overrides(args):
    """Parameters of sim_node that the command line sets."""
    overrides = {'duration_s': float(args.duration)}
    if args.lockstep:
        overrides['lockstep'] = True
    return overrides


def run_up(args):
    config = args.config or str(paths.config_path('sim_rig.yaml'))
    if not os.path.isfile(config):
        raise FileNotFoundError(f'--config {config}: no such file')
    if args.composed:
        return run_composed(config, sim_overrides(args))
    return run_processes(config, sim_overrides(args))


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


def run_processes(config, overrides):
    override_file = params_files.write_overrides({'sim_node': overrides})
    procs = {name: subprocess.Popen(
        [executable(name), '--ros-args', '--params-file', config, '--params-file', override_file],
        start_new_session=True) for name in NODE_ORDER}
    stop = []
    previous = {sig: signal.signal(sig, lambda *_: stop.append(True))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        while not stop and all(p.poll() is None for p in procs.values()):
            time.sleep(0.05)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        codes = {name: stop_process(proc) for name, proc in procs.items()}
        os.unlink(override_file)
    failed = {name: code for name, code in codes.items() if code not in (0, -signal.SIGINT)}
    for name, code in failed.items():
        print(f'shearpiezo graph: {name} exited with {code}', file=sys.stderr)
    return 1 if failed else 0


def stop_process(proc, timeout_s=5.0):
    """SIGINT the node's process group, SIGKILL after ``timeout_s``."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode


def run_composed(config, overrides):
    from shearpiezo_ros.nodes import common, graph_nodes
    with graph_nodes.composed(config, overrides) as nodes:
        common.spin_nodes(nodes, nodes[0].get_parameter('executor').value)
    return 0
