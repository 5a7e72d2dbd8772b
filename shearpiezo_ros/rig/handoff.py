"""What the rig loop's process and the ROS side's share: the rows and two message rings,
in shared memory, so that neither side ever waits for the other.

* ``rows``: one float64 row per sample (:data:`shearpiezo_ros.rig.loop.COLUMNS`), written by
  the loop, read by the ROS side (live topics, the bag) up to ``samples_done``.
* two single-producer single-consumer rings of pickled messages, one each way: a put never
  blocks (a full ring drops the message and counts it), a take never waits.
* heartbeats: each side stamps the monotonic clock [ns] it last was alive at.

A ring's writer fills a slot, then advances its head; the reader reads up to the head, then
advances its tail. Each counter has one writer, and x86 (the cRIO-9039 too) keeps stores in
order, so a reader never sees a head before the slot it counts.
"""
import pickle
import struct
from multiprocessing import resource_tracker, shared_memory

import numpy as np

from shearpiezo_ros.rig.loop import COLUMNS

SLOTS, SLOT_BYTES = 256, 16384
_LENGTH = struct.Struct('<I')
# words of the header: samples done, loop alive [ns], ROS side alive [ns], then per ring
# head, tail, dropped
WORDS = 16
SAMPLES_DONE, LOOP_ALIVE_NS, ROS_ALIVE_NS = 0, 1, 2
RING_WORDS = {'to_loop': 4, 'from_loop': 8}


class Ring:
    """Pickled messages one way through ``SLOTS`` slots of ``SLOT_BYTES``."""

    def __init__(self, words, at, slots):
        self._words, self._head, self._tail, self._dropped = words, at, at + 1, at + 2
        self._slots = slots

    def __len__(self):
        """Messages sent and not taken yet."""
        return int(self._words[self._head]) - int(self._words[self._tail])

    @property
    def dropped(self):
        return int(self._words[self._dropped])

    def put(self, message):
        """Send ``message``; False (counted as dropped) if the ring is full or the message
        does not fit a slot."""
        data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
        head = int(self._words[self._head])
        if head - int(self._words[self._tail]) >= SLOTS or len(data) > SLOT_BYTES - 4:
            self._words[self._dropped] += 1
            return False
        slot = self._slots[head % SLOTS]
        slot[:4] = np.frombuffer(_LENGTH.pack(len(data)), np.uint8)
        slot[4:4 + len(data)] = np.frombuffer(data, np.uint8)
        self._words[self._head] = head + 1
        return True

    def take(self):
        """Every message sent and not taken yet, oldest first."""
        words = self._words
        tail = int(words[self._tail])
        while tail < int(words[self._head]):
            slot = self._slots[tail % SLOTS]
            (length,) = _LENGTH.unpack(slot[:4].tobytes())
            message = pickle.loads(slot[4:4 + length].tobytes())
            tail += 1
            words[self._tail] = tail
            yield message


class Shared:
    """The shared block of one run of ``samples`` samples; ``create`` on the ROS side,
    ``attach(name, samples)`` in the loop's process."""

    def __init__(self, memory, samples, owner):
        self.memory, self.samples, self._owner = memory, samples, owner
        buffer = memory.buf
        self.words = np.ndarray((WORDS,), np.int64, buffer, 0)
        rings_at = WORDS * 8
        slots = np.ndarray((2, SLOTS, SLOT_BYTES), np.uint8, buffer, rings_at)
        self.to_loop = Ring(self.words, RING_WORDS['to_loop'], slots[0])
        self.from_loop = Ring(self.words, RING_WORDS['from_loop'], slots[1])
        self.rows = np.ndarray((samples, len(COLUMNS)), np.float64, buffer,
                               rings_at + slots.nbytes)

    @staticmethod
    def size(samples):
        return WORDS * 8 + 2 * SLOTS * SLOT_BYTES + samples * len(COLUMNS) * 8

    @classmethod
    def create(cls, samples):
        memory = shared_memory.SharedMemory(create=True, size=cls.size(samples))
        memory.buf[:WORDS * 8] = bytes(WORDS * 8)
        return cls(memory, samples, owner=True)

    @classmethod
    def attach(cls, name, samples):
        memory = shared_memory.SharedMemory(name=name)
        # the creator removes it; Python 3.11 registers every attach with this process's
        # resource tracker, which would remove it when this process exits
        resource_tracker.unregister(memory._name, 'shared_memory')
        return cls(memory, samples, owner=False)

    @property
    def name(self):
        return self.memory.name

    def close(self):
        """Release the mapping (the creator also removes the block)."""
        del self.words, self.rows, self.to_loop, self.from_loop
        self.memory.close()
        if self._owner:
            self.memory.unlink()
