"""shearpiezo_ros.cdr against rclpy's own serialization, on the installed distro."""
import math
import struct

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
