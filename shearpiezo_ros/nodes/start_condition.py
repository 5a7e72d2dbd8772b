"""When a source of messages (sim_node, bag_player) may send its first one: once the nodes
named in its ``wait_for_subscribers`` (bag recorders) cannot miss it.

Discovery is pairwise: that the source sees a recorder says nothing of whether the
controller's or the driver's publishers are matched to it yet (on a loaded machine that has
lagged by seconds). So a recorder answers on its ``~/matched`` service how many publishers
each of its subscriptions is matched to, and it is ready when every count reaches the
publishers the source itself sees on that topic: the source's view of the graph is the
complete one once its loop is up. A named node without that service counts as ready once
its subscriptions are discovered.
"""
import json
import time

from rclpy.node import NodeNameNonExistentError

from shearpiezo_ros import topics

MATCHED = topics.RECORDER_MATCHED
# A recorder may answer before it has discovered the asker's reply reader ("failed to send
# response"), and that answer is lost: ask again after this long [s] (the question is
# idempotent).
RESEND_S = 1.0


class NamedSubscribers:
    """Readiness of ``names`` as seen from ``node``; poll :meth:`ready` from a timer."""

    def __init__(self, node, names):
        self.node = node
        self.suffix = MATCHED.name.removeprefix('~')
        self.clients = {n: node.create_client(MATCHED.type, f'/{n}{self.suffix}')
                        for n in names}
        self.counts = {}  # name -> {topic: matched publishers}, from the latest answer
        self.asking = {}  # name -> (pending future, steady time it was asked)
        self.unready = set(self.clients)  # as the latest ready() found them

    def ready(self):
        self.unready = {name for name in self.clients if not self._ready(name)}  # asks each
        return not self.unready

    def unready_detail(self):
        """Why the nodes the latest :meth:`ready` found unready are so, in words."""
        parts = []
        for name in sorted(self.unready):
            counts = self.counts.get(name)
            if counts is None:
                seen = name in self.node.get_node_names()
                parts.append(f'{name} has not said what it matched' if seen
                             else f'{name} is not on the graph')
                continue
            parts += [f'{name} matched {matched} of the {seen} publishers of {topic}'
                      for topic, matched, seen in self._short(counts)]
        return '; '.join(parts)

    def _short(self, counts):
        """(topic, matched, seen) of each topic of a recorder's answer whose matched
        publishers fall short of those this node sees, by topic."""
        short = []
        for topic, matched in sorted(counts.items()):
            seen = self.node.count_publishers(topic)
            if matched < seen:
                short.append((topic, matched, seen))
        return short

    def _ready(self, name):
        counts = self.counts.get(name)
        if counts is not None and not self._short(counts):
            return True
        if self.clients[name].service_is_ready():
            self._ask(name)
            return False
        return self._subscribing_without_service(name)

    def _ask(self, name):
        pending, asked_at = self.asking.get(name, (None, None))
        if pending is not None:
            if time.monotonic() - asked_at < RESEND_S:
                return
            self.clients[name].remove_pending_request(pending)  # its answer was lost
        future = self.clients[name].call_async(MATCHED.type.Request())
        self.asking[name] = (future, time.monotonic())
        future.add_done_callback(lambda f: self._answered(name, f))

    def _answered(self, name, future):
        if self.asking.get(name, (None,))[0] is future:
            del self.asking[name]
        try:
            self.counts[name] = json.loads(future.result().message)
        except (ValueError, AttributeError, TypeError):  # not a recorder's answer
            self.counts.pop(name, None)

    def _subscribing_without_service(self, name):
        """A node announces all its endpoints at once."""
        try:
            services = self.node.get_service_names_and_types_by_node(name, '/')
            return bool(self.node.get_subscriber_names_and_types_by_node(name, '/')) and \
                not any(s == f'/{name}{self.suffix}' for s, _ in services)
        except NodeNameNonExistentError:
            return False
