"""shearpiezo view: the running rig (the graph or the rig loop) on the Foxglove WebSocket
protocol, through the Foxglove SDK, with no ROS install on the viewer's side.

* Every topic of ``topics.ALL_TOPICS`` is a channel (message encoding 'cdr', schema the
  ROS 2 definition as rosbag2 writes it in MCAP). A topic is subscribed on ROS (raw, best
  effort: ``topics.monitor_qos``) only while a client watches it, and its bytes go out as
  received, decimated per topic (``view.Decimator``).
* Parameters: the rig nodes' values, fetched when a node appears and kept current from
  /parameter_events, so a change made elsewhere (``shearpiezo param set``) reaches the
  clients that subscribed it; a set goes through the node's own SetParameters service and a
  refusal comes back as a status with the node's reason (the value shown stays the node's).
* Services: the driver's arm, disarm and emergency_stop (std_srvs/Trigger), called on ROS.
* A slow client never slows the graph: the SDK queues at most ``BACKLOG`` messages for each
  client and drops that client's oldest when it is full (it says so at most once every 30 s
  for all clients together, and this process prints it, counted per client:
  ``view.SlowClients``); DDS never waits for this process either (best effort).

Threads: the main thread spins the streaming node; a second executor thread spins the node
that calls services (the SDK calls the listener and the service handlers on its own threads,
which wait for the answers); a watcher thread fetches the parameters of nodes that appear.
"""
import functools
import logging
import threading
import time

import foxglove
import rclpy
from foxglove import Channel, Schema
from foxglove.websocket import (Capability, MessageSchema, Parameter, ServerListener, Service,
                                ServiceSchema, StatusLevel)
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from shearpiezo_ros import paths, signals, topics, view
from shearpiezo_ros.bag.store import message_definition
from shearpiezo_ros.nodes.bag_recorder import msgtype_of
from shearpiezo_ros.nodes.common import make_executor
from shearpiezo_ros.param_client import ParameterClient, ParameterError, typed, wait_until
from shearpiezo_ros.params_files import NODE_NAMES

PROG = 'shearpiezo view'
BACKLOG = 1024  # messages queued per client before its oldest are dropped (the SDK's default)
WATCH_PERIOD_S = 1.0  # how often the watcher looks for rig nodes that came or went
SPIN_SLICE_S = 0.05
RIG_NODES = tuple(f'/{name}' for name in NODE_NAMES)
LAYOUT = 'foxglove/rig_layout.json'


class BridgeError(RuntimeError):
    """The server could not start (the port is taken, the address is not this machine's)."""


def srv_type_of(cls):
    """'pkg/srv/Type' of an rclpy service class."""
    return f'{cls.__module__.split(".")[0]}/srv/{cls.__name__}'


class Streams:
    """The topics as channels, and the ROS subscriptions behind the watched ones."""

    def __init__(self, node, rates_hz):
        self.node = node
        self.channels = {}  # channel id -> (topic, Channel)
        self._rates = rates_hz
        for topic in topics.ALL_TOPICS:
            msgtype = msgtype_of(topic.type)
            channel = Channel(topic.name, message_encoding='cdr', schema=Schema(
                name=msgtype, encoding='ros2msg', data=message_definition(msgtype).encode()))
            self.channels[channel.id()] = (topic, channel)
        self._clients = view.ClientSubscriptions()
        self._lock = threading.Lock()
        self._subscriptions = {}  # channel id -> rclpy subscription
        # The SDK's threads ask; the spinning thread creates and destroys subscriptions
        # between two slices (the EventsExecutor has no guard conditions to wake it).
        self.changed = threading.Event()

    def subscribe(self, client_id, channel_id):
        with self._lock:
            if self._clients.add(client_id, channel_id):
                self.changed.set()

    def unsubscribe(self, client_id, channel_id):
        with self._lock:
            if self._clients.remove(client_id, channel_id):
                self.changed.set()

    def update(self):
        """Subscribe on ROS what some client watches, and nothing else (in the thread that
        spins the node)."""
        with self._lock:
            self.changed.clear()
            watched = self._clients.watched()
        for channel_id in set(self._subscriptions) - watched:
            self.node.destroy_subscription(self._subscriptions.pop(channel_id))
        for channel_id in watched - set(self._subscriptions):
            topic, channel = self.channels[channel_id]
            self._subscriptions[channel_id] = self.node.create_subscription(
                topic.type, topic.name, _forwarder(channel, view.Decimator(
                    self._rates[topic.name])), topics.monitor_qos(topic), raw=True)


def _forwarder(channel, decimator):
    def forward(data):
        if decimator.keep(time.monotonic()):
            channel.log(data, log_time=time.time_ns())
    return forward


