import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from harness.synthetic_bags import simulate, write_bag

from shearpiezo_ros import cdr
from shearpiezo_ros.bag import (ACTUATOR_COMMAND, CHUNK_COMPRESSIONS, SENSOR_VOLTAGE, BagError,
                                mcap_scan)
from shearpiezo_ros.bag.reader import open_bag
from shearpiezo_ros.bag.store import BagWriter


# Three 1 MB chunks (~2.3 MB of records), as many as the cuts need: the cut at half the
# file and the damage a third of the way in fall inside the middle chunk, the cut at two
# thirds inside it or its message indexes; a whole chunk before, one lost after, whatever
# the compression.
LONG_SAMPLES = 12000


def test_scalars_decode_stamps_and_values(recorded_bag):
    s = open_bag(recorded_bag).scalars(SENSOR_VOLTAGE)
    assert s.stamp_ns[:3].tolist() == [0, 500_000, 1_000_000] and s.stamp_ns.dtype == np.int64
    assert np.array_equal(s.value, simulate(2000, {})[0])


def test_a_missing_path_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match='nothere'):
        open_bag(tmp_path / 'nothere')


@pytest.mark.parametrize('make', [
    lambda p: p.mkdir(),
    lambda p: p.write_text('hello'),
    lambda p: (p.mkdir(), (p / 'metadata.yaml').write_text(': : not yaml [')),
    lambda p: (p.mkdir(), (p / 'p.mcap').write_bytes(b'not an mcap file at all')),
])
def test_what_is_not_a_bag_gives_one_error_naming_the_path(tmp_path, make):
    path = tmp_path / 'thing'
    make(path)
    with pytest.raises(BagError, match=str(path)):
        open_bag(path)


def test_a_missing_topic_and_a_type_mismatch_are_named(recorded_bag):
    bag = open_bag(recorded_bag)
    with pytest.raises(BagError, match='no topic /laser/tip_displacement'):
        bag.scalars('/laser/tip_displacement')
    with pytest.raises(BagError, match='/rig/parameter_log is rcl_interfaces/msg/Parameter'):
        bag.scalars('/rig/parameter_log')


def test_an_existing_bag_is_not_overwritten_unless_asked(recorded_bag):
    before = sorted(os.listdir(recorded_bag))
    with pytest.raises(BagError, match='exists already'):
        BagWriter(recorded_bag)
    assert sorted(os.listdir(recorded_bag)) == before
    BagWriter(recorded_bag, overwrite=True).close()
    assert open_bag(recorded_bag).topics == {}


def test_overwrite_never_removes_a_directory_that_is_not_a_bag(tmp_path):
    (tmp_path / 'mine').mkdir()
    (tmp_path / 'mine' / 'notes.txt').write_text('keep')
    with pytest.raises(BagError, match='not a bag'):
        BagWriter(tmp_path / 'mine', overwrite=True)
    assert (tmp_path / 'mine' / 'notes.txt').read_text() == 'keep'


