"""Bags open in tools that know nothing of this package: the MCAP project's own Python
readers, rosbags for sqlite3, and metadata.yaml as rosbag2 expects it."""
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from harness.synthetic_bags import CHANGES, SHIPPED, simulate, write_bag

from shearpiezo_ros.bag.store import TYPESTORE


@pytest.mark.parametrize('source', ['shipped', 'synthetic'])
def test_mcap_ros2_decodes_every_message_from_the_definitions_in_the_bag(tmp_path, source):
    if source == 'shipped':
        path, expected = SHIPPED, 9006
    else:
        v_s, commands = simulate(1000, CHANGES)
        path, expected = write_bag(tmp_path / 'b', v_s, commands, CHANGES), 3000 + 1 + sum(k < 1000 for k in CHANGES)
    (mcap_file,) = path.glob('*.mcap')
    decoded = 0
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None  # a closed bag has its summary and index
        for schema, channel, message, ros_msg in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            if channel.topic == '/sensor/voltage':
                assert message.log_time == ros_msg.header.stamp.sec * 10**9 + \
                    ros_msg.header.stamp.nanosec
            decoded += 1
    assert decoded == expected


@pytest.mark.parametrize('version', [8, 9])
def test_rosbags_reads_back_every_sqlite3_message(tmp_path, version):
    v_s, commands = simulate(500, {100: {'gain': 0.5}})
    path = write_bag(tmp_path / 'b', v_s, commands, {100: {'gain': 0.5}}, 'sqlite3', version)
    with Reader(path) as reader:
        values = [TYPESTORE.deserialize_cdr(data, c.msgtype).vector.x
                  for c, _, data in reader.messages() if c.topic == '/sensor/voltage']
    assert values == v_s.tolist()


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('version', [8, 9])
def test_metadata_yaml_has_the_fields_rosbag2_reads(tmp_path, storage, version):
    v_s, commands = simulate(100, {})
    path = write_bag(tmp_path / 'b', v_s, commands, {}, storage, version)
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == version and info['storage_identifier'] == storage
    assert info['relative_file_paths'] == [f'b.{"mcap" if storage == "mcap" else "db3"}']
    assert info['message_count'] == 301 and info['duration']['nanoseconds'] == 99 * 500_000
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    voltage = topics['/sensor/voltage']
    assert voltage['message_count'] == 100
    meta = voltage['topic_metadata']
    assert meta['type'] == 'geometry_msgs/msg/Vector3Stamped'
    assert meta['serialization_format'] == 'cdr'
    assert meta['type_description_hash'].startswith('RIHS01_')
    qos = meta['offered_qos_profiles']
    if version == 9:  # a list of mappings, policies by name (what Jazzy's rosbag2 writes)
        assert qos[0]['reliability'] == 'reliable' and qos[0]['depth'] == 100
    else:  # Humble: a YAML document in a string
        assert yaml.safe_load(qos)[0]['reliability'] == 1
