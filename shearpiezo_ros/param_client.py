"""A client of a node's parameter services (what ``ros2 param`` calls)."""
import os
import time

import rclpy
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters,
                                SetParameters)
from rclpy.exceptions import NameValidationException
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.signals import SignalHandlerOptions
from rclpy.validate_namespace import validate_namespace
from rclpy.validate_node_name import validate_node_name

from shearpiezo_ros import param_values, tool_node

_TYPE_NAMES = {ParameterType.PARAMETER_BOOL: 'bool',
               ParameterType.PARAMETER_INTEGER: 'integer',
               ParameterType.PARAMETER_DOUBLE: 'double',
               ParameterType.PARAMETER_STRING: 'string',
               ParameterType.PARAMETER_BYTE_ARRAY: 'byte_array',
               ParameterType.PARAMETER_BOOL_ARRAY: 'bool_array',
               ParameterType.PARAMETER_INTEGER_ARRAY: 'integer_array',
               ParameterType.PARAMETER_DOUBLE_ARRAY: 'double_array',
               ParameterType.PARAMETER_STRING_ARRAY: 'string_array'}
# A server may answer a new client before it has discovered the client's reply reader, and
# that answer is lost: ask again after this long (every verb is idempotent).
RESEND_S = 1.0
_PARSED = set(_TYPE_NAMES.values()) - {'byte_array'}  # what param_values can read from text


class ParameterError(Exception):
    """The node is not there, does not answer, or has no such parameter (one line)."""


def absolute_node_name(name):
    """``name`` with a leading '/', checked as ROS checks node names.

    Raises
    ------
    ValueError
        One line naming ``name`` and what is wrong with it.
    """
    full = '/' + name.lstrip('/')
    namespace, _, node = full.rpartition('/')
    try:
        validate_namespace(namespace or '/')
        validate_node_name(node)
    except NameValidationException as error:
        reason = str(error).splitlines()[0].rstrip(':')
        raise ValueError(f'{name!r} is not a node name ({reason})') from None
    return full


