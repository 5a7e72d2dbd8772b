"""What a player sends and when, without rclpy: the chosen topics merged in log-time order,
and the waits of lockstep playback."""
import heapq

from shearpiezo_ros.bag import ACTUATOR_COMMAND, SENSOR_VOLTAGE, BagError, parameters
from shearpiezo_ros.bag.reader import SCALAR_TYPE

LOCKSTEP_INPUT, LOCKSTEP_ANSWER = SENSOR_VOLTAGE, ACTUATOR_COMMAND


def schedule(bag, names):
    """[(log time ns, topic, bytes), ...] of topics ``names``, merged by log time (stable:
    equal times keep each topic's order, topics in the order of ``names``)."""
    for name in names:
        bag.require(name)
    streams = [[(t, i, name, data) for t, data in bag.raw(name)] for i, name in
               enumerate(names)]
    return [(t, name, data) for t, _, name, data in heapq.merge(*streams)]


def lockstep_changes(bag, nodes):
    """{sample stamp ns: [(node, {name: value}), ...]} of the recorded changes of ``nodes``
    after the start, and {node: initial values}: what a lockstep player sets on the live
    nodes before the sample from which each change acted."""
    if parameters.PARAMETER_LOG not in bag.topics:
        return {}, {}
    at, initial = {}, {}
    for change in parameters.changes(bag):
        if change.node not in nodes:
            continue
        if change.initial:
            initial[change.node] = change.values
        else:
            at.setdefault(change.stamp_ns, []).append((change.node, change.values))
    return at, initial


def check_lockstep(bag, names):
    """The bag can drive a live controller sample by sample: the chosen topics ``names``
    include the samples that set the pace (the others go along with them), and not the
    answers, which the live controller sends (a second source of commands)."""
    bag.require(LOCKSTEP_INPUT, SCALAR_TYPE)
    if LOCKSTEP_INPUT not in names:
        raise BagError(f'lockstep playback sends {LOCKSTEP_INPUT} sample by sample, each when '
                       'the controller has answered the previous one: the topics must include '
                       f'it (given: {", ".join(names)})')
    if LOCKSTEP_ANSWER in names:
        raise BagError(f'lockstep playback takes {LOCKSTEP_ANSWER} from the live controller; '
                       'it does not also play the recorded one')