class Parameters:
    """The rig nodes' parameters as Foxglove sees them, kept current."""

    def __init__(self, node, timeout_s):
        self.node, self.timeout_s = node, timeout_s
        self.server = None  # set once the server runs
        self._values = {}  # qualified name -> (type name, value)
        self._stores = 0  # how many values were stored so far
        self._stored_as = {}  # qualified name -> the count when it was last stored
        self._lock = threading.Lock()
        self._clients = {}  # node name -> ParameterClient
        self._present = set()
        self.stop = threading.Event()
        node.create_subscription(topics.PARAMETER_EVENTS.type, topics.PARAMETER_EVENTS.name,
                                 self._on_event, topics.PARAMETER_EVENTS.qos)

    def client(self, target):
        if target not in self._clients:
            self._clients[target] = ParameterClient(target, self.timeout_s, node=self.node)
        return self._clients[target]

    def watch(self):
        """Until ``stop``: fetch the parameters of each rig node that appears, forget those
        of each that goes."""
        while not self.stop.wait(WATCH_PERIOD_S if self._present else 0.2):
            seen = {f'{ns.rstrip("/")}/{name}'
                    for name, ns in self.node.get_node_names_and_namespaces()}
            for target in set(RIG_NODES) & seen - self._present:
                try:
                    with self._lock:
                        before = self._stores
                    self._store(target, self.client(target).values(), fetched_after=before)
                    self._present.add(target)
                except ParameterError:  # not answering yet: try again next round
                    pass
            for target in self._present - seen:
                self._present.discard(target)
                with self._lock:
                    for name in [n for n in self._values if view.split_name(n)[0] == target]:
                        del self._values[name]

    def _store(self, target, values, fetched_after=None):
        """Keep ``values`` ({name: (type name, value)}) of ``target``; tell the clients.
        ``fetched_after``: the store count before these were asked for; a value that a set
        or an event stored since is newer, and kept (a fetch of all parameters is several
        calls long: a set in between was seen undone by it under load)."""
        with self._lock:
            if fetched_after is not None:
                values = {name: typed_value for name, typed_value in values.items()
                          if self._stored_as.get(view.qualified_name(target, name), 0)
                          <= fetched_after}
            for name, typed_value in values.items():
                self._stores += 1
                self._stored_as[view.qualified_name(target, name)] = self._stores
                self._values[view.qualified_name(target, name)] = typed_value
        if self.server is not None and values:
            self.server.publish_parameter_values(
                [_parameter(view.qualified_name(target, name), *typed_value)
                 for name, typed_value in values.items()])

    def _on_event(self, event):
        if event.node not in RIG_NODES:
            return
        self._store(event.node, {p.name: typed(p.value)
                                 for p in (*event.new_parameters, *event.changed_parameters)})
        with self._lock:
            for p in event.deleted_parameters:
                self._values.pop(view.qualified_name(event.node, p.name), None)

    def get(self, names):
        """Foxglove Parameters of ``names`` (all when empty) that are known."""
        with self._lock:
            known = dict(self._values)
        return [_parameter(name, *known[name]) for name in (names or sorted(known))
                if name in known]

    def set(self, parameters):
        """Set each on its node; a refusal is a status with the node's reason. Returns the
        values in force afterwards."""
        for parameter in parameters:
            reason = self._set(parameter)
            if reason:
                self.server.publish_status(f'{parameter.name} = {parameter.get_value()!r} '
                                           f'refused: {reason}', StatusLevel.Warning)
        return self.get([p.name for p in parameters])

    def _set(self, parameter):
        """'' if the node took the value, else why not."""
        try:
            target, name = view.split_name(parameter.name)
            with self._lock:
                type_name = self._values[parameter.name][0]
        except (ValueError, KeyError):
            return f'no rig node has a parameter {parameter.name!r}'
        try:
            value = view.to_ros(name, parameter.get_value(), type_name)
            client = self.client(target)
            ok, reason = client.set(name, value)
            if ok:  # the value in force (frequency_hz 0 becomes the model's f1)
                self._store(target, {name: client.get_typed(name)})
            return '' if ok else reason or 'refused'
        except (ValueError, ParameterError) as error:
            return str(error)


def _parameter(qualified, type_name, value):
    return Parameter(qualified, value=view.to_foxglove(type_name, value))


class Listener(ServerListener):
    """The SDK's callbacks, handed to the streams and the parameters."""

    def __init__(self, streams, parameters):
        self.streams, self.parameters = streams, parameters

    def on_subscribe(self, client, channel):
        self.streams.subscribe(client.id, channel.id)

    def on_unsubscribe(self, client, channel):  # also when the client goes
        self.streams.unsubscribe(client.id, channel.id)

    def on_get_parameters(self, client, param_names, request_id=None):
        return self.parameters.get(param_names)

    def on_set_parameters(self, client, parameters, request_id=None):
        return self.parameters.set(parameters)


class NoAnswer(RuntimeError):
    """A service did not answer in time (the client sees it as the call's failure)."""


def trigger_services(node, timeout_s):
    """The driver's Trigger services as Foxglove services, each calling the ROS one."""
    services = []
    for service in topics.ALL_SERVICES:
        name = srv_type_of(service.type)
        request, response = view.interface_definitions(
            paths.interface_text(name.split('/')[0], f'srv/{service.type.__name__}.srv'))
        client = node.create_client(service.type, service.name)
        schema = ServiceSchema(name, request=_cdr(f'{name}_Request', request),
                               response=_cdr(f'{name}_Response', response))
        services.append(Service(service.name, schema=schema, handler=functools.partial(
            _call, client, service, timeout_s)))
    return services


