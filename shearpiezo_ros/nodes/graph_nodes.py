"""The five nodes of the rig graph, for running them composed in one process."""
from shearpiezo_ros.nodes.actuator_driver import ActuatorDriver
from shearpiezo_ros.nodes.ppf_controller import PpfControllerNode
from shearpiezo_ros.nodes.sensor_acquisition import SensorAcquisition
from shearpiezo_ros.nodes.tip_laser import TipLaser
from sim_node.node import SimNode


def build_all(sim_overrides=()):
    """Instantiate every node; ``sim_overrides`` are rclpy Parameters for sim_node."""
    return [ActuatorDriver(), PpfControllerNode(), SensorAcquisition(), TipLaser(),
            SimNode(parameter_overrides=list(sim_overrides))]
