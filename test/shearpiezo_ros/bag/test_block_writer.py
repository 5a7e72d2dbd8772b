"""The block MCAP writer against the message-by-message writer (rosbags), through our reader,
rosbags' AnyReader and the MCAP project's own reader; each chunk compression's bags of both
writers read back the same through our reader and the MCAP project's; its refusals; what a
kill leaves."""
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from harness.synthetic_bags import CHANGES, LOG_TYPE, PERIOD_NS, simulate, write_bag, write_block_bag

from shearpiezo_ros import cdr
from shearpiezo_ros.bag import (ACTUATOR_COMMAND, CHUNK_COMPRESSIONS, PARAMETER_LOG,
                                SAMPLE_CLOCK, SENSOR_VOLTAGE, BagError, mcap_index, mcap_scan)
from shearpiezo_ros.bag.block_writer import CHUNK_BYTES, BlockBagWriter
from shearpiezo_ros.bag.compression import MCAP_NAME
from shearpiezo_ros.bag.reader import CLOCK_TYPE, SCALAR_TYPE, open_bag
from shearpiezo_ros.bag.store import parameter_event

PAIR_SAMPLES = 12000


@pytest.fixture(scope='module', params=CHUNK_COMPRESSIONS)
def pair(tmp_path_factory, request):
    """(block bag, message-by-message bag, their chunk compression) of one 12000-sample
    run: three chunks (~2.3 MB), each compressed as the parameter says."""
    directory = tmp_path_factory.mktemp('pair')
    v_s, commands = simulate(PAIR_SAMPLES, CHANGES)
    return (write_block_bag(directory / 'block', v_s, commands, CHANGES,
                            chunk_compression=request.param),
            write_bag(directory / 'each', v_s, commands, CHANGES,
                      chunk_compression=request.param), request.param)


def anyreader_messages(path):
    with AnyReader([pathlib.Path(path)]) as reader:
        return [(c.topic, c.msgtype, t, bytes(data)) for c, t, data in reader.messages()]