def _cdr(name, definition):
    return MessageSchema(encoding='cdr', schema=Schema(name=name, encoding='ros2msg',
                                                       data=definition.encode()))


def _call(client, service, timeout_s, _request):
    """Call ``service`` on ROS (a Trigger takes no field); the answer's CDR bytes."""
    deadline = time.monotonic() + timeout_s
    if not wait_until(client.service_is_ready, deadline):
        raise NoAnswer(f'{service.name} is not there (waited {timeout_s:g} s)')
    future = client.call_async(service.type.Request())
    if not wait_until(future.done, deadline, interval_s=0.001):
        client.remove_pending_request(future)
        raise NoAnswer(f'{service.name} did not answer within {timeout_s:g} s')
    return serialize_message(future.result())


class SdkLog(logging.Handler):
    """The SDK's own log, as this process's lines: clients coming and going, a client too
    slow for its queue (counted), and errors; the rest is left out."""

    WORDS = {'Registered client': 'client {} connected',
             'Unregistered client': 'client {} disconnected'}

    def __init__(self):
        super().__init__(logging.INFO)
        self.slow = view.SlowClients()

    def emit(self, record):
        message = record.getMessage()
        for words, line in self.WORDS.items():
            if message.startswith(words):
                return _say(line.format(message[len(words):].strip()))
        client = self.slow.note(message)
        if client:
            return _say(f'client {client} is too slow: its oldest messages are dropped '
                        f'(report {self.slow.reports[client]} for this client; the SDK says '
                        'it at most once every 30 s for all clients together)')
        if record.levelno >= logging.ERROR:
            _say(f'foxglove: {message}')


def _say(line):
    print(f'{PROG}: {line}', flush=True)


def _sdk_logging():
    handler = SdkLog()
    logger = logging.getLogger('foxglove')
    logger.setLevel(logging.INFO)
    logger.propagate = False
    logger.handlers = [handler]
    return handler


def run(host, port, rates_hz, timeout_s, beyond_loopback, ros_args=()):
    """Serve until SIGINT, SIGTERM or SIGHUP; returns the exit status."""
    rclpy.init(args=['--ros-args', *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    nodes, threads, server = [], [], None
    try:
        streaming = rclpy.create_node('shearpiezo_view', start_parameter_services=False)
        calls = rclpy.create_node('shearpiezo_view_calls', start_parameter_services=False)
        nodes += [streaming, calls]
        streams = Streams(streaming, rates_hz)
        parameters = Parameters(calls, timeout_s)
        services = trigger_services(calls, timeout_s)
        _sdk_logging()
        try:
            server = foxglove.start_server(
                name='shearpiezo_ros', host=host, port=port,
                capabilities=[Capability.Parameters, Capability.Services],
                server_listener=Listener(streams, parameters), supported_encodings=['cdr'],
                services=services, message_backlog_size=BACKLOG)
        except Exception as error:  # noqa: BLE001 (the SDK's bind error: one line)
            raise BridgeError(f'cannot listen on {host}:{port}: {error}') from None
        parameters.server = server
        calls_executor = SingleThreadedExecutor()
        calls_executor.add_node(calls)
        threads = [threading.Thread(target=calls_executor.spin, daemon=True),
                   threading.Thread(target=parameters.watch, daemon=True)]
        for thread in threads:
            thread.start()
        rates = view.describe_rates(rates_hz, [t.name for t in topics.PER_SAMPLE_TOPICS])
        _say(f'serving the rig on ws://{host}:{server.port} ({rates}); '
             f'Foxglove layout: {paths.config_path(LAYOUT)}'
             + ('; LISTENING BEYOND LOOPBACK: anyone who reaches this machine can set '
                'parameters and arm the actuator' if beyond_loopback else ''))
        spin(streams)
        return 0
    finally:
        if server is not None:
            server.stop()
        if threads:
            # Each thread joined before rcl goes: one still inside rclpy at the
            # interpreter's exit aborted it ('terminate called without an active
            # exception', 2 of 15 stops right after the start). The watcher first, while
            # its call in flight can still be answered.
            spinner, watcher = threads
            parameters.stop.set()
            watcher.join(timeout=1.0)
            calls_executor.shutdown(timeout_sec=1.0)
            spinner.join(timeout=1.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def spin(streams):
    """Spin the streaming node until a stop signal, one slice at a time (see
    common.spin_nodes), following the clients' subscriptions between slices."""
    stop = Future()
    on_signal = signals.CompleteOnSignal(stop, [])
    executor = make_executor('events')
    executor.add_node(streams.node)
    try:
        while rclpy.ok() and not stop.done():
            if streams.changed.is_set():
                streams.update()
            executor.spin_until_future_complete(stop, timeout_sec=SPIN_SLICE_S)
    finally:
        on_signal.restore()
        executor.shutdown(timeout_sec=1.0)

