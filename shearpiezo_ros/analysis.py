"""Analyses of recorded signals (ROS-free): amplitudes and digests of runs."""
import hashlib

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
