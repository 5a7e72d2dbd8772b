"""The machine's floor for the node graph: a ring of nodes that only relay, nothing else.

One origin and ``ring - 1`` relays pass one control-path message round a ring (node i
subscribes ``/bench_ring/hop_i`` and publishes ``hop_(i+1) mod ring``); after each round
the origin also sends one message to ``listeners`` nodes off the ring, as sim_node sends
the tip displacement to tip_laser. ``--ring 4 --listeners 1`` is the graph's topology:
five processes, a loop of four hops. Everything but the work is the graph's own:
``geometry_msgs/Vector3Stamped`` as raw CDR bytes (``topics.scalar_callback`` /
``ScalarPublisher``), the control path's QoS, ``RigNode`` and ``spin_nodes``
(EventsExecutor, the graph's GIL switch interval, gc frozen). The origin sends the next
round as soon as the last one is back, so rounds per second is the fastest a lockstep
graph of that shape could step here.

    python bench/relay_ring.py --ring 4 --listeners 1 --seconds 5   # one process per node
    python bench/relay_ring.py --ring 5 --in-process                # all on one executor

Prints ``relay ring, ...: R rounds/s``; nothing is asserted.
"""
import argparse
import dataclasses
import os
import re
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402  (after the environment: DDS stays on this machine)
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from shearpiezo_ros import topics  # noqa: E402
from shearpiezo_ros.cli.graph import stop_all  # noqa: E402
from shearpiezo_ros.nodes import common  # noqa: E402

WARMUP_S = 0.5  # after the first round: discovery settles, as sim_node's start_delay_s
PROBE_PERIOD_S = 0.1  # until the ring closes, a probe round is sent this often
CLOSE_TIMEOUT_S = 30.0  # the ring must close within this, else the run fails
STALL_S = 30.0  # once closed, a round must come back within this (a lost message is
# repaired only at the writer's next heartbeat, seconds later)
RESULT = re.compile(r'(\d+) rounds in ([\d.]+) s, longest ([\d.]+) ms')


def hop(index, size):
    """The ring's topic into node ``index``: the graph's control-path type and QoS."""
    return dataclasses.replace(topics.SENSOR_CHARGE, name=f'/bench_ring/hop_{index % size}',
                               doc='relay ring (bench)')


SIDE = dataclasses.replace(topics.TIP_DISPLACEMENT_TRUE, name='/bench_ring/side',
                           doc='relay ring, off the ring (bench)')


class Relay(common.RigNode):
    """Forward every message to the next hop, decoded and re-encoded as the nodes do."""

    def __init__(self, index, size, **kwargs):
        super().__init__(f'ring_relay_{index}', **kwargs)
        self._next = self.scalar_publisher(hop(index + 1, size))
        self.subscribe_scalar(hop(index, size), self._forward)

    def _forward(self, stamp_ns, value, flag):
        self._next.publish(value, stamp_ns, flag)


class Listener(common.RigNode):
    """Receive the origin's message off the ring, and do nothing with it."""

    def __init__(self, index, **kwargs):
        super().__init__(f'ring_listener_{index}', **kwargs)
        self.subscribe_scalar(SIDE, self._receive)

    def _receive(self, stamp_ns, value, flag):
        pass


class Origin(common.RigNode):
    """Send one round at a time; count the rounds completed in ``seconds`` of wall time.

    Each round carries its number as the stamp; a round that is not the latest (a probe
    sent before the ring closed that still got round) is dropped, so exactly one message
    circulates. ``result`` is (rounds, wall s) when done, ``error`` a sentence if not.
    """

    def __init__(self, size, seconds, listeners, **kwargs):
        super().__init__('ring_origin', **kwargs)
        self.seconds, self.listeners = seconds, listeners
        self.result = self.error = None
        self._round = 0
        self._created = self._last_back = time.monotonic()
        self._first_back = self._counting_since = None
        self._counted, self._longest_s = 0, 0.0
        self._next = self.scalar_publisher(hop(1, size))
        self._side = self.scalar_publisher(SIDE) if listeners else None
        self.subscribe_scalar(hop(0, size), self._on_back)
        self.steady_timer(PROBE_PERIOD_S, self._watch)

    def _send(self):
        self._round += 1
        self._sent_at = time.monotonic()
        self._next.publish(0.0, self._round)

    def _on_back(self, stamp_ns, _value, _flag):
        if stamp_ns != self._round or self.finished.done():
            return
        now = self._last_back = time.monotonic()
        if self._first_back is None:
            self._first_back = now
        elif self._counting_since is None:
            if now - self._first_back >= WARMUP_S:
                self._counting_since = now
        else:
            self._counted += 1
            self._longest_s = max(self._longest_s, now - self._sent_at)
            if now - self._counting_since >= self.seconds:
                self.result = (self._counted, now - self._counting_since, self._longest_s * 1e3)
                self.finished.set_result(True)
                return
        self._send()
        if self._side:  # after the next round has left, as sim_node's observations
            self._side.publish(0.0, stamp_ns)

    def _watch(self):
        now = time.monotonic()
        if self.finished.done():
            return
        if self._first_back is None:
            if now - self._created > CLOSE_TIMEOUT_S:
                self._fail(f'the ring did not close within {CLOSE_TIMEOUT_S:g} s')
            elif self.count_subscribers(SIDE.name) >= self.listeners:  # all there, as sim_node
                self._send()
        elif now - self._last_back > STALL_S:
            self._fail(f'round {self._round} did not come back within {STALL_S:g} s')

    def _fail(self, sentence):
        self.error = sentence
        self.finished.set_result(True)


