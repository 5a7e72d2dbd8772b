"""The five nodes of the rig graph, for running them composed in one process."""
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
