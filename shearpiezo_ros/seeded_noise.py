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
        self._drawn = {}  # block index -> its samples as floats, drawn ahead by prepare()

    def prepare(self, samples):
        """Draw the blocks of samples ``0 .. samples - 1`` now (32 bytes a sample): a
        real-time loop then never pays a block's draw (about 0.2-0.3 ms, every 4096
        samples) inside a period."""
        for block in range(math.ceil(samples / BLOCK)):
            self._drawn[block] = self._block(block).tolist()

    def at(self, k):
        """Standard normal value of sample ``k`` (int >= 0), a float."""
        first, values = self._floats
        if not first <= k < first + BLOCK:
            block = k // BLOCK
            # kept, not popped: freeing a spent block's 4096 floats costs tens of us too
            values = self._drawn.get(block) or self._block(block).tolist()
            first = block * BLOCK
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
