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
"""
import struct

CDR_LE = b'\x00\x01\x00\x00'
_CLOCK = struct.Struct('<4siI')
_SCALAR = struct.Struct('<4siII4x3d')  # empty frame_id: length 1, NUL, 3 padding bytes
_HEADER = struct.Struct('<iII')  # sec, nanosec, frame_id length
_VECTOR = struct.Struct('<3d')
_NS_PER_S = 1_000_000_000


class UnsupportedEncoding(ValueError):
    """The bytes are not little-endian plain CDR."""


def pack_clock(stamp_ns):
    """A serialized Clock message at ``stamp_ns`` [ns, int >= 0]."""
    sec, nanosec = divmod(stamp_ns, _NS_PER_S)
    return _CLOCK.pack(CDR_LE, sec, nanosec)


def unpack_clock(data):
    """The time [ns] a serialized Clock message carries."""
    _check_encoding(data)
    _, sec, nanosec = _CLOCK.unpack_from(data)
    return sec * _NS_PER_S + nanosec


def pack_scalar(stamp_ns, value, flag=0.0):
    """A serialized Vector3Stamped: stamp ``stamp_ns`` [ns], x = value, y = flag, z = 0."""
    sec, nanosec = divmod(stamp_ns, _NS_PER_S)
    return _SCALAR.pack(CDR_LE, sec, nanosec, 1, value, flag, 0.0)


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
