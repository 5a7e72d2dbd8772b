"""Offline replay: the recorded sensor voltages through the PPF core, with the parameters
in force at each sample, against the commands the controller sent.

The controller node is a thin adapter over :class:`shearpiezo_ros.ppf.SwitchedPPF`; this
runs the same object change by change and sample by sample, so the replayed commands of a
faithful recording are bit-identical to the recorded ones.
"""
import dataclasses

import numpy as np

from shearpiezo_ros.bag import ACTUATOR_COMMAND, SENSOR_VOLTAGE, BagError, parameters
from shearpiezo_ros.ppf import SwitchedPPF

CONTROLLER_NODE = '/ppf_controller'


@dataclasses.dataclass(frozen=True)
class Replay:
    """Per sensor sample: ``stamp_ns``, ``v_s`` [V], ``recorded`` and ``replayed``
    commands [V], and ``has_command``: whether the bag holds a recorded command for it
    (``recorded`` is NaN where it does not). Only samples with both commands are compared.
    """

    stamp_ns: np.ndarray
    v_s: np.ndarray
    recorded: np.ndarray
    replayed: np.ndarray
    has_command: np.ndarray

    def first_difference(self):
        """None if every recorded command is bit-identical to its replayed one, else
        (index, time from the first sample [s], recorded [V], replayed [V]) of the first
        that is not."""
        differs = self.has_command & (self.recorded.view(np.int64)
                                      != self.replayed.view(np.int64))
        if not differs.any():
            return None
        k = int(np.argmax(differs))
        return k, self.time_s(k), float(self.recorded[k]), float(self.replayed[k])

    def time_s(self, k):
        """Time of sample ``k`` from the first sample [s]."""
        return (int(self.stamp_ns[k]) - int(self.stamp_ns[0])) * 1e-9

    def without_command(self):
        """(how many of the last samples have no recorded command: the bag ends between a
        sample's V_s and its command, as a killed or cut recording may; the indices of the
        samples before those that have none: commands the bag lost). Neither is compared."""
        present = np.flatnonzero(self.has_command)
        complete = int(present[-1]) + 1 if len(present) else 0
        return len(self.v_s) - complete, np.flatnonzero(~self.has_command[:complete]).tolist()


def replay_bag(bag, node=CONTROLLER_NODE):
    """Replay ``bag`` (an open :class:`~shearpiezo_ros.bag.reader.Bag`); see :class:`Replay`.

    Raises
    ------
    BagError
        If the bag lacks the sensor voltage, the commands or the controller's parameters.
    """
    read = bag.scalars_many([SENSOR_VOLTAGE, ACTUATOR_COMMAND])
    sensor, command = read[SENSOR_VOLTAGE], read[ACTUATOR_COMMAND]
    node_changes = [c for c in parameters.changes(bag) if c.node == node]
    if not node_changes or not node_changes[0].initial:
        raise BagError(f'{bag.path}: no initial parameter values of {node} in '
                       f'{parameters.PARAMETER_LOG}')
    if len(sensor.stamp_ns) == 0:
        raise BagError(f'{bag.path}: no message on {SENSOR_VOLTAGE}')
    values = dict(node_changes[0].values)
    model = SwitchedPPF(values)
    replayed = np.empty(len(sensor.value))
    start = 0
    for change in [*node_changes[1:], None]:
        stop = len(sensor.stamp_ns) if change is None else int(
            np.searchsorted(sensor.stamp_ns, change.stamp_ns, 'left'))
        if stop > start:
            replayed[start:stop] = model.block(sensor.value[start:stop])
            start = stop
        if change is not None:
            values = {**values, **change.values}
            model.apply(values)
    recorded, has_command = _aligned(command, sensor.stamp_ns)
    return Replay(sensor.stamp_ns, sensor.value, recorded, replayed, has_command)


def _aligned(series, stamps_ns):
    """(``series.value`` at each of ``stamps_ns``, NaN where it has no sample; whether it
    has one)."""
    out = np.full(len(stamps_ns), np.nan)
    hit = np.zeros(len(stamps_ns), dtype=bool)
    if len(series.stamp_ns):
        order = np.argsort(series.stamp_ns, kind='stable')
        at = np.clip(np.searchsorted(series.stamp_ns[order], stamps_ns), 0, len(order) - 1)
        hit = series.stamp_ns[order][at] == stamps_ns
        out[hit] = series.value[order][at[hit]]
    return out, hit