def mcap_messages(path, decode=False):
    """Every message through the MCAP project's reader, in log-time order; its summary; with
    ``decode``, every message decoded from the bag's own definitions and the vector.x of
    each /sensor/voltage message (else None)."""
    with open(next(pathlib.Path(path).glob('*.mcap')), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        rows = reader.iter_decoded_messages() if decode else (
            (*row, None) for row in reader.iter_messages())
        messages, voltages = [], []
        for schema, channel, m, ros_msg in rows:
            messages.append((channel.topic, schema.name, m.log_time, m.publish_time,
                             m.sequence, m.data))
            if decode and channel.topic == SENSOR_VOLTAGE:
                voltages.append(ros_msg.vector.x)
        return messages, reader.get_summary(), voltages if decode else None


def mcap_summary(path):
    """The summary of an MCAP bag through the MCAP project's reader (no message read)."""
    with open(next(pathlib.Path(path).glob('*.mcap')), 'rb') as f:
        return make_reader(f).get_summary()


@pytest.fixture(scope='module')
def pair_mcap(pair):
    """{bag of the pair: its :func:`mcap_messages`, decoded}: the MCAP project's reader
    (the slow part) once for the tests that compare against it."""
    return {path: mcap_messages(path, decode=True) for path in pair[:2]}


def test_a_block_bag_reads_back_equal_through_our_reader(pair):
    block, each = open_bag(pair[0]), open_bag(pair[1])
    assert block.damage is None and block.version == 9
    assert block.topics == each.topics  # names, types, counts, offered QoS
    assert block._index() is not None  # the numpy fast path takes it
    assert block.raw_many(list(block.topics)) == each.raw_many(list(each.topics))
    for name in (SENSOR_VOLTAGE, ACTUATOR_COMMAND):
        got, expected = block.scalars(name), each.scalars(name)
        assert got.stamp_ns.tolist() == expected.stamp_ns.tolist()
        assert got.value.view(np.int64).tolist() == expected.value.view(np.int64).tolist()
    assert {k: v.tolist() for k, v in block.log_times().items()} == \
        {k: v.tolist() for k, v in each.log_times().items()}


def test_a_block_bag_reads_back_equal_through_rosbags_anyreader_in_log_time_order(pair):
    messages = anyreader_messages(pair[0])
    assert messages == anyreader_messages(pair[1])
    times = [t for _, _, t, _ in messages]
    assert times == sorted(times) and len(messages) == 3 * PAIR_SAMPLES + 1 + len(CHANGES)


def test_a_block_bag_reads_back_equal_through_the_mcap_projects_reader(pair, pair_mcap):
    (block, block_summary, _), (each, each_summary, _) = pair_mcap[pair[0]], pair_mcap[pair[1]]
    assert block == each
    by_topic = {s.topic: s.id for s in block_summary.channels.values()}
    assert by_topic == {s.topic: s.id for s in each_summary.channels.values()}
    assert block_summary.statistics.channel_message_counts == \
        each_summary.statistics.channel_message_counts
    assert block_summary.statistics.message_count == len(block)
    compressed = {c.compression for c in block_summary.chunk_indexes}
    assert compressed == {c.compression for c in each_summary.chunk_indexes}
    assert compressed == {MCAP_NAME[pair[2]]}
    assert len(block_summary.chunk_indexes) >= 3
    for chunk in block_summary.chunk_indexes:
        assert chunk.uncompressed_size <= CHUNK_BYTES


@pytest.mark.parametrize('writer', ['in blocks', 'message by message'])
def test_each_chunk_compression_reads_back_the_same_through_our_reader_and_the_mcap_projects(
        tmp_path, pair, pair_mcap, writer):
    path = pair[0] if writer == 'in blocks' else pair[1]
    messages, summary, decoded = pair_mcap[path]
    chunks = summary.chunk_indexes
    # three chunks, one of them bounded by chunks on both sides
    assert len(chunks) >= 3 and {c.compression for c in chunks} == {MCAP_NAME[pair[2]]}
    expected = {}
    for topic, _, log_time, _, _, data in messages:
        expected.setdefault(topic, []).append((log_time, data))
    v_s = simulate(PAIR_SAMPLES, CHANGES)[0]
    assert decoded == v_s.tolist()  # every message decoded, from the bag's definitions
    assert sum(map(len, expected.values())) == 3 * PAIR_SAMPLES + 1 + len(CHANGES)
    bag = open_bag(path)
    assert bag.damage is None and bag._index() is not None  # the numpy index path takes it
    raw = {name: [(t, bytes(data)) for t, data in rows]
           for name, rows in bag.raw_many(sorted(bag.topics)).items()}  # through rosbags
    assert raw == expected
    assert {name: times.tolist() for name, times in bag.log_times().items()} == \
        {name: [t for t, _ in rows] for name, rows in expected.items()}
    for name in (SENSOR_VOLTAGE, ACTUATOR_COMMAND):
        got = bag.scalars(name)
        unpacked = [cdr.unpack_scalar(data) for _, data in expected[name]]
        assert got.stamp_ns.tolist() == [stamp for stamp, _, _ in unpacked]
        assert got.value.tolist() == [x for _, x, _ in unpacked]
    # What a killed recorder leaves, read chunk by chunk: a copy (the pair is shared).
    killed = pathlib.Path(shutil.copytree(path, tmp_path / 'killed'))
    (killed / 'metadata.yaml').unlink()
    scanned = open_bag(killed)
    assert scanned.damage.startswith('no metadata.yaml') and scanned._index() is None
    assert scanned.raw_many(sorted(scanned.topics)) == expected
    assert scanned.scalars(SENSOR_VOLTAGE).value.tolist() == v_s.tolist()


@pytest.mark.parametrize('version', [8, 9])
def test_schemas_channels_and_metadata_are_what_rosbags_writes(tmp_path, version):
    v_s, commands = simulate(300, {100: {'gain': 0.5}})
    block = write_block_bag(tmp_path / 'b', v_s, commands, {100: {'gain': 0.5}},
                            version=version)
    each = write_bag(tmp_path / 'e', v_s, commands, {100: {'gain': 0.5}}, version=version)
    block_summary, each_summary = mcap_summary(block), mcap_summary(each)
    assert block_summary.schemas == each_summary.schemas  # name, encoding, definition bytes
    assert block_summary.channels == each_summary.channels  # topic, cdr, QoS text bytes
    assert set(records(block / 'b.mcap', mcap_scan.OP_SCHEMA)) == \
        set(records(each / 'e.mcap', mcap_scan.OP_SCHEMA))
    assert set(records(block / 'b.mcap', mcap_scan.OP_CHANNEL)) == \
        set(records(each / 'e.mcap', mcap_scan.OP_CHANNEL))
    text = (block / 'metadata.yaml').read_text()
    assert 'ros_distro: shearpiezo_ros\n' in text  # not rosbags, which did not write it
    assert text.replace('ros_distro: shearpiezo_ros\n', 'ros_distro: rosbags\n') == \
        (each / 'metadata.yaml').read_text().replace('e.mcap', 'b.mcap')


def records(path, op):
    """The bytes of every top-level record ``op`` of an MCAP file and of those inside its
    chunks."""
    data, found, offset = memoryview(path.read_bytes()), [], 8
    while offset < len(data) - 8:
        kind, body, end = mcap_scan._record(data, offset)
        if kind == op:
            found.append(bytes(data[offset:end]))
        if kind == mcap_scan.OP_CHUNK:
            inner, at = mcap_scan._chunk_records(body), 0
            while at < len(inner):
                kind, _, stop = mcap_scan._record(inner, at)
                if kind == op:
                    found.append(bytes(inner[at:stop]))
                at = stop
        offset = end
    return found


def test_blocks_out_of_log_time_order_read_back_in_order_and_ties_as_written(tmp_path):
    with BlockBagWriter(tmp_path / 'b') as writer:
        late = writer.add_topic('/late', SCALAR_TYPE, size=44)
        early = writer.add_topic('/early', CLOCK_TYPE, size=12)
        stamps = np.arange(30000, dtype=np.int64)[::-1] // 3  # falling, three at each time
        writer.write_block(late, stamps, cdr.pack_scalars(stamps, np.arange(30000.0)))
        writer.write_block(early, stamps[::-1], cdr.pack_clocks(stamps[::-1]))
    bag = open_bag(tmp_path / 'b')
    values = bag.scalars('/late').value
    assert values.tolist() == [float(29999 - 3 * (k // 3) - 2 + k % 3) for k in range(30000)]
    for messages in (anyreader_messages(tmp_path / 'b'), mcap_messages(tmp_path / 'b')[0]):
        times = [m[2] for m in messages]
        assert times == sorted(times) and len(times) == 60000
        assert [m[0] for m in messages[:6]] == ['/late'] * 3 + ['/early'] * 3  # file order


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=st.lists(st.integers(min_value=0, max_value=3000), max_size=8))
def test_any_split_into_blocks_reads_back_the_same_messages(tmp_path_factory, cuts):
    stamps = np.arange(3000, dtype=np.int64) * PERIOD_NS
    values = np.random.default_rng(1).normal(size=3000)
    path = tmp_path_factory.mktemp('split') / 'b'
    with BlockBagWriter(path) as writer:
        topic = writer.add_topic(SENSOR_VOLTAGE, SCALAR_TYPE, size=44)
        for part in np.split(np.arange(3000), sorted(cuts)):
            writer.write_block(topic, stamps[part], cdr.pack_scalars(stamps[part], values[part]))
    got = open_bag(path).scalars(SENSOR_VOLTAGE)
    assert np.array_equal(got.stamp_ns, stamps) and np.array_equal(got.value, values)


def test_a_large_block_is_split_into_chunks_each_followed_by_its_message_indexes(tmp_path):
    with BlockBagWriter(tmp_path / 'b') as writer:
        clock = writer.add_topic(SAMPLE_CLOCK, CLOCK_TYPE, size=12)
        sensor = writer.add_topic(SENSOR_VOLTAGE, SCALAR_TYPE, size=44)
        messages = 30_000  # 3.5 MB: each block spans chunk boundaries three times
        stamps = np.arange(messages, dtype=np.int64) * PERIOD_NS
        writer.write_block(clock, stamps, cdr.pack_clocks(stamps))
        writer.write_block(sensor, stamps, cdr.pack_scalars(stamps, 1.0))
    chunks = mcap_summary(tmp_path / 'b').chunk_indexes
    assert len(chunks) >= messages * (31 + 12 + 31 + 44) // CHUNK_BYTES >= 3
    assert all(CHUNK_BYTES - (31 + 44) < c.uncompressed_size <= CHUNK_BYTES
               for c in chunks[:-1])  # full: closed when the next message did not fit
    assert sum(len(c.message_index_offsets) for c in chunks) == len(
        records(tmp_path / 'b' / 'b.mcap', mcap_index.OP_MESSAGE_INDEX))
    index = mcap_index.Index(tmp_path / 'b' / 'b.mcap')
    assert np.array_equal(index.log_times(SAMPLE_CLOCK), stamps)


def test_a_bag_without_messages_is_whole(tmp_path):
    with BlockBagWriter(tmp_path / 'b') as writer:
        writer.add_topic(SENSOR_VOLTAGE, SCALAR_TYPE, size=44)
    bag = open_bag(tmp_path / 'b')
    assert bag.damage is None and bag.topics[SENSOR_VOLTAGE].count == 0
    assert anyreader_messages(tmp_path / 'b') == [] and mcap_messages(tmp_path / 'b')[0] == []


@pytest.fixture
def writer(tmp_path):
    writer = BlockBagWriter(tmp_path / 'b')
    writer.sensor = writer.add_topic(SENSOR_VOLTAGE, SCALAR_TYPE, size=44)
    writer.log = writer.add_topic(PARAMETER_LOG, LOG_TYPE)
    writer.write_block(writer.sensor, [0, 1], cdr.pack_scalars([0, 1], [0.5, 1.5]))
    return writer


STAMPS = np.array([2, 3], dtype=np.int64)
BAD_CALLS = {
    'mismatched lengths': (lambda w: w.write_block(w.sensor, STAMPS, cdr.pack_scalars(
        [2, 3, 4], 0.0)), r'records: shape \(3, 44\), expected \(2, 44\)'),
    'wrong record size': (lambda w: w.write_block(w.sensor, STAMPS, cdr.pack_clocks(STAMPS)),
                          r'records: shape \(2, 12\), expected \(2, 44\)'),
    'records not bytes': (lambda w: w.write_block(w.sensor, STAMPS, np.zeros((2, 44))),
                          'records: dtype float64, expected uint8'),
    'times not integers': (lambda w: w.write_block(w.sensor, STAMPS * 1.0, cdr.pack_scalars(
        STAMPS, 0.0)), 'log_times_ns: expected a 1-D array of integers'),
    'times of two dimensions': (lambda w: w.write_block(w.sensor, STAMPS[None], cdr.pack_scalars(
        STAMPS, 0.0)), r'log_times_ns: expected a 1-D array of integers \[ns\], got int64 of '
        r'shape \(1, 2\)'),
    'negative time': (lambda w: w.write_block(w.sensor, -STAMPS, cdr.pack_scalars(
        STAMPS, 0.0)), 'log_times_ns: -3 is negative'),
    'a message of another size': (lambda w: w.write(w.sensor, 2, cdr.pack_clock(2)),
                                  r'records: shape \(1, 12\), expected \(1, 44\)'),
    'block of a topic of any size': (lambda w: w.write_block(w.log, STAMPS, cdr.pack_clocks(
        STAMPS)), 'topic /rig/parameter_log: no fixed message size'),
    'topic of another bag': (lambda w: w.write_block(BlockBagWriter(
        w.path.parent / 'other').add_topic(SENSOR_VOLTAGE, SCALAR_TYPE, size=44), STAMPS,
        cdr.pack_scalars(STAMPS, 0.0)), 'is not a topic of this bag'),
    'topic twice': (lambda w: w.add_topic(SENSOR_VOLTAGE, SCALAR_TYPE, size=44),
                    'topic /sensor/voltage is in the bag already'),
    'unknown type': (lambda w: w.add_topic('/x', 'pkg/msg/Nothing'),
                     'topic /x: unknown message type pkg/msg/Nothing'),
    'size not a count': (lambda w: w.add_topic('/x', SCALAR_TYPE, size=-1),
                         'topic /x: size -1: expected a number of bytes'),
}


@pytest.mark.parametrize('case', BAD_CALLS)
def test_bad_input_is_a_bag_error_naming_the_field_and_nothing_of_it_is_written(writer, case):
    call, message = BAD_CALLS[case]
    with pytest.raises(BagError, match=message):
        call(writer)
    writer.close()
    bag = open_bag(writer.path)
    assert bag.damage is None and bag.scalars(SENSOR_VOLTAGE).value.tolist() == [0.5, 1.5]
    assert set(bag.topics) == {SENSOR_VOLTAGE, PARAMETER_LOG}


@pytest.mark.parametrize('call', [
    lambda w: w.write_block(w.sensor, STAMPS, cdr.pack_scalars(STAMPS, 0.0)),
    lambda w: w.write(w.log, 2, parameter_event(2, {'gain': 0.1}, False)),
    lambda w: w.add_topic('/x', SCALAR_TYPE)])
def test_writing_after_close_is_a_bag_error_and_the_bag_stays_whole(writer, call):
    writer.close()
    before = (writer.path / 'b.mcap').read_bytes()
    with pytest.raises(BagError, match='the bag is closed'):
        call(writer)
    writer.close()  # again: nothing
    assert (writer.path / 'b.mcap').read_bytes() == before


@pytest.mark.parametrize('kwargs, message', [
    ({'storage': 'sqlite3'}, "storage 'sqlite3': the block writer writes mcap only"),
    ({'storage': 'db'}, "storage 'db': expected one of mcap, sqlite3"),
    ({'version': 7}, 'metadata version 7: expected 8 or 9')])
def test_bad_arguments_are_refused_and_create_nothing(tmp_path, kwargs, message):
    with pytest.raises(BagError, match=message):
        BlockBagWriter(tmp_path / 'b', **kwargs)
    assert not (tmp_path / 'b').exists()


def test_an_existing_path_is_refused_and_nothing_is_overwritten(tmp_path):
    v_s, commands = simulate(100, {})
    bag = write_bag(tmp_path / 'run', v_s, commands, {})
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    with pytest.raises(BagError, match='exists already; not overwriting'):
        BlockBagWriter(bag)
    (tmp_path / 'mine').mkdir()
    (tmp_path / 'mine' / 'notes.txt').write_text('keep')
    with pytest.raises(BagError, match='exists and is not a bag; not overwriting'):
        BlockBagWriter(tmp_path / 'mine', overwrite=True)
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    assert (tmp_path / 'mine' / 'notes.txt').read_text() == 'keep'
    BlockBagWriter(bag, overwrite=True).close()
    assert open_bag(bag).topics == {}


# Messages the killed writer writes: two whole 1 MiB chunks (14 000 messages of 75 bytes
# each) and the open one; 100 000 (seven chunks) took twice the time for the same property.
KILLED_MESSAGES = 40_000
KILLED_BLOCK_WRITER = '''
import os, signal, sys
import numpy as np
from shearpiezo_ros import cdr
from shearpiezo_ros.bag.block_writer import BlockBagWriter
writer = BlockBagWriter(sys.argv[1], chunk_compression=sys.argv[2])
topic = writer.add_topic('/sensor/voltage', 'geometry_msgs/msg/Vector3Stamped', size=44)
for start in range(0, int(sys.argv[3]), 1000):
    stamps = np.arange(start, start + 1000) * 500_000
    writer.write_block(topic, stamps, cdr.pack_scalars(stamps, stamps * 1e-9))
os.kill(os.getpid(), signal.SIGKILL)
'''


@pytest.mark.parametrize('chunk_compression', CHUNK_COMPRESSIONS)
def test_a_killed_writer_leaves_its_whole_chunks(tmp_path, chunk_compression):
    path = tmp_path / 'killed'
    subprocess.run([sys.executable, '-c', KILLED_BLOCK_WRITER, str(path), chunk_compression,
                    str(KILLED_MESSAGES)])
    assert not (path / 'metadata.yaml').exists()
    bag = open_bag(path)
    assert bag.damage.startswith('ends at byte ') or bag.damage.startswith('damaged from')
    got = bag.scalars(SENSOR_VOLTAGE)
    # every chunk but the one open at the kill (at most a chunk's worth of messages)
    assert KILLED_MESSAGES - CHUNK_BYTES // (31 + 44) <= len(got.stamp_ns) < KILLED_MESSAGES
    stamps = np.arange(len(got.stamp_ns)) * 500_000
    assert np.array_equal(got.stamp_ns, stamps) and np.array_equal(got.value, stamps * 1e-9)


def test_metadata_yaml_counts_every_topic(pair):
    info = yaml.safe_load((pair[0] / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {SAMPLE_CLOCK: PAIR_SAMPLES, SENSOR_VOLTAGE: PAIR_SAMPLES,
                      ACTUATOR_COMMAND: PAIR_SAMPLES, PARAMETER_LOG: 1 + len(CHANGES)}
    assert info['duration']['nanoseconds'] == (PAIR_SAMPLES - 1) * PERIOD_NS
    assert info['files'][0]['message_count'] == info['message_count'] == sum(counts.values())