def run_role(role, size, listeners, seconds, index):
    """This process's part: 'origin', 'relay' or 'listener' ``index``, or 'all' nodes."""
    relays = {'relay': [index], 'all': range(1, size)}.get(role, [])
    side = {'listener': [index], 'all': range(1, listeners + 1)}.get(role, [])
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        origin = Origin(size, seconds, listeners) if role in ('origin', 'all') else None
        nodes = [*(Relay(i, size) for i in relays), *(Listener(i) for i in side),
                 *([origin] if origin else [])]
        common.spin_nodes(nodes)
    finally:
        rclpy.try_shutdown()
    if origin is None:
        return 0
    if origin.error:
        print(origin.error, file=sys.stderr)
        return 1
    print('%d rounds in %.3f s, longest %.3f ms' % origin.result)
    return 0


def rounds_per_s(ring, seconds, listeners=0, in_process=False):
    """Rounds per second of a ring of ``ring`` nodes with ``listeners`` off it, one
    process each or all in one process (``in_process``), and the longest round [s] (a
    stall shows there). Raises RuntimeError with the ring's own reason."""
    script = [sys.executable, os.path.abspath(__file__), '--ring', str(ring),
              '--listeners', str(listeners), '--seconds', str(seconds)]
    roles = [] if in_process else [('relay', i) for i in range(1, ring)] + [
        ('listener', i) for i in range(1, listeners + 1)]
    helpers = {f'{role} {i}': subprocess.Popen(
        script + ['--role', role, '--index', str(i)], stdout=subprocess.DEVNULL,
        start_new_session=True) for role, i in roles}
    output = tempfile.TemporaryFile('w+')  # a pipe could fill while we watch the others
    origin = subprocess.Popen(script + ['--role', 'all' if in_process else 'origin'],
                              stdout=output, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        while origin.poll() is None:  # a relay that dies would leave the origin waiting
            for name, proc in helpers.items():
                if proc.poll() is not None:
                    raise RuntimeError(f'{name} exited with {proc.returncode}')
            time.sleep(0.05)
    finally:
        stop_all({'origin': origin, **helpers})
    output.seek(0)
    text = output.read()
    found = RESULT.search(text)
    if origin.returncode or not found:
        raise RuntimeError((text.strip() or f'exit {origin.returncode}').splitlines()[-1])
    rounds, wall_s, longest_ms = found.groups()
    return int(rounds) / float(wall_s), float(longest_ms) / 1e3


def describe(ring, listeners, in_process):
    shape = f'{ring} nodes' + (f' + {listeners} off it' if listeners else '')
    where = 'in one process' if in_process else f'{ring + listeners} processes'
    return f'{shape}, {where}'


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--ring', type=int, default=4,
                        help='nodes in the ring, the origin included (>= 2)')
    parser.add_argument('--listeners', type=int, default=0,
                        help='nodes off the ring that receive one message per round')
    parser.add_argument('--seconds', type=float, default=5.0,
                        help='wall time counted, after the warm-up [s]')
    parser.add_argument('--in-process', action='store_true',
                        help='all nodes in one process on one executor')
    parser.add_argument('--role', choices=('origin', 'relay', 'listener', 'all'),
                        help=argparse.SUPPRESS)
    parser.add_argument('--index', type=int, default=1, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.ring < 2:
        parser.error(f'--ring {args.ring}: a ring needs at least 2 nodes')
    if args.listeners < 0:
        parser.error(f'--listeners {args.listeners}: must be >= 0')
    if not args.seconds > 0:
        parser.error(f'--seconds {args.seconds:g}: must be > 0')
    return args


def main(argv=None):
    args = parse_args(argv)
    if args.role:
        return run_role(args.role, args.ring, args.listeners, args.seconds, args.index)
    try:
        rate, longest_s = rounds_per_s(args.ring, args.seconds, args.listeners,
                                       args.in_process)
    except RuntimeError as error:
        print(f'relay ring: {error}', file=sys.stderr)
        return 1
    print(f'relay ring of {describe(args.ring, args.listeners, args.in_process)}: '
          f'{rate:.0f} rounds/s, longest round {longest_s * 1e3:.1f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())
