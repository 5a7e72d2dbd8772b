"""The helper node of a command (param, graph up's look) offers nothing on the graph: no
service of its own (rclpy would start ~/get_type_description) and no /rosout publisher."""
import rclpy

from shearpiezo_ros import tool_node


def test_a_tool_node_has_no_service_and_no_rosout():
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = tool_node.create('_shearpiezo_tool_test', context)
        assert list(node.services) == []
        assert node.get_parameter('start_type_description_service').value is False
        assert '/rosout' not in {p.topic_name for p in node.publishers}
        node.destroy_node()
    finally:
        context.try_shutdown()
