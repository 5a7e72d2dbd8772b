"""bag_recorder: every topic of the run into a rosbag2 bag (MCAP or sqlite3), via rosbags.

Subscriptions are raw: the serialized bytes go into the bag as they arrive, never built
into Python messages. Log times are sample times: the stamp of each control-path message
(and of the parameter log), and for every other message the latest sample stamp seen, so a
bag's timeline is the simulation's (or the DAQ's) in lockstep and in real time alike.
SIGINT or SIGTERM (or ``duration_s`` of bag time) closes a complete bag.
"""
import json
import struct
import sys
import time

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, \
    QosReliability, QosTime

from rclpy.qos import HistoryPolicy, QoSProfile

from shearpiezo_ros import cdr, topics
from shearpiezo_ros.bag import BagError
from shearpiezo_ros.bag.store import BagWriter
from shearpiezo_ros.nodes.common import RigNode, main_for

DEFAULT_TOPICS = (*topics.ALL_TOPICS, topics.PARAMETER_EVENTS, topics.ROSOUT)
# Messages whose log time is their own stamp (the first field of these types).
SAMPLE_STAMPED = {topics.CLOCK.name, topics.SAMPLE_CLOCK.name, topics.PARAMETER_LOG.name,
                  *(t.name for t in topics.ALL_TOPICS if t.type.__name__ == 'Vector3Stamped')}
_STAMP = struct.Struct('<iI')
HISTORY_DEPTH = 20000  # samples per topic: 10 s at 2 kHz
DRAIN_S, QUIET_S = 10.0, 0.05  # at stop: take queued messages until none came for QUIET_S


class BagRecorder(RigNode):
    def __init__(self, **kwargs):
        super().__init__('bag_recorder', **kwargs)
        self.declare('output', '', 'bag directory (default: rosbag2_<date>-<time> here)',
                     read_only=True)
        self.declare('storage', 'mcap', "'mcap' or 'sqlite3'", read_only=True)
        self.declare('metadata_version', 9, 'metadata.yaml version: 9 (Jazzy, Kilted) or 8 '
                     '(Humble)', read_only=True, bounds=(8, 9))
        self.declare('duration_s', 0.0, 'bag time to record, then close (0: until stopped)',
                     read_only=True, bounds=(0.0, 1e9))
        self.declare('topics', '', 'comma-separated topic names (empty: every topic of the '
                     'graph, /parameter_events and /rosout)', read_only=True)
        self.declare('overwrite', False, 'replace an existing bag at output', read_only=True)
        v = self.values()
        chosen = _chosen_topics(v['topics'])
        output = v['output'] or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        self.writer = BagWriter(output, v['storage'], v['metadata_version'], v['overwrite'])
        self.duration_ns = int(v['duration_s'] * 1e9)
        self.first_ns = None
        self.latest_ns = 0
        # What lockstep sim_node waits for: the sample up to which every per-sample topic is
        # written (not /clock, sent every few samples; not the parameter log, whose stamps
        # may be a node's own clock).
        paced = [t for t in chosen if t.name in SAMPLE_STAMPED - {topics.CLOCK.name,
                                                                  topics.PARAMETER_LOG.name}]
        self.progress = self.publisher(topics.RECORDER_PROGRESS) if paced else None
        self.written_ns, self.acknowledged_ns = {}, -1  # latest stamp per paced topic
        self._subscriptions = [self._record(topic, topic in paced) for topic in chosen]
        self.create_service(topics.RECORDER_MATCHED.type, topics.RECORDER_MATCHED.name,
                            self._matched)
        self.get_logger().info(f'recording {len(chosen)} topics to {self.writer.path}')

    def _record(self, topic, paced):
        connection = self.writer.add_topic(topic.name, _msgtype(topic.type), [_qos(topic.qos)])
        write, written = self.writer.write, self.written_ns
        if topic.name in SAMPLE_STAMPED:
            def receive(data):
                sec, nanosec = _STAMP.unpack_from(data, 4)
                t = sec * 1_000_000_000 + nanosec
                write(connection, t, data)
                if paced:
                    written[topic.name] = t
                    self._acknowledge()
                if t > self.latest_ns:
                    self._advance(t)
        else:
            def receive(data):
                write(connection, self.latest_ns, data)
        return self.create_subscription(topic.type, topic.name, receive, _deep(topic.qos),
                                        raw=True)

    def _matched(self, _request, response):
        """The publishers each subscription is matched to (a run's source compares them
        with the publishers it sees before its first sample)."""
        response.success = True
        response.message = json.dumps({s.topic_name: s.get_publisher_count()
                                       for s in self._subscriptions})
        return response

    def _acknowledge(self):
        """Tell lockstep sim_node each sample up to which every per-sample topic is written,
        so that it never runs further ahead than the publishers' histories hold (a recorder
        stalled on a loaded machine then pauses the run instead of losing samples)."""
        written_ns = min(self.written_ns.values())
        if written_ns > self.acknowledged_ns:
            self.acknowledged_ns = written_ns
            self.progress.publish(cdr.pack_clock(written_ns))

    def _advance(self, t_ns):
        self.latest_ns = t_ns
        if self.first_ns is None:
            self.first_ns = t_ns
        if self.duration_ns and t_ns - self.first_ns >= self.duration_ns \
                and not self.finished.done():
            self.finished.set_result(True)

    def on_shutdown(self):
        """Take what is still queued (the last samples of a run that just ended), then
        close the bag (index, summary, metadata.yaml); what arrives later is dropped."""
        deadline = time.monotonic() + DRAIN_S
        while time.monotonic() < deadline:
            before = sum(self.writer.counts.values())
            self.executor.spin_once(timeout_sec=QUIET_S)
            if sum(self.writer.counts.values()) == before:
                break
        for subscription in self._subscriptions:
            self.destroy_subscription(subscription)
        self.writer.close()
        self.get_logger().info(f'closed {self.writer.path}: {sum(self.writer.counts.values())} '
                               f'messages on {len(self.writer.counts)} topics')


def _chosen_topics(text):
    known = {t.name: t for t in DEFAULT_TOPICS}
    names = [n.strip() for n in text.split(',') if n.strip()]
    for name in names:
        if name not in known:
            raise BagError(f'topic {name}: not a topic of the rig graph (known: '
                           f'{", ".join(sorted(known))})')
    return [known[n] for n in names] if names else list(DEFAULT_TOPICS)


def _deep(profile):
    """``profile`` with a history deep enough to ride out a stall of the recorder.

    A reliable sample counts as delivered once it is in the subscription's history, which
    Fast DDS fills from its own threads; only the history's depth bounds how long this
    process's Python may be busy (closing a chunk, a slow machine) before samples are lost.
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(profile.depth, HISTORY_DEPTH),
                      reliability=profile.reliability, durability=profile.durability)


def _msgtype(cls):
    """'pkg/msg/Type' of an rclpy message class."""
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


def _qos(profile):
    """An rclpy QoSProfile as rosbags stores it in the bag's offered_qos_profiles."""
    def time_of(duration):
        sec, nsec = divmod(duration.nanoseconds, 1_000_000_000)
        return QosTime(sec, nsec)
    return Qos(QosHistory(int(profile.history)), profile.depth,
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               time_of(profile.deadline), time_of(profile.lifespan),
               QosLiveliness(int(profile.liveliness)),
               time_of(profile.liveliness_lease_duration),
               profile.avoid_ros_namespace_conventions)


def main(args=None):
    try:
        main_for(BagRecorder, args=args)
    except BagError as error:
        print(f'bag_recorder: error: {error}', file=sys.stderr)
        sys.exit(2)


if __name__ == '__main__':
    main()
