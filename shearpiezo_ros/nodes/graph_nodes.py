"""The five nodes of the rig graph, for running them composed in one process."""
import contextlib

import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from shearpiezo_ros.nodes.actuator_driver import ActuatorDriver
from shearpiezo_ros.nodes.ppf_controller import PpfControllerNode
from shearpiezo_ros.nodes.sensor_acquisition import SensorAcquisition
from shearpiezo_ros.nodes.tip_laser import TipLaser
from sim_node.node import SimNode


def build_all(sim_overrides=(), **node_options):
    """Instantiate every node; ``sim_overrides`` are rclpy Parameters for sim_node and
    ``node_options`` go to every node (``context=...``)."""
    return [*(cls(**node_options) for cls in (ActuatorDriver, PpfControllerNode,
                                               SensorAcquisition, TipLaser)),
            SimNode(parameter_overrides=list(sim_overrides), **node_options)]


@contextlib.contextmanager
def initialised(config):
    """rclpy initialised with the params file ``config`` (the spin loop handles SIGINT);
    shut down on exit."""
    rclpy.init(args=['--ros-args', '--params-file', str(config)],
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield
    finally:
        rclpy.try_shutdown()


@contextlib.contextmanager
def composed(config, sim_overrides=None):
    """rclpy initialised with the params file ``config`` and the five nodes built; rclpy
    is shut down on exit. ``sim_overrides`` ({name: value}) go to sim_node's constructor,
    so they win over every params-file entry."""
    with initialised(config):
        yield build_all([Parameter(k, value=v) for k, v in (sim_overrides or {}).items()])
