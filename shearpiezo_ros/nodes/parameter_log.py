"""Each node's parameters on ``/rig/parameter_log``, with the sample from which they act.

A ``/parameter_events`` stamp is the node's clock when the change was accepted; across
processes the sample the change first acts on is a few samples later. A node whose
parameters act per sample (``SAMPLE_STAMPED_PARAMETERS``) holds an accepted change until
its next sample and publishes it with that sample's stamp; other nodes publish at once,
stamped with their clock. The values at start go out with stamp 0 (the first sample), on a
TRANSIENT_LOCAL topic, so a recorder that joins later still gets them.
"""
from rcl_interfaces.msg import ParameterEvent

from shearpiezo_ros import topics


class ParameterLog:
    """Publishes ``node``'s values now and every accepted change after."""

    def __init__(self, node):
        self._node = node
        self._publisher = node.publisher(topics.PARAMETER_LOG)
        self._by_sample = node.SAMPLE_STAMPED_PARAMETERS
        self._pending = []
        names = node.list_parameters([], 0).names
        self._publish(0, new=node.get_parameters(names))

    def accepted(self, changes):
        """Called with the rclpy Parameters of a change that was accepted."""
        if self._by_sample:
            self._pending.append(list(changes))
        else:
            self._publish(self._node.get_clock().now().nanoseconds, changed=changes)

    def at_sample(self, stamp_ns):
        """The node is about to process the sample stamped ``stamp_ns`` [ns]."""
        if self._pending:
            for changes in self._pending:
                self._publish(stamp_ns, changed=changes)
            self._pending = []

    def _publish(self, stamp_ns, new=(), changed=()):
        event = ParameterEvent(node=self._node.get_fully_qualified_name(),
                               new_parameters=[p.to_parameter_msg() for p in new],
                               changed_parameters=[p.to_parameter_msg() for p in changed])
        event.stamp.sec, event.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self._publisher.publish(event)
