"""The hidden helper node of a command (``param``, ``graph up``'s look on DDS)."""
import rclpy
from rclpy.parameter import Parameter


def create(name, context):
    """A node named ``name`` in ``context`` with no services of its own, as ros2cli's:
    neither parameter services nor ``~/get_type_description`` (which rclpy starts for every
    node unless told not to: importing its type support took 0.18 of the 0.6 CPU s of a
    ``shearpiezo param`` command) and no /rosout."""
    return rclpy.create_node(
        name, context=context, start_parameter_services=False, enable_rosout=False,
        parameter_overrides=[Parameter('start_type_description_service', value=False)])
