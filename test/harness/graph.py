"""Start the rig graph as separate processes from the installed executables."""
from harness.processes import wait_until
from shearpiezo_ros import params_files, paths, topics
from shearpiezo_ros.cli import graph
from shearpiezo_ros.param_client import ParameterClient

RIG_NODES = ('actuator_driver', 'ppf_controller', 'sensor_acquisition', 'tip_laser')
# `graph up` looks on DDS for 3 s for rig nodes of another machine before it starts its own.
# With discovery on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, every test) no other
# machine can be seen, so the suite's runs skip the look with the command's own option; the
# look is tested where it is the subject (test_stopping, an interrupted start-up in
# test_graph_cli) and the README's commands run as written.
NO_LOOK = ('--discovery-wait', '0')
# What the README promises for a stop: every node gone within graph up's SIGKILL bound, which
# lies past the nodes' own teardown bound, and a second for the kill. The tests also assert
# a clean end (exit status, nothing killed); how fast a stop is on an idle machine is a
# figure of bench/bench_discovery.py (0.2-0.5 s), not a target: beside a busy loop, on three
# test workers, graph up's five nodes took 5.1 s to end cleanly.
STOP_BOUND_S = graph.STOP_TIMEOUT_S + 1.0


def ros_args(params_file, node, overrides, directory):
    """Arguments for ``node``: the graph's params file, then its overrides in a second one."""
    args = ['--ros-args', '--params-file', str(params_file)]
    if overrides:
        args += ['--params-file', params_files.write_overrides({node: overrides}, directory)]
    return args


def start_graph(processes, probe, sim=None, rig=None, params_file=None):
    """Start the four rig nodes, wait until the probe sees them, then start sim_node.

    ``sim`` and ``rig`` are parameter overrides ({name: value}) for sim_node and for every
    rig node; returns {name: Popen}.
    """
    params_file = params_file or paths.config_path('sim_rig.yaml')
    logs = processes.log_dir
    procs = {name: processes.start(name, *ros_args(params_file, name, (rig or {}).get(name), logs))
             for name in RIG_NODES}
    for topic in (topics.TIP_LASER, topics.ACTUATOR_APPLIED, topics.ACTUATOR_COMMAND,
                  topics.SENSOR_VOLTAGE):
        wait_until(lambda t=topic: probe.count_publishers(t.name) > 0, 20.0,
                   what=f'a publisher of {topic.name}')
    procs['sim_node'] = processes.start('sim_node', *ros_args(params_file, 'sim_node', sim, logs))
    return procs


def set_accepted(probe, node, name, text, timeout_s=10.0):
    """Set ``name`` on the live ``node`` through the probe; assert the node accepted it (the
    client asks again while an answer is lost to a reply path not yet matched)."""
    with ParameterClient(node, node=probe, timeout_s=timeout_s) as client:
        assert client.set(name, text) == (True, '')
