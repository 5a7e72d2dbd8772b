"""An in-process recorder of stamped scalar topics (used by the demo and the benchmarks)."""
import numpy as np
from rclpy.node import Node
from rclpy.task import Future

from shearpiezo_ros import topics


class ScalarRecorder(Node):
    """Subscribe to stamped scalar topics; keep (time [s], value) per topic."""

    def __init__(self, recorded, name='shearpiezo_recorder', **kwargs):
        super().__init__(name, **kwargs)
        self.samples = {t.name: [] for t in recorded}
        self.finished = Future()  # never done: the recorder runs as long as the graph
        for topic in recorded:
            self.create_subscription(topic.type, topic.name, self._keep(topic.name), topic.qos)

    def _keep(self, name):
        rows = self.samples[name]
        return lambda msg: rows.append((topics.stamp_ns(msg) * 1e-9, msg.vector.x))

    def arrays(self, topic):
        """(time_s, values) of ``topic``, sorted by time, as float64 arrays."""
        rows = sorted(self.samples[topic.name])
        data = np.array(rows, dtype=float).reshape(-1, 2)
        return data[:, 0], data[:, 1]

    def on_shutdown(self):
        """Nothing to release."""
