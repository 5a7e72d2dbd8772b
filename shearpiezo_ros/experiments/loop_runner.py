"""Running an experiment on the rig loop instead of the graph: the same :class:`Run`, the
same nodes' values, the cores stepped in this process as fast as they go, or paced to the
sample rate (``on_loop`` :data:`.real_time.REAL_TIME`: the rig's timing, its deadline
misses counted into :mod:`.real_time`'s tallies).

The rig nodes are built as :func:`shearpiezo_ros.experiments.graph.run` builds them (the
params file, the run's overrides); a ``before_start`` hook talks to them through their ROS
services while they spin, as in the graph. Their values then build a
:class:`shearpiezo_ros.rig.loop.RigLoop` with the simulation backend: the excitation is
added to the command of each sample as the graph's excitation node adds it, and
``switches`` act from the first sample at or after their time, as the graph's switcher
sets them. The loop computes the lockstep graph's samples bit for bit, so an experiment
gives the same figures either way, in a fraction of the time.
"""
import math
import os
import tempfile
import threading
import time

import numpy as np
import rclpy

from shearpiezo_ros import paths, topics
from shearpiezo_ros.bag.store import parameter_event
from shearpiezo_ros.experiments import real_time
from shearpiezo_ros.nodes import common, graph_nodes
from shearpiezo_ros.rig import loop as rig_loop
from shearpiezo_ros.rig.pacing import Pacer
from shearpiezo_ros.rig.recording import SCALAR_COLUMNS, write_loop_bag
from sim_node.loop_backend import SimulationBackend

PROGRESS_S = 0.25  # wall time between progress reports
CHECK_EVERY = 1000  # samples between looks at the clock for it


def run(spec, progress=None):
    """Run ``spec`` (a :class:`shearpiezo_ros.experiments.graph.Run`) on the loop; returns
    what :func:`shearpiezo_ros.experiments.graph.run` returns."""
    values, sim_values, clock_decimation = node_values(spec)
    rate = float(spec.sample_rate_hz)
    paced = spec.on_loop == real_time.REAL_TIME
    loop = rig_loop.RigLoop(SimulationBackend(sim_values, rate, paced=paced), values,
                            excitation_v=spec.excitation_v if spec.excitation_v is not None
                            else ())
    samples = int(math.floor(spec.duration_s * rate))
    loop.prepare(samples)
    rows = np.zeros((samples, len(rig_loop.COLUMNS)))
    switches = sorted(spec.switches, key=lambda s: s[0])
    ppf = dict(values['ppf_controller'])
    events = [(0, parameter_event(0, v, True, node=f'/{name}'))
              for name, v in {**values, 'sim_node': sim_values}.items()]
    reported = [time.monotonic()]

    def before_period():
        k = loop.k
        while switches and k * loop.period_ns >= switches[0][0] * 1e9:
            ppf.update(switches.pop(0)[1])
            loop.inbox.put(('apply', 'ppf_controller', dict(ppf)))
        if progress is not None and k % CHECK_EVERY == 0 and \
                time.monotonic() - reported[0] > PROGRESS_S:
            reported[0] = time.monotonic()
            progress(k / samples)
    started = time.monotonic()
    if paced:
        with rig_loop.collector_off():
            rig_loop.run(loop, samples, Pacer(rate), rows, before_period)
        real_time.add(samples, rig_loop.misses(rows, loop.period_ns), loop.backend.daq.trips)
    else:
        rig_loop.run(loop, samples, rows=rows, watch=before_period)
    wall_s = time.monotonic() - started
    before = values['ppf_controller']
    for k, _, after in loop.changes:  # each event lists what changed since the one before
        stamp = k * loop.period_ns
        events.append((stamp, parameter_event(stamp, changed_values(before, after), False,
                                              node='/ppf_controller')))
        before = after
    if progress is not None:
        progress(1.0)
    if spec.bag is not None:
        _write_bag(spec.bag, rows, clock_decimation, events)
    out = recorded(rows)
    out['wall_s'] = wall_s
    return out


def changed_values(before, after):
    """The values of ``after`` that differ from ``before`` (what a parameter event lists)."""
    return {name: value for name, value in after.items() if before.get(name) != value}


def recorded(rows):
    """{topic name: (time_s, values)} of the graph runner's RECORDED topics."""
    from shearpiezo_ros.experiments.graph import RECORDED
    time_s = rows[:, rig_loop.COLUMN['stamp_ns']] * 1e-9
    return {t.name: (time_s, rows[:, rig_loop.COLUMN[SCALAR_COLUMNS[t][0]]].copy())
            for t in RECORDED}


def _write_bag(bag, rows, clock_decimation, events):
    """The bag (a :class:`~shearpiezo_ros.experiments.outputs.BagOut`) beside its place,
    moved there once whole (as the graph runner does)."""
    parent = os.path.dirname(os.path.abspath(bag.path))
    os.makedirs(parent, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix='.shearpiezo_run_', dir=parent) as tmp:
        scratch = os.path.join(tmp, 'bag')
        write_loop_bag(scratch, rows, clock_decimation, events,
                       chunk_compression=bag.chunk_compression)
        os.rename(scratch, bag.path)


def node_values(spec):
    """({rig node: values}, sim_node's values, its clock_decimation) of the nodes built for
    ``spec`` as the graph runner builds them, after its ``before_start`` hook ran against
    them."""
    from shearpiezo_ros.experiments import graph
    rate = [rclpy.parameter.Parameter('sample_rate_hz', value=float(spec.sample_rate_hz))]
    sim = graph.sim_overrides(spec)
    with graph_nodes.initialised(paths.config_path('sim_rig.yaml')):
        for name in graph.QUIET_LOGGERS:
            rclpy.logging.set_logger_level(name, rclpy.logging.LoggingSeverity.WARN)
        nodes = [cls(parameter_overrides=rate) for cls in (
            graph_nodes.ActuatorDriver, graph_nodes.SensorAcquisition, graph_nodes.TipLaser)]
        nodes.append(graph_nodes.PpfControllerNode(parameter_overrides=rate + graph.overrides(
            spec.ppf if spec.ppf is not None else {'enabled': False})))
        sim_node = graph_nodes.SimNode(parameter_overrides=rate + graph.overrides(sim))
        if spec.before_start is not None:
            _run_hook(spec.before_start, nodes)
        values = {node.get_name(): node.values() for node in nodes}
        sim_values = sim_node.values()
        for node in [*nodes, sim_node]:
            node.destroy_node()
    return values, sim_values, sim_values['clock_decimation']


def _run_hook(hook, nodes):
    """``hook(node)`` with ``nodes`` spinning, as the graph runner calls it."""
    executor = common.make_executor('single')
    helper = rclpy.create_node('experiment_loop_hook')
    for node in [*nodes, helper]:
        executor.add_node(node)
    done = threading.Event()

    def spin():
        while not done.is_set():
            executor.spin_once(timeout_sec=0.01)
    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        hook(helper)
    finally:
        done.set()
        spinner.join(timeout=5.0)
        executor.shutdown(timeout_sec=1.0)
        helper.destroy_node()