@pytest.mark.parametrize('chunk_compression', CHUNK_COMPRESSIONS)
def test_a_killed_recorder_bag_reads_its_whole_chunks_and_says_where_it_stops(
        tmp_path, copied_bag, chunk_compression):
    """What SIGKILL leaves: no metadata.yaml, the MCAP cut in the middle of a chunk."""
    path = copied_bag(tmp_path, LONG_SAMPLES, {}, chunk_compression)
    mcap = path / 'run.mcap'
    (path / 'metadata.yaml').unlink()
    whole = open_bag(path).scalars(SENSOR_VOLTAGE)  # not cut yet: only the summary is ignored
    size = mcap.stat().st_size
    os.truncate(mcap, size // 2)
    bag = open_bag(path)
    assert bag.damage.startswith('damaged from byte ') and 'after log time' in bag.damage
    part = bag.scalars(SENSOR_VOLTAGE)
    assert 0 < len(part.stamp_ns) < len(whole.stamp_ns)
    assert np.array_equal(part.value, whole.value[:len(part.value)])  # a prefix, in order
    # the cut may fall between a sample's voltage and its command
    assert len(part.stamp_ns) - len(bag.scalars(ACTUATOR_COMMAND).stamp_ns) in (0, 1)


@pytest.mark.parametrize('chunk_compression', CHUNK_COMPRESSIONS)
def test_a_truncated_bag_with_its_metadata_falls_back_to_the_whole_chunks(
        tmp_path, copied_bag, chunk_compression):
    path = copied_bag(tmp_path, LONG_SAMPLES, {}, chunk_compression)
    os.truncate(path / 'run.mcap', (path / 'run.mcap').stat().st_size * 2 // 3)
    bag = open_bag(path)
    assert bag.damage and 0 < len(bag.scalars(SENSOR_VOLTAGE).stamp_ns) < LONG_SAMPLES


def middle_of_a_chunk(data, start):
    """The middle of the first chunk record that ends after byte ``start`` of an MCAP file
    (compressed chunks are small beside their message indexes)."""
    offset = 8
    while True:
        op, _, end = mcap_scan._record(memoryview(data), offset)
        if op == mcap_scan.OP_CHUNK and end > start:
            return (offset + end) // 2
        offset = end


@pytest.mark.parametrize('chunk_compression', CHUNK_COMPRESSIONS)
def test_corrupted_bytes_inside_a_chunk_are_reported(tmp_path, copied_bag, chunk_compression):
    path = copied_bag(tmp_path, LONG_SAMPLES, {}, chunk_compression)
    mcap = path / 'run.mcap'
    data = bytearray(mcap.read_bytes())
    at = middle_of_a_chunk(data, len(data) // 3)
    data[at:at + 64] = b'\xff' * 64
    mcap.write_bytes(bytes(data))
    (path / 'metadata.yaml').unlink()
    bag = open_bag(path)
    assert bag.damage and 'damaged from byte' in bag.damage


def test_a_damaged_sqlite3_bag_is_one_error(tmp_path):
    v_s, commands = simulate(200, {})
    path = write_bag(tmp_path / 'run', v_s, commands, {}, storage='sqlite3')
    (path / 'run.db3').write_bytes(b'garbage' * 100)
    with pytest.raises(BagError, match='run'):
        open_bag(path).scalars(SENSOR_VOLTAGE)


def test_messages_after_close_are_dropped_and_the_bag_stays_whole(tmp_path):
    writer = BagWriter(tmp_path / 'b')
    topic = writer.add_topic('/daq/sample_clock', 'rosgraph_msgs/msg/Clock')
    writer.write(topic, 0, cdr.pack_clock(0))
    writer.close()
    writer.write(topic, 1, cdr.pack_clock(1))
    writer.close()
    assert open_bag(tmp_path / 'b').topics['/daq/sample_clock'].count == 1


KILLED_SQLITE_WRITER = '''
import os, signal, sys
from shearpiezo_ros import cdr
from shearpiezo_ros.bag.store import BagWriter
writer = BagWriter(sys.argv[1], 'sqlite3')
topic = writer.add_topic('/sensor/voltage', 'geometry_msgs/msg/Vector3Stamped')
for k in range(100000):
    writer.write(topic, k * 500_000, cdr.pack_scalar(k * 500_000, 1.0))
os.kill(os.getpid(), signal.SIGKILL)
'''


def test_a_killed_sqlite3_recording_says_that_nothing_was_committed(tmp_path):
    path = tmp_path / 'killed'
    subprocess.run([sys.executable, '-c', KILLED_SQLITE_WRITER, str(path)])
    before = {p.name: p.read_bytes() for p in path.iterdir()}
    with pytest.raises(BagError) as error:
        open_bag(path)
    assert str(error.value).startswith(f'{path}: no metadata.yaml: this sqlite3 bag was never '
                                       'closed')
    assert 'commits messages only when it closes the bag, so it holds no message ' \
        '(killed.db3-journal holds the uncommitted transaction)' in str(error.value)
    assert {p.name: p.read_bytes() for p in path.iterdir()} == before  # nothing rolled back


def test_a_sqlite3_bag_without_its_metadata_says_what_it_holds(tmp_path):
    v_s, commands = simulate(200, {})
    path = write_bag(tmp_path / 'run', v_s, commands, {}, storage='sqlite3')
    (path / 'metadata.yaml').unlink()
    with pytest.raises(BagError, match='it holds 601 committed messages, which this reader '
                       'does not read without metadata.yaml'):
        open_bag(path)
    (path / 'run.db3').write_bytes(b'garbage' * 100)
    with pytest.raises(BagError, match='run.db3 is not a readable sqlite3 bag either'):
        open_bag(path)


def test_an_empty_mcap_file_says_that_nothing_was_written(tmp_path):
    """What a recorder killed before its first chunk leaves (rosbags buffers until then)."""
    (tmp_path / 'run').mkdir()
    (tmp_path / 'run' / 'run.mcap').write_bytes(b'')
    with pytest.raises(BagError, match='run.mcap: empty .a recorder stopped before it wrote '
                       'its first chunk.'):
        open_bag(tmp_path / 'run')


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(version=st.one_of(st.integers(max_value=0), st.integers(min_value=10, max_value=10**30)))
def test_a_metadata_version_the_reader_does_not_read_is_refused_naming_those_it_reads(
        recorded_bag, version):
    meta = recorded_bag / 'metadata.yaml'
    text = meta.read_text()
    meta.write_text(text.replace('version: 9', f'version: {version}', 1))
    try:
        with pytest.raises(BagError) as error:
            open_bag(recorded_bag)
    finally:
        meta.write_text(text)
    assert str(error.value) == (f'{meta}: metadata version {version}: this reader reads '
                                'versions 1 to 9')


@pytest.mark.parametrize('storage, suffix', [('mcap', '.mcap'), ('sqlite3', '.db3')])
def test_a_storage_file_opens_with_the_metadata_beside_it(tmp_path, storage, suffix):
    v_s, commands = simulate(200, {})
    path = write_bag(tmp_path / 'run', v_s, commands, {}, storage=storage)
    bag = open_bag(path / f'run{suffix}')
    assert (bag.damage, bag.version, bag.storage) == (None, 9, storage)
    assert np.array_equal(bag.scalars(SENSOR_VOLTAGE).value, v_s)


def test_a_storage_file_beside_the_metadata_of_another_says_so(tmp_path):
    v_s, commands = simulate(200, {})
    path = write_bag(tmp_path / 'run', v_s, commands, {})
    (path / 'run.mcap').rename(path / 'other.mcap')
    bag = open_bag(path / 'other.mcap')
    assert bag.version is None
    assert bag.damage == f'no metadata.yaml names it ({path / "metadata.yaml"} describes ' \
        'run.mcap)'
