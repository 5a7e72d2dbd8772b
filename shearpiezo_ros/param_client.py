"""A client of a node's parameter services (what ``ros2 param`` calls)."""
import rclpy
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters,
                                SetParameters)
from rclpy.parameter import Parameter, parameter_value_to_python

from shearpiezo_ros import param_values

_TYPE_NAMES = {ParameterType.PARAMETER_BOOL: 'bool',
               ParameterType.PARAMETER_INTEGER: 'integer',
               ParameterType.PARAMETER_DOUBLE: 'double',
               ParameterType.PARAMETER_STRING: 'string',
               ParameterType.PARAMETER_BOOL_ARRAY: 'bool_array',
               ParameterType.PARAMETER_INTEGER_ARRAY: 'integer_array',
               ParameterType.PARAMETER_DOUBLE_ARRAY: 'double_array',
               ParameterType.PARAMETER_STRING_ARRAY: 'string_array'}


class ParameterClient:
    """Talk to ``/<node>/{list,get,set,describe}_parameters``; use as a context manager."""

    def __init__(self, node_name, timeout_s=5.0, node=None):
        self.target = '/' + node_name.strip('/')
        self.timeout_s = timeout_s
        self._own_context = node is None
        if self._own_context:
            self._context = rclpy.Context()
            rclpy.init(context=self._context)
            node = rclpy.create_node('shearpiezo_param_client', context=self._context)
        self.node = node
        self._clients = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        for client in self._clients.values():
            self.node.destroy_client(client)
        self._clients.clear()
        if self._own_context:
            self.node.destroy_node()
            self._context.try_shutdown()

    def _call(self, srv_type, suffix, request):
        if suffix not in self._clients:
            self._clients[suffix] = self.node.create_client(srv_type, f'{self.target}/{suffix}')
        client = self._clients[suffix]
        if not client.wait_for_service(timeout_sec=self.timeout_s):
            raise TimeoutError(f'node {self.target} does not answer on {suffix}')
        future = client.call_async(request)
        if self._own_context:
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=self.timeout_s)
        else:  # the node is spun elsewhere (a test probe)
            _wait(future, self.timeout_s)
        if not future.done():
            raise TimeoutError(f'{self.target}/{suffix} did not answer in {self.timeout_s} s')
        return future.result()

    def list(self):
        return sorted(self._call(ListParameters, 'list_parameters',
                                 ListParameters.Request()).result.names)

    def get(self, name):
        values = self._call(GetParameters, 'get_parameters',
                            GetParameters.Request(names=[name])).values
        if not values or values[0].type == ParameterType.PARAMETER_NOT_SET:
            raise ValueError(f"node {self.target} has no parameter '{name}'")
        return parameter_value_to_python(values[0])

    def declared_type(self, name):
        reply = self._call(DescribeParameters, 'describe_parameters',
                           DescribeParameters.Request(names=[name]))
        if not reply.descriptors:
            return None
        return _TYPE_NAMES.get(reply.descriptors[0].type)

    def set(self, name, text_or_value):
        """Set one parameter; returns (successful, reason) as the node answered."""
        value = text_or_value
        if isinstance(text_or_value, str):
            value = param_values.parse(name, text_or_value, self.declared_type(name))
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        result = self._call(SetParameters, 'set_parameters', request).results[0]
        return result.successful, result.reason


def _wait(future, timeout_s):
    import time
    deadline = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.005)
