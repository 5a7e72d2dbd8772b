"""A pytest helper that turns any recorded bag into a regression test of the controller."""
from shearpiezo_ros.bag.reader import open_bag
from shearpiezo_ros.bag.replay import CONTROLLER_NODE, replay_bag


def assert_replay_matches(bag_path, node=CONTROLLER_NODE):
    """Assert that the PPF core, fed the bag's V_s with the parameters in force at each
    sample, reproduces every recorded command bit for bit.

    Raises
    ------
    AssertionError
        Naming the first differing sample, its time from the first sample and both values.
    """
    bag = open_bag(bag_path)
    assert bag.damage is None, f'{bag_path}: {bag.damage}'
    replay = replay_bag(bag, node)
    difference = replay.first_difference()
    if difference is not None:
        k, t_s, recorded, replayed = difference
        raise AssertionError(
            f'{bag_path}: command of sample {k} (t = {t_s:.6f} s) differs: recorded '
            f'{recorded!r} V, replayed {replayed!r} V ({len(replay.v_s)} samples)')
    return replay
