"""A small client of the Foxglove WebSocket protocol (what the Foxglove app speaks), for
tests of ``shearpiezo view``: JSON control messages, binary message data and service calls.

The Foxglove SDK serves the protocol under the subprotocol name ``foxglove.sdk.v1`` (the
messages are those of ``foxglove.websocket.v1``, which it no longer accepts).
"""
import itertools
import json
import socket
import struct
import time
import urllib.parse

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA, SERVICE_CALL_RESPONSE = 0x01, 0x03
SERVICE_CALL_REQUEST = 0x02
_DATA_HEADER = struct.Struct('<BIQ')  # opcode, subscription id, log time [ns]
_CALL_HEADER = struct.Struct('<BIII')  # opcode, service id, call id, encoding length


def _socket(url, timeout_s, receive_buffer_bytes):
    """A TCP socket connected to ``url``'s host and port with that receive buffer, or None
    (websockets connects its own)."""
    if receive_buffer_bytes is None:
        return None
    address = urllib.parse.urlsplit(url)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer_bytes)
    sock.settimeout(timeout_s)
    sock.connect((address.hostname, address.port))
    sock.settimeout(None)
    return sock


class FoxgloveClient:
    """One connection; read with :meth:`until` (JSON and data are queued as they come)."""

    def __init__(self, url, timeout_s=20.0, keepalive=True, max_queue=16,
                 receive_buffer_bytes=None):
        """``keepalive``: ping the server every 20 s and give up when no pong comes within
        20 s (the websockets default); a client that stops reading must not, since the
        pong waits behind what it left unread. ``max_queue``: how many messages the
        connection's reading thread takes off the socket ahead of :meth:`until` (the
        websockets default, 16, hands them over a few at a time). ``receive_buffer_bytes``:
        the socket's receive buffer, fixed before it connects (else the kernel grows it to
        megabytes, which a client that stops reading fills first)."""
        self._connection = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=timeout_s,
                                   compression=None, ping_interval=20.0 if keepalive else None,
                                   max_queue=max_queue,
                                   sock=_socket(url, timeout_s, receive_buffer_bytes))
        self.ws = self._connection.__enter__()
        self.server_info = None
        self.channels = {}  # topic -> advertised channel
        self.services = {}  # name -> advertised service
        self.statuses = []  # status messages, in order
        self.parameter_values = []  # each parameterValues message
        self.data = {}  # subscription id -> [(log time ns, payload bytes)]
        self.responses = {}  # call id -> ('response', bytes) or ('failure', message)
        self._ids = itertools.count(1)
        self.until(lambda: self.server_info and self.channels and self.services,
                   timeout_s, 'serverInfo, advertise and advertiseServices')

    def close(self):
        self._connection.__exit__(None, None, None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- reading -------------------------------------------------------------------
    def until(self, predicate, timeout_s, what):
        """Read messages until ``predicate()`` is true; TimeoutError naming ``what``."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            left_s = deadline - time.monotonic()
            if left_s <= 0:
                raise TimeoutError(f'{what} not received within {timeout_s} s')
            try:
                self._take(self.ws.recv(timeout=min(left_s, 0.5)))
            except TimeoutError:
                continue
        return predicate()

    def _take(self, message):
        if isinstance(message, str):
            self._take_json(json.loads(message))
        elif message[0] == MESSAGE_DATA:
            _, subscription, log_time = _DATA_HEADER.unpack_from(message)
            self.data.setdefault(subscription, []).append(
                (log_time, bytes(message[_DATA_HEADER.size:])))
        elif message[0] == SERVICE_CALL_RESPONSE:
            _, _, call, length = _CALL_HEADER.unpack_from(message)
            self.responses[call] = ('response', bytes(message[_CALL_HEADER.size + length:]))

    def _take_json(self, message):
        op = message['op']
        if op == 'serverInfo':
            self.server_info = message
        elif op == 'advertise':
            self.channels.update({c['topic']: c for c in message['channels']})
        elif op == 'advertiseServices':
            self.services.update({s['name']: s for s in message['services']})
        elif op == 'status':
            self.statuses.append(message)
        elif op == 'parameterValues':
            self.parameter_values.append(message)
        elif op == 'serviceCallFailure':
            self.responses[message['callId']] = ('failure', message['message'])

    # -- requests ------------------------------------------------------------------
    def subscribe(self, topic):
        """Subscribe ``topic``; returns the subscription id (the key of ``data``)."""
        subscription = next(self._ids)
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': subscription, 'channelId': self.channels[topic]['id']}]}))
        return subscription

    def unsubscribe(self, subscriptions):
        """End the subscriptions of these ids (what the server queued for them still comes)."""
        self.ws.send(json.dumps({'op': 'unsubscribe', 'subscriptionIds': list(subscriptions)}))

    def get_parameters(self, names, timeout_s=20.0):
        """{name: value} the server answers for ``names`` ([] = all)."""
        return self._parameters({'op': 'getParameters', 'parameterNames': list(names)},
                                timeout_s)

    def set_parameters(self, values, timeout_s=20.0):
        """Set {name: value}; {name: value} the server answers (the values in force)."""
        return self._parameters({'op': 'setParameters', 'parameters': [
            {'name': name, 'value': value} for name, value in values.items()]}, timeout_s)

    def subscribe_parameters(self, names):
        self.ws.send(json.dumps({'op': 'subscribeParameterUpdates',
                                 'parameterNames': list(names)}))

    def _parameters(self, request, timeout_s):
        request_id = f'request-{next(self._ids)}'
        self.ws.send(json.dumps({**request, 'id': request_id}))
        self.until(lambda: any(m.get('id') == request_id for m in self.parameter_values),
                   timeout_s, f'the answer to {request["op"]}')
        answer = next(m for m in self.parameter_values if m.get('id') == request_id)
        return {p['name']: p['value'] for p in answer['parameters']}

    def call(self, service, payload, timeout_s=20.0):
        """Call ``service`` with the CDR ``payload``: ('response', bytes) or
        ('failure', message)."""
        call = next(self._ids)
        encoding = b'cdr'
        self.ws.send(_CALL_HEADER.pack(SERVICE_CALL_REQUEST, self.services[service]['id'], call,
                                       len(encoding)) + encoding + payload)
        self.until(lambda: call in self.responses, timeout_s, f'the answer of {service}')
        return self.responses.pop(call)


def serving(url):
    """Whether a Foxglove server answers at ``url`` with its serverInfo (a README check)."""
    try:
        with FoxgloveClient(url, timeout_s=2.0):
            return True
    except (OSError, TimeoutError, ConnectionClosed):
        return False
