"""bag_player: republish a bag's topics with their original timing, or in lockstep.

Timed playback sends each message when ``(log time - first log time) / rate`` has passed on
the steady clock and, if the bag has no /clock of its own, a /clock at the bag time every
tick, so nodes on sim time follow the bag. Lockstep playback sends each /sensor/voltage
sample (with everything logged up to its time) once the live controller has answered the
previous one on /controller/actuator_command; before the sample from which a recorded
parameter change acted, it sets that change on the live node (``parameter_nodes``), so a
live controller sees the run's parameters at the run's samples.
"""
import sys
import time

from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from shearpiezo_ros import cdr, topics
from shearpiezo_ros.bag import BagError, playback
from shearpiezo_ros.bag.reader import open_bag
from shearpiezo_ros.nodes.common import RigNode, main_for

TICK_S = 0.001
KNOWN = {t.name: t for t in (*topics.ALL_TOPICS, topics.PARAMETER_EVENTS, topics.ROSOUT)}


class BagPlayer(RigNode):
    def __init__(self, **kwargs):
        super().__init__('bag_player', **kwargs)
        self.declare('bag', '', 'the bag to play (directory, .mcap or .db3)', read_only=True)
        self.declare('rate', 1.0, 'speed factor of timed playback', read_only=True,
                     bounds=(1e-3, 1e3))
        self.declare('loop', False, 'start again at the end', read_only=True)
        self.declare('topics', '', 'comma-separated topics (empty: all the bag has; in '
                     'lockstep: /sensor/voltage)', read_only=True)
        self.declare('lockstep', False, 'send a sample when the live controller has answered '
                     'the previous one', read_only=True)
        self.declare('parameter_nodes', '/ppf_controller', 'comma-separated nodes whose '
                     'recorded parameters lockstep playback sets live', read_only=True)
        self.declare('start_delay_s', 1.0, 'timed playback: wait this long for discovery, '
                     'then until every discovered subscriber is matched [s]', read_only=True,
                     bounds=(0.0, 60.0))
        self.declare_wait_for_subscribers('playback starts')
        v = self.values()
        self.start_after = time.monotonic() + v['start_delay_s']
        self.bag = open_bag(v['bag'])
        if self.bag.damage:
            self.get_logger().warn(f'{self.bag.path}: {self.bag.damage}')
        names = [n.strip() for n in v['topics'].split(',') if n.strip()] or (
            [playback.LOCKSTEP_INPUT] if v['lockstep'] else sorted(self.bag.topics))
        if v['lockstep']:
            playback.check_lockstep(self.bag, names)
        self.messages = playback.schedule(self.bag, names)
        if not self.messages:
            raise BagError(f'{self.bag.path}: no message on {", ".join(names)}')
        self.publishers_by_topic = {name: self._publisher(name) for name in names}
        self.rate, self.loop = v['rate'], v['loop']
        self.index = 0
        self.sent = 0
        if v['lockstep']:
            nodes = [n.strip() for n in v['parameter_nodes'].split(',') if n.strip()]
            self.changes, initial = playback.lockstep_changes(self.bag, nodes)
            self.waiting_for = None  # the stamp of the sample whose answer is awaited
            self.setting = 0  # parameter requests not yet answered
            self.subscribe_scalar(topics.ACTUATOR_COMMAND, self._on_answer)
            self._set_parameters(list(initial.items()), read_only_ok=True)
            self.steady_timer(0.01, self._lockstep_start)
        else:
            self.own_clock = topics.CLOCK.name not in names and self.publisher(topics.CLOCK)
            self.started_at = None
            self.steady_timer(TICK_S, self._tick)

    def _publisher(self, name):
        if name in KNOWN:
            return self.publisher(KNOWN[name])
        raise BagError(f'{self.bag.path}: topic {name} is not a topic of the rig graph')

    # -- timed -----------------------------------------------------------------------
    def _tick(self):
        now = time.monotonic()
        if self.started_at is None:
            if now < self.start_after or \
                    not self.subscribers_ready(self.publishers_by_topic.values()):
                return  # a message sent before a subscriber is matched is lost to it
            self.started_at = now
        t0 = self.messages[0][0]
        bag_now = t0 + int((now - self.started_at) * self.rate * 1e9)
        while self.index < len(self.messages) and self.messages[self.index][0] <= bag_now:
            self._send(self.messages[self.index])
        if self.own_clock:
            self.own_clock.publish(cdr.pack_clock(max(bag_now, 0)))
        if self.index == len(self.messages):
            self._at_end()

    def _send(self, message):
        _, name, data = message
        self.publishers_by_topic[name].publish(data)
        self.index += 1
        self.sent += 1

    def _at_end(self):
        if self.loop:
            self.index, self.started_at = 0, None
        elif not self.finished.done():
            self.get_logger().info(f'played {self.sent} messages from {self.bag.path}')
            self.finished.set_result(True)

    # -- lockstep --------------------------------------------------------------------
    def _lockstep_start(self):
        """Wait until the controller listens and the initial parameters are set."""
        if self.waiting_for is None and not self.setting and self.index == 0 and \
                self.count_subscribers(playback.LOCKSTEP_INPUT) and \
                self.count_publishers(topics.ACTUATOR_COMMAND.name) and \
                self.subscribers_ready(self.publishers_by_topic.values()):
            self.waiting_for = -1
            self._next_sample()

    def _on_answer(self, stamp_ns, _value, _flag):
        if stamp_ns == self.waiting_for:
            self._next_sample()

    def _next_sample(self):
        """Send everything up to and including the next V_s sample."""
        while self.index < len(self.messages):
            t, name, _ = self.messages[self.index]
            if name == playback.LOCKSTEP_INPUT:
                stamp = cdr.unpack_scalar(self.messages[self.index][2])[0]
                if stamp in self.changes and not self.setting:
                    self._set_parameters(self.changes.pop(stamp))
                    return  # continue once the change is accepted
                if self.setting:
                    return
                self.waiting_for = stamp
                self._send(self.messages[self.index])
                return
            self._send(self.messages[self.index])
        self._at_end()

    def _set_parameters(self, changes, read_only_ok=False):
        """Send each (node, {name: value}) of ``changes`` to the live node."""
        for node, values in changes:
            client = self.create_client(SetParameters, f'{node}/set_parameters')
            if not client.wait_for_service(timeout_sec=5.0):
                raise BagError(f'{node} is not running: cannot set its recorded parameters')
            request = SetParameters.Request(parameters=[
                Parameter(k, value=v).to_parameter_msg() for k, v in values.items()
                if not (read_only_ok and k in _READ_ONLY_AT_START)])
            self.setting += 1
            client.call_async(request).add_done_callback(self._parameters_set)

    def _parameters_set(self, future):
        self.setting -= 1
        failed = [r.reason for r in future.result().results if not r.successful]
        if failed:
            self.get_logger().warn(f'recorded parameters refused: {"; ".join(failed)}')
        if not self.setting and self.waiting_for is not None:
            self._next_sample()


# Fixed at start on every rig node: a live node must have been started with them.
_READ_ONLY_AT_START = {'executor', 'sample_rate_hz', 'model_file', 'output_limit_v',
                       'use_sim_time', 'backend', 'start_type_description_service'}


def main(args=None):
    try:
        main_for(BagPlayer, args=args)
    except (BagError, FileNotFoundError) as error:
        print(f'bag_player: error: {error}', file=sys.stderr)
        sys.exit(2)


if __name__ == '__main__':
    main()
