"""The five nodes of the rig graph, for running them composed in one process."""
import contextlib

import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from shearpiezo_ros.nodes.actuator_driver import ActuatorDriver
from shearpiezo_ros.nodes.common import report_params_file_problems
from shearpiezo_ros.nodes.ppf_controller import PpfControllerNode
from shearpiezo_ros.nodes.sensor_acquisition import SensorAcquisition
from shearpiezo_ros.nodes.tip_laser import TipLaser
from shearpiezo_ros.params_files import NODE_NAMES
from sim_node.node import SimNode

CLASSES = dict(zip(NODE_NAMES, (ActuatorDriver, PpfControllerNode, SensorAcquisition,
                                TipLaser, SimNode)))
START_UP_ERRORS = (ValueError, RuntimeError, FileNotFoundError)


class NodeRefused(ValueError):
    """A node refused to start (its parameters, its params-file entries): the node's name
    and its reason."""

    def __init__(self, node, reason):
        super().__init__(f'{node}: {reason}')
        self.node, self.reason = node, str(reason)


def build_all(sim_overrides=(), **node_options):
    """Instantiate every node; ``sim_overrides`` are rclpy Parameters for sim_node and
    ``node_options`` go to every node (``context=...``). A node that refuses its
    parameters raises NodeRefused."""
    nodes = []
    for name, cls in CLASSES.items():
        options = dict(node_options)
        if cls is SimNode:
            options['parameter_overrides'] = list(sim_overrides)
        try:
            nodes.append(cls(**options))
        except START_UP_ERRORS as error:
            raise NodeRefused(name, error) from None
    return nodes


@contextlib.contextmanager
def initialised(config, ros_args=()):
    """rclpy initialised with the params file ``config`` and ``ros_args`` (the spin loop
    handles SIGINT); shut down on exit."""
    rclpy.init(args=['--ros-args', '--params-file', str(config), *ros_args],
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield
    finally:
        rclpy.try_shutdown()


@contextlib.contextmanager
def composed(config, sim_overrides=None, strict=False, prog='shearpiezo', sections=True,
             ros_args=()):
    """rclpy initialised with the params file ``config`` and the five nodes built; rclpy
    is shut down on exit. ``sim_overrides`` ({name: value}) go to sim_node's constructor,
    so they win over every params-file entry. Entries of ``config`` that a node ignores are
    warnings on stderr prefixed with the node's name, or with ``strict`` NodeRefused, as
    each node run as its own process says them; sections that name no node (unless
    ``sections`` is False: the caller checked them) are said once, prefixed ``prog``.
    ``ros_args`` are more ROS arguments (``-p name:=value`` for every node)."""
    with initialised(config, ros_args):
        nodes = build_all([Parameter(k, value=v) for k, v in (sim_overrides or {}).items()])
        if sections:
            report_params_file_problems(prog, [str(config)], [], strict)
        for node in nodes:
            try:
                report_params_file_problems(node.get_name(), [str(config)], [node], strict,
                                            sections=False)
            except ValueError as error:
                raise NodeRefused(node.get_name(), error) from None
        yield nodes
