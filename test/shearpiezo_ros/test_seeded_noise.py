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
