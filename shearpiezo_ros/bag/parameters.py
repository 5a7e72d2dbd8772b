"""The parameter values in force at each sample, from a bag's parameter log.

Every rig node publishes on ``/rig/parameter_log`` (rcl_interfaces/msg/ParameterEvent): at
start all its values in ``new_parameters`` with stamp 0 (in force from the first sample),
then each accepted change in ``changed_parameters``, stamped with the sample from which the
change acts (a node that is not driven by samples stamps it with its clock).
"""
import bisect
import dataclasses

from shearpiezo_ros.bag import PARAMETER_LOG, BagError

PARAMETER_EVENT_TYPE = 'rcl_interfaces/msg/ParameterEvent'
# rcl_interfaces/msg/ParameterType -> the ParameterValue field holding the value
_VALUE_FIELDS = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
                 5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
                 8: 'double_array_value', 9: 'string_array_value'}


def value_of(parameter_value):
    """The Python value of a decoded rcl_interfaces/msg/ParameterValue (None if unset)."""
    field = _VALUE_FIELDS.get(parameter_value.type)
    if field is None:
        return None
    value = getattr(parameter_value, field)
    return value.tolist() if hasattr(value, 'tolist') else value


@dataclasses.dataclass(frozen=True)
class Change:
    """Values of ``node`` that act from sample stamp ``stamp_ns``; ``initial`` at start."""

    stamp_ns: int
    node: str
    values: dict
    initial: bool


def changes(bag):
    """Every :class:`Change` in the bag, in stamp order (a stable sort keeps log order)."""
    bag.require(PARAMETER_LOG, PARAMETER_EVENT_TYPE)
    found = []
    for _, event in bag.messages(PARAMETER_LOG):
        stamp = event.stamp.sec * 1_000_000_000 + event.stamp.nanosec
        for params, initial in ((event.new_parameters, True),
                                (event.changed_parameters, False)):
            if len(params):
                found.append(Change(stamp, event.node,
                                    {p.name: value_of(p.value) for p in params}, initial))
    return sorted(found, key=lambda c: c.stamp_ns)


class Timeline:
    """The parameter values of one node at any sample stamp.

    Parameters
    ----------
    node_changes : list of Change
        One node's changes in stamp order, the first being its initial values.
    """

    def __init__(self, node, node_changes):
        if not node_changes or not node_changes[0].initial:
            raise BagError(f'no initial parameter values of {node} in the parameter log')
        self.node = node
        self.stamps_ns, self.states, values = [], [], {}
        for change in node_changes:
            values = {**values, **change.values}
            self.stamps_ns.append(change.stamp_ns)
            self.states.append(values)

    def at(self, stamp_ns):
        """{name: value} in force at the sample stamped ``stamp_ns``."""
        return self.states[max(bisect.bisect_right(self.stamps_ns, stamp_ns) - 1, 0)]

    def change_stamps(self):
        """Stamps [ns] after the start at which some value changed."""
        return self.stamps_ns[1:]


def timeline(bag, node):
    """The :class:`Timeline` of ``node`` ('/ppf_controller') from ``bag``."""
    return Timeline(node, [c for c in changes(bag) if c.node == node])