class ParameterClient:
    """Talk to ``/<node>/{list,get,set,describe}_parameters``; use as a context manager.

    Without ``node``, the client runs in a context of its own with its own executor (a
    command-line process); with ``node``, it uses that node, which something else spins
    (a test probe). ``timeout_s`` bounds each wait: for the node to appear, for its
    services, for each answer.
    """

    def __init__(self, node_name, timeout_s=5.0, node=None):
        self.target = absolute_node_name(node_name)
        self.timeout_s = timeout_s
        self._executor = None
        if node is None:
            self._context = rclpy.Context()
            # No signal handlers: Ctrl-C is a KeyboardInterrupt the command handles.
            rclpy.init(args=[], context=self._context,
                       signal_handler_options=SignalHandlerOptions.NO)
            node = tool_node.create(f'_shearpiezo_param_{os.getpid()}', self._context)  # hidden
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(node)
        self.node = node
        self._clients = {}
        self._node_seen = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        for client in self._clients.values():
            self.node.destroy_client(client)
        self._clients.clear()
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
            self._context.try_shutdown()
            # Delete the DDS participant now: left to the interpreter's exit, it goes as a
            # killed process goes, and the next client's shared-memory port can then be
            # one the graph still writes to as the dead one's (no node found, no answer).
            self._context.destroy()
            self._executor = None

    # -- the verbs -------------------------------------------------------------------
    def list(self):
        """Names of the node's parameters, sorted."""
        return sorted(self._call(ListParameters, 'list_parameters',
                                 ListParameters.Request()).result.names)

    def get(self, name):
        """The parameter's value (bool, int, float, str or list)."""
        return self.get_typed(name)[1]

    def get_typed(self, name):
        """(type name, value) of the parameter, as ``ros2 param get`` shows it."""
        values = self._call(GetParameters, 'get_parameters',
                            GetParameters.Request(names=[name])).values
        if not values or values[0].type == ParameterType.PARAMETER_NOT_SET:
            raise ParameterError(f'Parameter not set: {self.target} has no parameter {name!r}')
        return typed(values[0])

    def values(self):
        """{name: (type name, value)} of every parameter of the node, in two calls."""
        names = self.list()
        reply = self._call(GetParameters, 'get_parameters', GetParameters.Request(names=names))
        return {name: typed(value) for name, value in zip(names, reply.values)
                if value.type != ParameterType.PARAMETER_NOT_SET}

    def declared_type(self, name):
        """The declared type name of ``name`` ('double', ...), or None if not declared."""
        reply = self._call(DescribeParameters, 'describe_parameters',
                           DescribeParameters.Request(names=[name]))
        if not reply.descriptors:
            return None
        return _TYPE_NAMES.get(reply.descriptors[0].type, 'not set')

    def set(self, name, text_or_value):
        """Set one parameter; returns (successful, reason) as the node answered.

        A text is parsed for the parameter's declared type (``param_values``); a name the
        node does not declare, or a text that is not of its type, is refused here with a
        reason naming the parameter, and nothing is sent.
        """
        declared = self.declared_type(name)
        if declared is None:
            return False, f'parameter {name!r} is not declared on {self.target}'
        try:
            message = _parameter_message(name, text_or_value, declared)
        except ValueError as error:
            return False, str(error)
        request = SetParameters.Request(parameters=[message])
        result = self._call(SetParameters, 'set_parameters', request).results[0]
        return result.successful, result.reason

    # -- the service calls -----------------------------------------------------------
    def _call(self, srv_type, suffix, request):
        deadline = time.monotonic() + self.timeout_s
        self._wait_for_node(deadline)
        if suffix not in self._clients:
            self._clients[suffix] = self.node.create_client(srv_type, f'{self.target}/{suffix}')
        client = self._clients[suffix]
        # Client.wait_for_service polls every 0.25 s; a command should not idle that long.
        if not wait_until(client.service_is_ready, deadline):
            raise ParameterError(f'{self.target} has no {suffix} service (waited '
                                 f'{self.timeout_s:g} s)')
        while time.monotonic() < deadline:
            future = client.call_async(request)
            self._spin_until(future, min(deadline, time.monotonic() + RESEND_S))
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        raise ParameterError(f'{self.target}/{suffix} did not answer within {self.timeout_s:g} s')

    def _spin_until(self, future, deadline):
        if self._executor is not None:
            self._executor.spin_until_future_complete(
                future, timeout_sec=max(deadline - time.monotonic(), 0.0))
        else:  # the node is spun elsewhere (a test probe)
            wait_until(future.done, deadline)

    def _wait_for_node(self, deadline):
        """Wait until discovery shows the node, as ``ros2 param`` does before calling it."""
        namespace, _, name = self.target.rpartition('/')
        wanted = (name, namespace or '/')
        self._node_seen = self._node_seen or wait_until(
            lambda: wanted in self.node.get_node_names_and_namespaces(), deadline)
        if not self._node_seen:
            raise ParameterError(f'Node not found: {self.target} (waited {self.timeout_s:g} s)')


def typed(value):
    """(type name, value) of an rcl_interfaces/msg/ParameterValue that is set, as ``ros2
    param get`` shows it (arrays as lists)."""
    type_name = _TYPE_NAMES[value.type]
    python = parameter_value_to_python(value)
    return type_name, list(python) if type_name.endswith('_array') else python


def _parameter_message(name, text_or_value, declared):
    """An rcl_interfaces/msg/Parameter of the declared type; ValueError naming ``name``."""
    value = text_or_value
    if isinstance(text_or_value, str):
        value = param_values.parse(name, text_or_value, declared if declared in _PARSED
                                   else None)
    kind = Parameter.Type[declared.upper()] if declared in _PARSED else None
    try:
        return Parameter(name, kind, value).to_parameter_msg()
    except (TypeError, ValueError, AssertionError) as error:  # rclpy's type checks
        raise ValueError(f'parameter {name!r} is {declared}; {text_or_value!r} is not '
                         f'({error})') from None


def wait_until(predicate, deadline, interval_s=0.01):
    """Poll ``predicate`` until true or ``deadline`` (time.monotonic()); its last result."""
    while not predicate():
        if time.monotonic() >= deadline:
            return predicate()
        time.sleep(interval_s)
    return True
