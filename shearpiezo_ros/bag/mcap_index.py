"""Log times and fixed-size messages of a whole MCAP file, read through its message indexes
with numpy.

rosbags reads an MCAP file record by record in Python (a few microseconds a message), and a
60 s run at 2 kHz holds about a million messages. An uncompressed MCAP file indexes itself:
after each chunk, one Message Index record per channel lists the log time and the offset of
each of that channel's messages in the chunk. With those, the messages of a topic are
positions in the file, and fixed-size messages (the rig's Vector3Stamped) come out in one
numpy gather. Every indexed record is checked against its index (opcode, length, channel,
log time). A file this does not take (compressed chunks, no indexes, no summary, records
that are not where the index says) raises :class:`Unsupported`; the caller reads it with
rosbags instead.
"""
import pathlib
import struct

import numpy as np

from shearpiezo_ros.bag import mcap_scan

OP_CHANNEL, OP_CHUNK, OP_FOOTER = mcap_scan.OP_CHANNEL, mcap_scan.OP_CHUNK, mcap_scan.OP_FOOTER
OP_MESSAGE, OP_MESSAGE_INDEX = mcap_scan.OP_MESSAGE, 0x07
_INDEX_HEAD = struct.Struct('<HI')  # channel id, byte length of the (log time, offset) pairs
# An uncompressed chunk's records start after: opcode and length (9), start and end time,
# uncompressed size, crc (28), an empty compression string (4), the records' length (8).
_CHUNK_RECORDS_AT = 9 + mcap_scan._CHUNK_HEAD.size + 4 + 8
# A message record up to its data: opcode, record length, then the message header.
MESSAGE_HEAD = np.dtype([('op', 'u1'), ('length', '<u8'), ('channel', '<u2'),
                          ('sequence', '<u4'), ('log_time', '<u8'), ('publish_time', '<u8')])


class Unsupported(ValueError):
    """An MCAP file (or topic) this reader does not take; read it with rosbags."""


class Index:
    """The message indexes of the whole MCAP file at ``path`` (mapped into memory: only the
    pages read are loaded, and a long bag need not fit in memory).

    Raises
    ------
    Unsupported
        If the file is not an uncompressed, indexed MCAP file with a summary section.
    """

    def __init__(self, path):
        self.path = pathlib.Path(path)
        try:
            self.data = np.memmap(self.path, dtype=np.uint8, mode='r')
        except ValueError as error:  # an empty file cannot be mapped
            raise Unsupported(f'{self.path}: {error}') from None
        self.channels = {}  # topic -> [channel id, ...], from the summary section
        self._entries = {}  # channel id -> [(log times, absolute file offsets), ...]
        try:
            self._walk()
        except (mcap_scan.Damaged, struct.error, UnicodeDecodeError) as error:
            raise Unsupported(f'{self.path}: {error}') from None
        if not self.channels:
            raise Unsupported(f'{self.path}: no channels in a summary section')

    def _walk(self):
        """The top-level records: chunks, the message indexes after each, the summary's
        channels; up to the footer."""
        view = memoryview(self.data)
        if bytes(view[:8]) != mcap_scan.MAGIC:
            raise Unsupported(f'{self.path}: no MCAP magic')
        offset, chunk_at = 8, None
        while offset < len(view):
            op, body, end = mcap_scan._record(view, offset)
            if op == OP_FOOTER:
                return
            if op == OP_CHUNK:
                mcap_scan._chunk_records(body)  # uncompressed, whole and as long as it says
                chunk_at = offset + _CHUNK_RECORDS_AT
            elif op == OP_MESSAGE_INDEX:
                if chunk_at is None:
                    raise Unsupported(f'{self.path}: a message index before any chunk')
                channel, length = _INDEX_HEAD.unpack_from(body)
                pairs = np.frombuffer(body, dtype='<u8', count=length // 8,
                                      offset=_INDEX_HEAD.size).reshape(-1, 2)
                self._entries.setdefault(channel, []).append(
                    (pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64) + chunk_at))
            elif op == OP_CHANNEL:
                channel, _ = struct.unpack_from('<HH', body)
                topic, _ = mcap_scan._string(body, 4)
                self.channels.setdefault(topic, []).append(channel)
            offset = end
        raise Unsupported(f'{self.path}: no footer')

    def _indexed(self, topic):
        """(log times, file offsets) of the messages of ``topic``, in log-time order
        (equal times keep file order, as rosbags does)."""
        entries = [e for c in self.channels.get(topic, ()) for e in self._entries.get(c, ())]
        if not entries:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        times = np.concatenate([t for t, _ in entries])
        offsets = np.concatenate([o for _, o in entries])
        order = np.lexsort((offsets, times))
        return times[order], offsets[order]

    def _records(self, offsets, width):
        """The first ``width`` bytes of the records at ``offsets``: an (n, width) array."""
        if len(offsets) and (offsets.min() < 0 or offsets.max() + width > len(self.data)):
            raise Unsupported(f'{self.path}: a message index points outside the file')
        windows = np.lib.stride_tricks.sliding_window_view(self.data, width)
        return windows[offsets]

    def _checked(self, topic, size=None):
        """Log times, offsets and message heads of ``topic``, each record checked against
        its index; ``size``: every message's data must be that many bytes."""
        times, offsets = self._indexed(topic)
        width = MESSAGE_HEAD.itemsize + (size or 0)
        rows = self._records(offsets, width)
        heads = np.ascontiguousarray(rows[:, :MESSAGE_HEAD.itemsize]).view(MESSAGE_HEAD)[:, 0]
        ok = (heads['op'] == OP_MESSAGE) & np.isin(heads['channel'], self.channels.get(topic, [])) \
            & (heads['log_time'].astype(np.int64) == times)
        if size is not None:
            ok &= heads['length'] == MESSAGE_HEAD.itemsize - 9 + size
        if not ok.all():
            raise Unsupported(f'{self.path}: topic {topic}: records do not match the index')
        return times, rows

    def log_times(self, topic):
        """Log times [ns, int64] of every message of ``topic``, in order."""
        return self._checked(topic)[0]

    def fixed_size(self, topic, size):
        """(log times [ns], an (n, ``size``) uint8 array of the messages' data) of
        ``topic``; :class:`Unsupported` unless every message is ``size`` bytes."""
        times, rows = self._checked(topic, size)
        return times, rows[:, MESSAGE_HEAD.itemsize:]
