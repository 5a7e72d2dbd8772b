"""shearpiezo_ros.cdr against rclpy's own serialization, on the installed distro."""
import math
import struct

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from shearpiezo_ros import cdr, topics

stamps = st.integers(min_value=0, max_value=(2**31 - 1) * 10**9 + 10**9 - 1)
doubles = st.floats(allow_nan=True, allow_infinity=True)


def same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


def vector3_stamped(stamp_ns, x, y, z=0.0, frame_id=''):
    msg = Vector3Stamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = x, y, z
    return msg


@given(stamps, doubles, doubles)
def test_packed_scalar_reads_back_through_rclpy(stamp_ns, value, flag):
    msg = deserialize_message(cdr.pack_scalar(stamp_ns, value, flag), Vector3Stamped)
    assert topics.stamp_ns(msg) == stamp_ns and msg.header.frame_id == ''
    assert same(msg.vector.x, value) and same(msg.vector.y, flag) and msg.vector.z == 0.0


@given(stamps, doubles, doubles, doubles, st.text(max_size=20))
def test_any_rclpy_vector3_stamped_unpacks(stamp_ns, x, y, z, frame_id):
    data = serialize_message(vector3_stamped(stamp_ns, x, y, z, frame_id))
    got_stamp, got_x, got_y = cdr.unpack_scalar(data)
    assert got_stamp == stamp_ns and same(got_x, x) and same(got_y, y)


@given(stamps)
def test_clock_round_trips_both_ways(stamp_ns):
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns, 10**9)
    assert cdr.unpack_clock(serialize_message(clock)) == stamp_ns
    assert deserialize_message(cdr.pack_clock(stamp_ns), Clock) == clock


def big_endian_scalar(stamp_ns, x, y):
    sec, nanosec = divmod(stamp_ns, 10**9)
    return b'\x00\x00\x00\x00' + struct.pack('>iII4x3d', sec, nanosec, 1, x, y, 0.0)


def test_other_encodings_are_refused_by_the_fast_path_and_decoded_by_the_slow_one():
    data = big_endian_scalar(1_500_000_000, 2.5, 1.0)
    with pytest.raises(cdr.UnsupportedEncoding, match='0000'):
        cdr.unpack_scalar(data)
    received = []
    topics.scalar_callback(lambda *fields: received.append(fields))(data)
    assert received == [(1_500_000_000, 2.5, 1.0)]


def test_the_block_packers_are_empty_for_no_stamps():
    assert cdr.pack_scalars([], [], []).shape == (0, 44)
    assert cdr.pack_clocks(np.zeros(0, np.int64)).shape == (0, 12)


blocks = st.lists(st.tuples(stamps, doubles, doubles), max_size=50)


@given(blocks)
def test_block_packers_are_the_bytes_of_the_single_packers(samples):
    """Bit for bit, NaN payloads and signed zeros included (compared as bytes)."""
    stamp_ns = np.array([s for s, _, _ in samples], dtype=np.int64)
    values = np.array([v for _, v, _ in samples], dtype=np.float64)
    flags = np.array([f for _, _, f in samples], dtype=np.float64)
    scalars = cdr.pack_scalars(stamp_ns, values, flags)
    clocks = cdr.pack_clocks(stamp_ns)
    assert scalars.dtype == np.uint8 and scalars.shape == (len(samples), 44)
    assert clocks.dtype == np.uint8 and clocks.shape == (len(samples), 12)
    assert scalars.tobytes() == b''.join(cdr.pack_scalar(*s) for s in samples)
    assert clocks.tobytes() == b''.join(cdr.pack_clock(s) for s, _, _ in samples)


@given(st.lists(st.integers(min_value=0, max_value=2**31 * 10**9 - 1), max_size=20))
def test_unsigned_stamps_pack_as_signed_ones(stamp_ns):
    assert np.array_equal(cdr.pack_clocks(np.array(stamp_ns, np.uint64)),
                          cdr.pack_clocks(np.array(stamp_ns, np.int64)))


@given(st.one_of(st.integers(min_value=2**31 * 10**9, max_value=2**64 - 1),
                 st.integers(min_value=-2**63, max_value=-2**31 * 10**9 - 1)))
def test_a_stamp_beyond_the_int32_seconds_is_refused_like_the_single_packer(stamp_ns):
    dtype = np.uint64 if stamp_ns >= 2**63 else np.int64
    with pytest.raises(struct.error):
        cdr.pack_clock(stamp_ns)
    for pack in (cdr.pack_clocks, lambda s: cdr.pack_scalars(s, 0.0, 0.0)):
        with pytest.raises(ValueError, match='stamps_ns'):
            pack(np.array([0, stamp_ns], dtype))


@pytest.mark.parametrize('stamps', [[0.5, 1.0], [[0, 1]], 3])
def test_stamps_that_are_not_a_vector_of_integers_are_refused(stamps):
    with pytest.raises(ValueError, match='stamps_ns: expected a 1-D array of integers'):
        cdr.pack_clocks(stamps)
