"""shearpiezo_ros.analysis: latency percentiles from the histogram against the exact ones."""
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from shearpiezo_ros.analysis import LatencyHistogram

latencies = st.lists(st.floats(min_value=0.0, max_value=0.049), min_size=1, max_size=300)


@given(latencies, st.floats(min_value=0.1, max_value=100.0))
def test_percentile_is_the_exact_one_to_within_one_bin(values, q):
    histogram = LatencyHistogram(resolution_s=1e-6, limit_s=0.05)
    for value in values:
        histogram.add(value)
    exact = sorted(values)[max(1, math.ceil(q / 100 * len(values))) - 1]
    assert exact - 1e-12 <= histogram.percentile(q) <= exact + 1e-6 + 1e-12
    assert histogram.count == len(values)


def test_latencies_beyond_the_limit_land_in_the_last_bin_and_empty_gives_none():
    histogram = LatencyHistogram(resolution_s=1e-3, limit_s=0.01)
    assert histogram.percentile(50) is None
    histogram.add(5.0)
    assert histogram.percentile(100) == pytest.approx(0.011)


@pytest.mark.parametrize('q', [0, -1, 100.5])
def test_percentile_outside_0_100_is_refused(q):
    with pytest.raises(ValueError, match='q must be'):
        LatencyHistogram().percentile(q)
