"""Unit white noise addressed by sample index: sample k depends only on the seed and k.

A node that misses a message, joins late or restarts still draws the same value for the
same sample, so lockstep runs stay bit-identical. The noise is drawn in fixed blocks, each
from its own stream keyed by (seed, block index).
"""
import math

import numpy as np

BLOCK = 4096


class SeededNoise:
    def __init__(self, seed):
        self.seed = int(seed)
        self._cache = (None, None)  # (block index, samples)
        # (first sample, samples as floats) of the block at() serves; inf: none yet
        self._floats = (math.inf, [])

    def at(self, k):
        """Standard normal value of sample ``k`` (int >= 0), a float."""
        first, values = self._floats
        if not first <= k < first + BLOCK:
            block = k // BLOCK
            first, values = block * BLOCK, self._block(block).tolist()
            self._floats = (first, values)
        return values[k - first]

    def at_indices(self, k):
        """Standard normal values of the samples ``k`` (integer array)."""
        k = np.asarray(k)
        out = np.empty(k.shape)
        for block in np.unique(k // BLOCK):
            in_block = k // BLOCK == block
            out[in_block] = self._block(int(block))[k[in_block] % BLOCK]
        return out

    def _block(self, block):
        cached_block, samples = self._cache
        if cached_block != block:
            samples = np.random.default_rng([self.seed, block]).standard_normal(BLOCK)
            self._cache = (block, samples)
        return samples
