"""The control path's two message types in their serialized (CDR) form, without rclpy.

Every sample crosses five topics; building and reading a Python message costs 5-10 us
each way, packing the bytes with ``struct`` well under one. The layout is the one
rclpy itself produces (``rclpy.serialization``; the test suite checks it on each distro):
a 4-byte encapsulation header (``00 01``: little-endian CDR, then two option bytes),
then the fields, each aligned to its size counted from the end of the header.

* ``rosgraph_msgs/Clock``: int32 sec, uint32 nanosec.
* ``geometry_msgs/Vector3Stamped``: int32 sec, uint32 nanosec, string frame_id (uint32
  length including the NUL, the characters, the NUL), padding to 8, float64 x, y, z.

Anything else (big-endian senders, XCDR2) raises :class:`UnsupportedEncoding`, for the
caller to decode the slow, general way.

Each fixed layout is written down once, as named fields, and both its ``struct`` (one
message) and its numpy dtype (a block of messages: ``pack_clocks``, ``pack_scalars``, and the
bag reader's decoding) are derived from it.
"""
import struct

import numpy as np

CDR_LE = b'\x00\x01\x00\x00'
_NUMPY_CODES = {'H': '<u2', 'i': '<i4', 'I': '<u4', 'd': '<f8', '4x': 'V4'}


def _layout(*fields):
    """The little-endian ``struct`` and the numpy dtype of the same bytes, from ``fields``
    ((name, struct code), ...); a padding field packs as zeros and takes no value."""
    packer = struct.Struct('<' + ''.join(code for _, code in fields))
    dtype = np.dtype([(name, _NUMPY_CODES[code]) for name, code in fields])
    assert packer.size == dtype.itemsize
    return packer, dtype


# The encapsulation header read as two little-endian uint16: 0x0100, then the options, 0.
_ENCAPSULATION = (('cdr', 'H'), ('options', 'H'))
CDR_LE_WORD = 0x0100
_CLOCK, CLOCK_DTYPE = _layout(*_ENCAPSULATION, ('sec', 'i'), ('nanosec', 'I'))
# An empty frame_id: length 1, its NUL and 3 padding bytes (the field 'frame').
_SCALAR, SCALAR_DTYPE = _layout(*_ENCAPSULATION, ('sec', 'i'), ('nanosec', 'I'),
                                ('frame_length', 'I'), ('frame', '4x'), ('x', 'd'),
                                ('y', 'd'), ('z', 'd'))
_HEADER = struct.Struct('<iII')  # sec, nanosec, frame_id length
_VECTOR = struct.Struct('<3d')
_NS_PER_S = 1_000_000_000


class UnsupportedEncoding(ValueError):
    """The bytes are not little-endian plain CDR."""


def pack_clock(stamp_ns):
    """A serialized Clock message at ``stamp_ns`` [ns, int >= 0]."""
    sec, nanosec = divmod(stamp_ns, _NS_PER_S)
    return _CLOCK.pack(CDR_LE_WORD, 0, sec, nanosec)


def pack_clocks(stamps_ns):
    """Serialized Clock messages, one per stamp: the bytes of :func:`pack_clock` for each.

    Parameters
    ----------
    stamps_ns : array_like of int, shape (n,)
        Stamps [ns]; their seconds must fit an int32, as for :func:`pack_clock`.

    Returns
    -------
    numpy.ndarray of uint8, shape (n, 12)
    """
    return _packed(CLOCK_DTYPE, stamps_ns)


def unpack_clock(data):
    """The time [ns] a serialized Clock message carries."""
    _check_encoding(data)
    _, _, sec, nanosec = _CLOCK.unpack_from(data)
    return sec * _NS_PER_S + nanosec


def pack_scalar(stamp_ns, value, flag=0.0):
    """A serialized Vector3Stamped: stamp ``stamp_ns`` [ns], x = value, y = flag, z = 0."""
    sec, nanosec = divmod(stamp_ns, _NS_PER_S)
    return _SCALAR.pack(CDR_LE_WORD, 0, sec, nanosec, 1, value, flag, 0.0)


def pack_scalars(stamps_ns, values, flags=0.0):
    """Serialized Vector3Stamped messages: the bytes of :func:`pack_scalar` for each sample.

    Parameters
    ----------
    stamps_ns : array_like of int, shape (n,)
        Stamps [ns]; their seconds must fit an int32, as for :func:`pack_scalar`.
    values, flags : array_like of float, shape (n,) or scalars
        vector.x and vector.y; z is 0.

    Returns
    -------
    numpy.ndarray of uint8, shape (n, 44)
    """
    messages = _packed(SCALAR_DTYPE, stamps_ns)
    rows = messages.view(SCALAR_DTYPE)[:, 0]
    rows['frame_length'], rows['x'], rows['y'] = 1, values, flags
    return messages


def _packed(dtype, stamps_ns):
    """An (n, itemsize) uint8 array of zeroed ``dtype`` messages with their encapsulation
    and their stamps filled in (seconds and nanoseconds, as ``divmod`` splits them)."""
    stamps = np.asarray(stamps_ns)
    if stamps.ndim != 1 or (stamps.size and not np.issubdtype(stamps.dtype, np.integer)):
        raise ValueError(f'stamps_ns: expected a 1-D array of integers [ns], got '
                         f'{stamps.dtype} of shape {stamps.shape}')
    # compared before the cast to int64, which would wrap a uint64 beyond its range
    if len(stamps) and (stamps.min() < -2**31 * _NS_PER_S or stamps.max() >= 2**31 * _NS_PER_S):
        raise ValueError('stamps_ns: a stamp\'s seconds do not fit the message\'s int32')
    sec, nanosec = np.divmod(stamps.astype(np.int64), _NS_PER_S)
    rows = np.zeros(len(stamps), dtype)
    rows['cdr'], rows['sec'], rows['nanosec'] = CDR_LE_WORD, sec, nanosec
    return rows.view(np.uint8).reshape(len(stamps), dtype.itemsize)


def unpack_scalar(data):
    """(stamp [ns], x, y) of a serialized Vector3Stamped, whatever its frame_id."""
    _check_encoding(data)
    sec, nanosec, frame_length = _HEADER.unpack_from(data, 4)
    vector_at = 4 + (12 + frame_length + 7) // 8 * 8  # fields aligned from the header's end
    x, y, _ = _VECTOR.unpack_from(data, vector_at)
    return sec * _NS_PER_S + nanosec, x, y


def _check_encoding(data):
    if data[:2] != CDR_LE[:2]:
        raise UnsupportedEncoding(f'encapsulation {bytes(data[:2]).hex()} is not 0001 '
                                  '(little-endian CDR)')
