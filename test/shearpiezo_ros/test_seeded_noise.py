"""Tests of shearpiezo_ros.seeded_noise: the value of sample k is the seed's and k's."""
import numpy as np
from hypothesis import given, strategies as st

from shearpiezo_ros.seeded_noise import BLOCK, SeededNoise


@given(seed=st.integers(0, 2 ** 32), ks=st.lists(st.integers(0, 5 * BLOCK), max_size=40))
def test_a_sample_is_its_value_among_any_indices_whatever_came_before(seed, ks):
    # one sample at a time, jumping between blocks, gives the very bits of the array path
    noise, fresh = SeededNoise(seed), SeededNoise(seed)
    values = [noise.at(k) for k in ks]
    assert all(type(v) is float for v in values)
    expected = fresh.at_indices(np.array(ks, dtype=int))
    assert np.array(values, dtype=float).tobytes() == expected.tobytes()


def test_noise_drawn_ahead_is_the_noise_drawn_on_demand():
    """prepare() moves the draws out of a real-time loop's periods, not the values."""
    ahead, on_demand = SeededNoise(3), SeededNoise(3)
    ahead.prepare(3 * BLOCK + 5)
    ks = [0, 1, BLOCK - 1, BLOCK, 2 * BLOCK + 7, 3 * BLOCK + 4, 5 * BLOCK]
    assert [ahead.at(k) for k in ks] == [on_demand.at(k) for k in ks]
