"""Bag writing without ROS: round trip through rosbags' AnyReader, stamps, chunks, recovery."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from rosbags.highlevel import AnyReader

from softleg_control.bags.codec import jazzy_typestore
from softleg_control.bags.recording import (
    KNOWN_TOPICS,
    BagWriter,
    leading_stamp,
    recording_qos,
    recover,
    starts_with_stamp,
)
from softleg_control.errors import RecordingError

STORE = jazzy_typestore()
JointState = STORE.types['sensor_msgs/msg/JointState']
Header = STORE.types['std_msgs/msg/Header']
Time = STORE.types['builtin_interfaces/msg/Time']
Clock = STORE.types['rosgraph_msgs/msg/Clock']
Float64MultiArray = STORE.types['std_msgs/msg/Float64MultiArray']
MultiArrayLayout = STORE.types['std_msgs/msg/MultiArrayLayout']


def stamp(ns: int):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# Sample i of a 1 kHz stream is stamped i ms + 123.457 us: neither whole milliseconds nor whole
# microseconds, so a recorder that rounded or truncated stamps to either fails the tests.
SUB_MS_NS = 123_457


def stamp_ns(i: int) -> int:
    return i * 1_000_000 + SUB_MS_NS


def joint_state(i: int, little_endian: bool = True) -> bytes:
    """Sample ``i`` of a 1 kHz stream: stamp ``stamp_ns(i)``, values that identify ``i``."""
    msg = JointState(header=Header(stamp=stamp(stamp_ns(i)), frame_id=''),
                     name=['joint1', 'joint2'],
                     position=np.array([0.001 * i, -0.5]), velocity=np.array([1.0, float(i)]),
                     effort=np.array([0.25, -0.25]))
    return bytes(STORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState',
                                     little_endian=little_endian))


def clock(i: int) -> bytes:
    return bytes(STORE.serialize_cdr(Clock(clock=stamp(stamp_ns(i))),
                                     'rosgraph_msgs/msg/Clock'))


def command(i: int) -> bytes:
    msg = Float64MultiArray(layout=MultiArrayLayout(dim=[], data_offset=0),
                            data=np.array([0.01 * i, -0.01 * i]))
    return bytes(STORE.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray'))


def write_run(path, n: int, **kwargs) -> None:
    with BagWriter(path, **kwargs) as bag:
        js = bag.add_topic('/joint_states', KNOWN_TOPICS['/joint_states'])
        clk = bag.add_topic('/clock', KNOWN_TOPICS['/clock'])
        cmd = bag.add_topic('/motor_displacement_controller/commands',
                            KNOWN_TOPICS['/motor_displacement_controller/commands'])
        for i in range(n):
            clk.write(clock(i), receive_ns=-1)  # stamped: the receive time is not used
            js.write(joint_state(i), receive_ns=-1)
            cmd.write(command(i), receive_ns=i * 1_000_000 + 500)


def read_back(path):
    out: dict[str, list] = {}
    with AnyReader([path], default_typestore=STORE) as reader:
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            out.setdefault(connection.topic, []).append((timestamp, msg))
    return out


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_counts_values_and_bag_times(tmp_path, storage):
    n = 1500  # > 1 MiB of messages: the MCAP writer closes at least one chunk on its own
    path = tmp_path / 'run'
    write_run(path, n, storage=storage, custom_data={'softleg.alpha': '0.3'})
    read = read_back(path)
    assert {topic: len(msgs) for topic, msgs in read.items()} == {
        '/joint_states': n, '/clock': n, '/motor_displacement_controller/commands': n}
    for i, (timestamp, msg) in enumerate(read['/joint_states']):
        # bag time of a stamped message = its header stamp, to the nanosecond
        assert timestamp == stamp_ns(i)
        assert msg.name == ['joint1', 'joint2']
        np.testing.assert_array_equal(msg.position, [0.001 * i, -0.5])
        np.testing.assert_array_equal(msg.velocity, [1.0, float(i)])
    assert [t for t, _ in read['/clock']] == [stamp_ns(i) for i in range(n)]
    for i, (timestamp, msg) in enumerate(read['/motor_displacement_controller/commands']):
        assert timestamp == i * 1_000_000 + 500  # no stamp in the type: the receive time
        np.testing.assert_array_equal(msg.data, [0.01 * i, -0.01 * i])

    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == storage
    assert info['message_count'] == 3 * n
    assert info['custom_data'] == {'softleg.alpha': '0.3'}
    for entry in info['topics_with_message_count']:
        assert entry['message_count'] == n
        meta = entry['topic_metadata']
        assert meta['type'] == KNOWN_TOPICS[meta['name']]
        assert meta['type_description_hash'].startswith('RIHS01_')
        (qos,) = meta['offered_qos_profiles']
        assert (qos['reliability'], qos['durability'], qos['depth']) == (
            'reliable', 'volatile', 1000)
    # first message: command 0 received at 500 ns (before clock 0 stamped 123_457 ns); last:
    # the state and clock n - 1 stamped (n - 1) ms + 123_457 ns, after command n - 1 (+ 500 ns)
    assert info['starting_time']['nanoseconds_since_epoch'] == 500
    assert info['duration']['nanoseconds'] == (n - 1) * 1_000_000 + SUB_MS_NS - 500


def test_mcap_carries_full_message_definitions_and_summary(tmp_path):
    path = tmp_path / 'run'
    write_run(path, 10)
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', 'run.mcap']
    with (path / 'run.mcap').open('rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 30
        schemas = {s.name: s for s in summary.schemas.values()}
        js = schemas['sensor_msgs/msg/JointState']
        assert js.encoding == 'ros2msg'
        # the definition embeds its dependencies, as ros2 bag record writes them
        assert 'MSG: std_msgs/Header' in js.data.decode()
        assert 'MSG: builtin_interfaces/Time' in js.data.decode()
        channels = {c.topic: c for c in summary.channels.values()}
        assert channels['/joint_states'].message_encoding == 'cdr'
        assert 'reliable' in channels['/joint_states'].metadata['offered_qos_profiles']


def test_refuses_to_overwrite_and_rejects_bad_arguments(tmp_path):
    path = tmp_path / 'run'
    path.mkdir()
    with pytest.raises(RecordingError, match='exists already'):
        BagWriter(path)
    with pytest.raises(RecordingError, match="unknown storage 'rosbag1'"):
        BagWriter(tmp_path / 'other', storage='rosbag1')
    with pytest.raises(RecordingError, match='must be a string'):
        BagWriter(tmp_path / 'other', custom_data={'softleg.alpha': 0.3})
    with pytest.raises(RecordingError, match='depth'):
        recording_qos(0)
    with BagWriter(tmp_path / 'ok') as bag:
        bag.add_topic('/joint_states', KNOWN_TOPICS['/joint_states'])
        with pytest.raises(RecordingError, match='added twice'):
            bag.add_topic('/joint_states', KNOWN_TOPICS['/joint_states'])
        with pytest.raises(RecordingError, match='not in the typestore'):
            bag.add_topic('/x', 'softleg/msg/Nothing')


def test_which_types_start_with_a_stamp():
    assert starts_with_stamp(STORE, 'sensor_msgs/msg/JointState')  # Header first
    assert starts_with_stamp(STORE, 'rosgraph_msgs/msg/Clock')  # Time first
    assert starts_with_stamp(STORE, 'geometry_msgs/msg/PoseStamped')
    assert not starts_with_stamp(STORE, 'std_msgs/msg/Float64MultiArray')
    assert not starts_with_stamp(STORE, 'std_msgs/msg/Float64')


def test_leading_stamp_of_both_byte_orders():
    # sample 12345 is stamped 12.345 s + 123_457 ns = 12_345_123_457 ns
    assert leading_stamp(joint_state(12345)) == 12_345_123_457
    assert leading_stamp(joint_state(12345, little_endian=False)) == 12_345_123_457
    assert leading_stamp(b'\x00\x01\x00\x00') is None  # too short
    assert leading_stamp(b'\x00\x07\x00\x00' + bytes(8)) is None  # not plain CDR


def test_flushed_messages_survive_an_unclosed_file(tmp_path):
    # A killed recorder leaves the file as it was at the last write; copy it mid-run.
    path = tmp_path / 'run'
    bag = BagWriter(path).open()
    js = bag.add_topic('/joint_states', KNOWN_TOPICS['/joint_states'])
    for i in range(100):
        js.write(joint_state(i), 0)
    bag.flush()
    for i in range(100, 150):
        js.write(joint_state(i), 0)  # pending in memory, lost by a kill
    killed = tmp_path / 'killed'
    killed.mkdir()
    shutil.copy(path / 'run.mcap', killed / 'killed.mcap')
    bag.close()

    recovered = []
    with (killed / 'killed.mcap').open('rb') as stream:
        with pytest.raises(EndOfFile):  # no summary, no footer
            for _, channel, message in NonSeekingReader(stream).iter_messages(
                    log_time_order=False):
                recovered.append((channel.topic, message.log_time))
    assert recovered == [('/joint_states', stamp_ns(i)) for i in range(100)]

    counts = recover(killed, tmp_path / 'recovered')
    assert counts == {'/joint_states': 100}
    read = read_back(tmp_path / 'recovered')
    assert [t for t, _ in read['/joint_states']] == [stamp_ns(i) for i in range(100)]
    np.testing.assert_array_equal(read['/joint_states'][99][1].position, [0.099, -0.5])
    with pytest.raises(RecordingError, match='no .mcap file'):
        recover(tmp_path / 'recovered' / 'nothing', tmp_path / 'again')


@pytest.mark.parametrize('names, lengths', [
    (('joint1', 'joint2'), (2, 2, 2)), (('joint1', 'joint2'), (2, 0, 0)), ((), (0, 0, 0)),
    (('a',), (1, 1, 0)), (('theta', 'r', 'theta_dot', 'X_dot', 'status'), (5, 0, 0))])
@pytest.mark.parametrize('frame_id', ['', 'base_link'])
def test_message_encoder_layouts_equal_rosbags_serialization(names, lengths, frame_id):
    from softleg_control.bags.codec import MessageEncoder

    encoder = MessageEncoder()
    arrays = [[0.1 * (i + 1) + j for i in range(n)] for j, n in enumerate(lengths)]
    msg = JointState(header=Header(stamp=stamp(987_654_321_012), frame_id=frame_id),
                     name=list(names), position=np.array(arrays[0], dtype=float),
                     velocity=np.array(arrays[1], dtype=float),
                     effort=np.array(arrays[2], dtype=float))
    expected = bytes(STORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))
    assert encoder.joint_state(987_654_321_012, names, *arrays, frame_id=frame_id) == expected
    assert encoder._joint_layouts  # the struct layout was built, checked and used
    assert all(layout is not None for layout in encoder._joint_layouts.values())
    assert encoder.clock(stamp_ns(987_654)) == clock(987_654)
    assert encoder.float64_array([0.01, -0.01]) == command(1)


def test_batched_mcap_writes_are_rosbags_writes_byte_for_byte(tmp_path):
    # BagWriter batches the messages into rosbags' chunk; rosbags' own per-message write is
    # the reference: the same file, chunk boundaries (> 2 MiB written: three chunks), a flush
    # (chunk closed early) and a topic added mid-run included
    from rosbags.rosbag2 import StoragePlugin, Writer

    from softleg_control.bags.recording import BAG_VERSION, WRITE_BATCH

    clocks = [clock(i) for i in range(300)]
    states = [joint_state(i) for i in range(300)]
    n = 3 * WRITE_BATCH + 100
    topics = ['/clock', '/joint_states', '/motor_displacement_controller/commands']

    def messages(k):
        for i in range(k):
            yield 0, clocks[i % 300], 10 * i
            yield 1, states[i % 300], 10 * i + 1
            if i >= 1000:
                yield 2, command(i % 7) * (1 + i % 3), 10 * i + 2  # varying sizes

    (tmp_path / 'reference').mkdir()
    reference = Writer(tmp_path / 'reference' / 'run', version=BAG_VERSION,
                       storage_plugin=StoragePlugin.MCAP)
    reference.open()
    connections = [reference.add_connection(t, KNOWN_TOPICS[t], typestore=STORE,
                                            offered_qos_profiles=[recording_qos()])
                   for t in topics[:2]]
    (tmp_path / 'batched').mkdir()
    with BagWriter(tmp_path / 'batched' / 'run') as bag:
        writers = [bag.add_topic(t, KNOWN_TOPICS[t]) for t in topics[:2]]
        for i, (topic, data, t_ns) in enumerate(messages(n)):
            if i == 5000:
                bag.flush()
                reference.storage.close_chunk()
            if topic == 2 and len(writers) == 2:
                writers.append(bag.add_topic(topics[2], KNOWN_TOPICS[topics[2]]))
                connections.append(reference.add_connection(
                    topics[2], KNOWN_TOPICS[topics[2]], typestore=STORE,
                    offered_qos_profiles=[recording_qos()]))
            writers[topic].write_at(data, t_ns)
            reference.write(connections[topic], t_ns, data)
    reference.close()
    batched = (tmp_path / 'batched' / 'run' / 'run.mcap').read_bytes()
    assert len(batched) > 2 * 2**20
    assert batched == (tmp_path / 'reference' / 'run' / 'run.mcap').read_bytes()
    assert bag.counts == {t: c for t, c in zip(topics, (n, n, n - 1000), strict=True)}
    assert sum(1 for _ in make_reader((tmp_path / 'batched' / 'run' / 'run.mcap').open('rb'))
               .iter_messages()) == 3 * n - 1000


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_block_writes_are_message_writes_byte_for_byte(tmp_path, storage):
    # write_block merges the topics' blocks by bag time, equal times in the order of the
    # blocks: three topics with equal and interleaved stamps, a message written one by one
    # before (pending in the batch), a chunk crossed (> 1 MiB per call: index entries and
    # channel order of the new chunk), a block with two messages of one stamp, the counts;
    # against write_at of each message in the merged order. SQLite (and a tap) go message by
    # message through write_at.
    from softleg_control.bags.blocks import FixedLayout
    from softleg_control.bags.codec import MessageEncoder

    encoder = MessageEncoder()
    names = [f'q{i}' for i in range(40)]
    states = FixedLayout(lambda t, v: encoder.joint_state(t, names, v), len(names))
    clocks = FixedLayout(lambda t, v: encoder.clock(t), 0)
    commands = FixedLayout(lambda t, v: encoder.float64_array(v), 2, stamped=False)
    rng = np.random.default_rng(5)
    n = 3000   # 3000 x 400 bytes of states: a chunk boundary inside every block
    t_states = np.arange(n, dtype=np.int64) * 1_000_000 + SUB_MS_NS
    t_clocks = t_states[::3]
    t_commands = t_states + (np.arange(n) % 2)   # every other one after its state
    values, command_values = rng.standard_normal((n, len(names))), rng.standard_normal((n, 2))

    def blocks(s):
        return [(s[0], t_commands, commands.encode(t_commands, command_values)),
                (s[1], t_states, states.encode(t_states, values)),
                (s[2], t_clocks, clocks.encode(t_clocks))]

    t_twice = t_states[-1] + np.array([1, 1, 2])   # the clock's first two at one stamp
    twice_order = [(int(t_twice[0]), 1, 0)] + [(int(t), 2, i) for i, t in enumerate(t_twice)]

    def twice(s):
        return [(s[1], t_twice[:1], states.encode(t_twice[:1], values[:1])),
                (s[2], t_twice, clocks.encode(t_twice))]

    order = sorted([(t, 0, i) for i, t in enumerate(t_commands.tolist())]
                   + [(t, 1, i) for i, t in enumerate(t_states.tolist())]
                   + [(t, 2, i) for i, t in enumerate(t_clocks.tolist())])
    topics = ['/motor_displacement_controller/commands', '/softleg_controller/state', '/clock']
    for name in ('single', 'blocks'):
        with BagWriter(tmp_path / name, storage=storage) as bag:
            writers = [bag.add_topic(t, KNOWN_TOPICS[t]) for t in topics]
            writers[2].write_at(clock(0), 0)
            if name == 'blocks':
                bag.write_block(blocks(writers))
                bag.write_block(blocks(writers)[:1])   # again: the same stamps, one topic
                bag.write_block([(writers[1], t_states[:0], np.zeros((0, 8), np.uint8))])
                bag.write_block(twice(writers))
                continue
            data = [block[2] for block in blocks(writers)]
            for t, k, i in order + [(t, 0, i) for i, t in enumerate(t_commands.tolist())]:
                writers[k].write_at(data[k][i].tobytes(), t)
            for t, k, i in twice_order:
                writers[k].write_at(twice(writers)[k - 1][2][i].tobytes(), t)
        assert bag.counts == dict(zip(topics, (2 * n, n + 1, n // 3 + 4), strict=True))
    suffix = '.mcap' if storage == 'mcap' else '.db3'
    single = (tmp_path / 'single' / f'single{suffix}').read_bytes()
    blocked = (tmp_path / 'blocks' / f'blocks{suffix}').read_bytes()
    if storage == 'mcap':
        assert len(blocked) > 2 * 2**20 and blocked == single.replace(b'single', b'blocks')
    else:   # SQLite pages differ by file; compare the messages read back
        with AnyReader([tmp_path / 'single']) as a, AnyReader([tmp_path / 'blocks']) as b:
            assert [(c.topic, t, d) for c, t, d in a.messages()] == \
                [(c.topic, t, d) for c, t, d in b.messages()]


def test_fixed_layouts_equal_their_encoders_and_refuse_shapes_they_cannot_hold():
    from softleg_control.bags.blocks import FixedLayout
    from softleg_control.bags.codec import MessageEncoder

    encoder = MessageEncoder()
    layout = FixedLayout(lambda t, v: encoder.joint_state(t, ['a', 'b'], v[:2], v[2:], ()), 4)
    t = np.array([0, 1, 2_000_000_001, 987_654_321_012], dtype=np.int64)
    values = np.array([[0.0, -0.0, math.nan, math.inf], [1e-300, -2.5, 3.0, 4.0],
                       [-math.inf, 1.0, 2.0, 3.0], [5.0, 6.0, 7.0, 8.0]])
    rows = layout.encode(t, values)
    assert [r.tobytes() for r in rows] == [
        encoder.joint_state(int(s), ['a', 'b'], v[:2].tolist(), v[2:].tolist())
        for s, v in zip(t, values, strict=True)]
    with pytest.raises(RecordingError, match='double 0 is not at one place'):
        FixedLayout(lambda t, v: encoder.float64_array([v[0], v[0]]), 2, stamped=False)
    with pytest.raises(RecordingError, match='stamp is not in the message'):
        FixedLayout(lambda t, v: encoder.clock(0), 0)
    with pytest.raises(RecordingError, match='does not reproduce'):
        FixedLayout(lambda t, v: encoder.float64_array([v[0], abs(v[1])]), 2, stamped=False)


# Strings of every kind ruamel treats apart: plain, ones it must quote (numbers, bools, null,
# dates, indicators, ': ', ' #', edge spaces), ones it double-quotes (a quote that cannot stay
# plain, a tab, a line break, non-ASCII), long ones folded at 80 columns (single spaces and runs
# of them, a word longer than the line), a key past ruamel's 128-character simple key.
ODD_STRINGS = {
    'plain': 'abc', 'empty': '', 'number': '123', 'bool': 'true', 'null': 'null', 'yes': 'yes',
    'float': '1.5e3', 'date': '2001-12-14', 'hex': '0x1F', 'tilde': '~', 'colon': 'a: b',
    'end colon': 'a:', 'hash': 'a #b', 'inner': "it's", 'quote': "'x' y", 'dq': 'say "hi"',
    'lead': ' x', 'trail': 'x ', 'dash': '- x', 'ques': '? x', 'star': '*x', 'doc': '--- x',
    'dots': '...x', 'tab': 'a\tb', 'newline': 'a\nb', 'unicode': 'caf\u00e9',
    'long': ' '.join(f'w{i}' for i in range(60)), 'runs': 'a  b ' * 40, 'word': 'x' * 130,
    'json': '{"a": [1, 2], "b": "' + 'c d ' * 30 + '"}', 'k' * 130: 'long key',
}


def _ruamel_text(data) -> str:
    from io import StringIO

    from ruamel.yaml import YAML

    dumper = YAML(typ='safe')
    dumper.default_flow_style = False
    stream = StringIO()
    dumper.dump(data, stream)
    return stream.getvalue()


def _random_document(rng, depth=0):
    kind = rng.integers(6) if depth < 4 else 0
    if kind <= 2:
        words = rng.choice(['ab', 'x: y', '#', '"q"', '{1}', '12', 'null', '', ' ', '-', 'k' * 9],
                           size=rng.integers(1, 40))
        return ' '.join(words.tolist()) if kind else int(rng.integers(-10**9, 10**9))
    if kind == 3:
        return [_random_document(rng, depth + 1) for _ in range(rng.integers(0, 4))]
    keys = rng.choice(['a', 'name', 'b c', 'x_y.z', '1', 'true', 'k' * 40],
                      size=rng.integers(0, 5))
    return {str(k): _random_document(rng, depth + 1) for k in keys}


def test_metadata_yaml_is_ruamels_text(monkeypatch):
    # dump_yaml writes what rosbags' ruamel dump writes, or leaves the document to ruamel: most
    # random documents without it (no key past 80 columns, no empty or nested sequence item)
    from softleg_control.bags import metadata

    left = []
    monkeypatch.setattr(metadata, '_ruamel', lambda data: left.append(data) or _ruamel_text(data))
    documents = [ODD_STRINGS, {'top': {'odd': ODD_STRINGS, 'items': list(ODD_STRINGS.values())}},
                 [ODD_STRINGS, {'a': [], 'b': {}, 'c': None, 'd': False, 'e': [1, 'x']}],
                 [], {}, {'deep': [{'x': {'y': [{'z': 'v ' * 50}]}}]}]
    rng = np.random.default_rng(11)
    documents += [{'root': _random_document(rng)} for _ in range(400)]
    for document in documents:
        assert metadata.dump_yaml(document) == _ruamel_text(document)
    assert len(left) < len(documents) / 2
    without_odd = dict(ODD_STRINGS)
    for key in ('inner', 'quote', 'tab', 'newline', 'unicode', 'k' * 130):   # ruamel's
        del without_odd[key]
    metadata.dump_yaml(without_odd)
    assert left[-1] is not without_odd


def test_metadata_and_qos_profiles_are_rosbags_byte_for_byte(tmp_path):
    # BagWriter writes the connections and metadata.yaml itself: against rosbags' Writer with
    # the same custom data, several QoS profiles per topic, none, and an unused topic
    from rosbags.rosbag2 import StoragePlugin, Writer

    from softleg_control.bags.recording import BAG_VERSION, write_start_metadata

    profiles = {'/joint_states': [recording_qos()], '/clock': [recording_qos(5), recording_qos(7)],
                '/softleg_controller/state': []}
    (tmp_path / 'reference').mkdir()
    reference = Writer(tmp_path / 'reference' / 'run', version=BAG_VERSION,
                       storage_plugin=StoragePlugin.MCAP)
    for key, value in ODD_STRINGS.items():
        reference.set_custom_data(key, value)
    reference.open()
    # the run's parameters at the start of the file (recording.START_METADATA): softleg's own
    write_start_metadata(reference.storage.bio, ODD_STRINGS)
    (tmp_path / 'ours').mkdir()
    with BagWriter(tmp_path / 'ours' / 'run', custom_data=ODD_STRINGS) as bag:
        for topic, qos in profiles.items():
            connection = reference.add_connection(topic, KNOWN_TOPICS[topic], typestore=STORE,
                                                  offered_qos_profiles=qos)
            writer = bag.add_topic(topic, KNOWN_TOPICS[topic], qos)
            if topic == '/joint_states':
                for i in range(5):
                    reference.write(connection, stamp_ns(i), joint_state(i))
                    writer.write_at(joint_state(i), stamp_ns(i))
    reference.close()
    for name in ('metadata.yaml', 'run.mcap'):
        assert (tmp_path / 'ours' / 'run' / name).read_bytes() == \
            (tmp_path / 'reference' / 'run' / name).read_bytes()
