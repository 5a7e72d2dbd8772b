"""The numpy reader of whole MCAP files against rosbags, message by message, and its
fallbacks: whatever it does not take is read by rosbags, with the same result."""
import struct

import numpy as np
import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from harness.synthetic_bags import CHANGES

from shearpiezo_ros import cdr
from shearpiezo_ros.bag import (ACTUATOR_COMMAND, CHUNK_COMPRESSIONS, SENSOR_VOLTAGE, BagError,
                                mcap_index)
from shearpiezo_ros.bag.reader import SCALAR_TYPE, open_bag
from shearpiezo_ros.bag.store import TYPESTORE, BagWriter


def rosbags_decoded(path, topics):
    """({topic: log times} of every message, {topic: (log times, stamps, x, y)} of the
    Vector3Stamped ``topics``), each message decoded by rosbags, in one pass."""
    times, rows = {}, {topic: [] for topic in topics}
    with Reader(path) as reader:
        for connection, t, data in reader.messages():
            times.setdefault(connection.topic, []).append(t)
            if connection.topic in rows:
                m = TYPESTORE.deserialize_cdr(data, SCALAR_TYPE)
                rows[connection.topic].append(
                    (t, m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
                     m.vector.x, m.vector.y))
    return times, {topic: [np.array(c) for c in zip(*r)] for topic, r in rows.items()}


# Three 1 MB chunks (~2.3 MB of records, a gain change mid-run): the index gathers and
# merges a topic across a first, a middle and a last chunk.
SAMPLES = 12000


@pytest.mark.parametrize('chunk_compression', CHUNK_COMPRESSIONS)
def test_scalars_and_log_times_are_what_rosbags_decodes(tmp_path, copied_bag, chunk_compression):
    path = copied_bag(tmp_path, SAMPLES, CHANGES, chunk_compression)
    index = mcap_index.Index(path / 'run.mcap')
    bag = open_bag(path)
    expected, decoded = rosbags_decoded(path, (SENSOR_VOLTAGE, ACTUATOR_COMMAND))
    for topic, (log, stamps, x, y) in decoded.items():
        times, data = index.fixed_size(topic, 44)
        assert np.array_equal(times, log) and data.shape == (len(log), 44)
        s = bag.scalars(topic)
        assert np.array_equal(s.stamp_ns, stamps)
        assert s.value.view(np.int64).tolist() == x.view(np.int64).tolist()  # bit for bit
        assert np.array_equal(s.flag, y)
    assert {k: v.tolist() for k, v in bag.log_times().items()} == expected


def test_equal_log_times_keep_the_order_of_the_file(tmp_path):
    """Messages logged at one time (a recorder's unstamped topics) come out as written."""
    with BagWriter(tmp_path / 'same') as writer:
        topic = writer.add_topic('/t', SCALAR_TYPE)
        for k in range(30000):  # several chunks
            writer.write(topic, k // 1000, cdr.pack_scalar(k, float(k)))
    s = open_bag(tmp_path / 'same').scalars('/t')
    assert s.value.tolist() == [float(k) for k in range(30000)]


def test_chunks_rosbags_compressed_with_its_own_zstd_are_read_by_the_index(tmp_path):
    path = tmp_path / 'zstd'
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        topic = writer.add_connection(SENSOR_VOLTAGE, SCALAR_TYPE, typestore=TYPESTORE)
        for k in range(30000):  # several chunks
            writer.write(topic, k, cdr.pack_scalar(k, k * 0.5))
    times, _ = mcap_index.Index(path / 'zstd.mcap').fixed_size(SENSOR_VOLTAGE, 44)
    log, _, x, _ = rosbags_decoded(path, [SENSOR_VOLTAGE])[1][SENSOR_VOLTAGE]
    assert np.array_equal(times, log) and len(times) == 30000
    assert open_bag(path).scalars(SENSOR_VOLTAGE).value.tolist() == x.tolist()


def test_a_chunk_compression_it_does_not_know_is_left_to_rosbags_and_named(tmp_path, copied_bag):
    path = copied_bag(tmp_path, SAMPLES, CHANGES, 'lz4')
    mcap = path / 'run.mcap'
    # the compression field of every chunk and chunk index: a string of 3 bytes
    mcap.write_bytes(mcap.read_bytes().replace(b'\x03\x00\x00\x00lz4', b'\x03\x00\x00\x00lz9'))
    with pytest.raises(mcap_index.Unsupported, match="chunk compression 'lz9'"):
        mcap_index.Index(mcap).fixed_size(SENSOR_VOLTAGE, 44)
    with pytest.raises(BagError, match="damaged mcap bag while reading.*'lz9'"):
        open_bag(path).scalars(SENSOR_VOLTAGE)


def test_a_foreign_vector3stamped_layout_is_decoded_message_by_message(tmp_path):
    """A frame_id makes the messages longer than the rig's 44 bytes."""
    t = TYPESTORE.types
    with BagWriter(tmp_path / 'framed') as writer:
        topic = writer.add_topic(SENSOR_VOLTAGE, SCALAR_TYPE)
        for k in range(50):
            msg = t[SCALAR_TYPE](
                header=t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](
                    sec=k, nanosec=7), frame_id='sensor_link'),
                vector=t['geometry_msgs/msg/Vector3'](x=k * 0.25, y=1.0, z=0.0))
            writer.write(topic, k, TYPESTORE.serialize_cdr(msg, SCALAR_TYPE))
    index = mcap_index.Index(tmp_path / 'framed' / 'framed.mcap')
    with pytest.raises(mcap_index.Unsupported, match='do not match the index'):
        index.fixed_size(SENSOR_VOLTAGE, 44)
    s = open_bag(tmp_path / 'framed').scalars(SENSOR_VOLTAGE)
    assert s.stamp_ns.tolist() == [k * 1_000_000_000 + 7 for k in range(50)]
    assert s.value.tolist() == [k * 0.25 for k in range(50)] and s.flag.tolist() == [1.0] * 50


def test_a_record_that_is_not_where_its_index_says_is_not_taken(tmp_path, copied_bag):
    path = copied_bag(tmp_path, SAMPLES, CHANGES, 'none')
    mcap = path / 'run.mcap'
    data = bytearray(mcap.read_bytes())
    stamp = 5 * 500_000  # the sixth V_s message: channel 2, sequence 0, log and publish time
    at = data.find(struct.pack('<HIQQ', 2, 0, stamp, stamp) + cdr.pack_scalar(stamp, 0.0)[:12])
    assert at > 0
    data[at] ^= 0xFF  # its channel id
    mcap.write_bytes(bytes(data))
    with pytest.raises(mcap_index.Unsupported, match='do not match the index'):
        mcap_index.Index(mcap).fixed_size(SENSOR_VOLTAGE, 44)


def test_a_file_without_its_summary_is_not_taken(tmp_path, copied_bag):
    path = copied_bag(tmp_path, SAMPLES, CHANGES, 'zstd')
    mcap = path / 'run.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    with pytest.raises(mcap_index.Unsupported):
        mcap_index.Index(mcap)


def test_an_empty_file_is_not_taken(tmp_path):
    (tmp_path / 'empty.mcap').write_bytes(b'')
    with pytest.raises(mcap_index.Unsupported):
        mcap_index.Index(tmp_path / 'empty.mcap')
