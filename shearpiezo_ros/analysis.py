"""Analyses of recorded signals (ROS-free): amplitudes, digests of runs, latency counts."""
import hashlib
import math

import numpy as np


def steady_amplitude(time_s, signal, start_s, stop_s):
    """Amplitude of a steady sinusoid in [start_s, stop_s): sqrt(2) x rms about the mean.

    Parameters
    ----------
    time_s, signal : array_like, shape (n,)
        Sample times [s] and values (any unit); NaN samples (e.g. laser out of range) are
        left out.
    """
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(signal, dtype=float)
    window = x[(t >= start_s) & (t < stop_s) & np.isfinite(x)]
    if window.size < 2:
        raise ValueError(f'no samples between {start_s} s and {stop_s} s')
    return float(np.sqrt(2.0) * np.std(window))


def digest(*arrays):
    """sha256 of the float64 bytes of ``arrays``: equal digests mean bit-identical runs."""
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


class LatencyHistogram:
    """Latencies [s] counted in bins of ``resolution_s`` up to ``limit_s`` (longer ones in
    the last bin): adding costs the same at any run length, and a percentile query stays
    well under a sample period (sorting a 20 000-sample window took 2 ms and stalled the
    loop it was measuring).
    """

    def __init__(self, resolution_s=1e-6, limit_s=0.05):
        if not 0 < resolution_s < limit_s:
            raise ValueError(f'need 0 < resolution_s < limit_s, got {resolution_s}, {limit_s}')
        self.resolution_s = float(resolution_s)
        self.counts = np.zeros(int(math.ceil(limit_s / resolution_s)) + 1, dtype=np.int64)
        self.count = 0

    def add(self, latency_s):
        self.counts[min(max(int(latency_s / self.resolution_s), 0), len(self.counts) - 1)] += 1
        self.count += 1

    def percentile(self, q):
        """Upper edge [s] of the bin holding the ``q``-th percentile (0 < q <= 100):
        at most one resolution above the exact value; None before the first latency."""
        if not 0 < q <= 100:
            raise ValueError(f'q must be in (0, 100], got {q!r}')
        if not self.count:
            return None
        rank = max(1, math.ceil(q / 100 * self.count))
        return (int(np.searchsorted(np.cumsum(self.counts), rank)) + 1) * self.resolution_s
