"""BagWriter / read_bag / recover_bag against rosbags and mcap_ros2 as independent readers."""

from __future__ import annotations

import os
import shutil
import signal
import struct
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest
import yaml
from helpers import wait_for
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.reader import read_ros2_messages

from susp_ros.bag.reader import BagError, read_bag
from susp_ros.bag.recover import recover_bag
from susp_ros.bag.writer import BagWriter, message_definition, type_description_hash

REPO = Path(__file__).resolve().parents[1]
T0 = 1_700_000_000_000_000_000
SEP = '=' * 80



# ---------------------------------------------------------------------------------------------
# fixtures: real CDR messages from rclpy
# ---------------------------------------------------------------------------------------------

def make_messages(n: int = 40) -> list[tuple[str, str, bytes, int, int, object]]:
    """(topic, type, cdr, log_ns, pub_ns, original) for 5 message types, interleaved."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import AccelStamped
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header

    out = []
    for i in range(n):
        t = T0 + i * 1_000_000
        stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
        h = Header(stamp=stamp, frame_id=f'base_{i}')
        # effort non-empty: Fast CDR pads an empty trailing float64 sequence by 4 bytes,
        # which rosbags' deserializer rejects (see test_fastcdr_trailing_padding).
        js = JointState(header=h, name=['body', 'wheel'], position=[0.1 * i, -0.2 * i],
                        velocity=[1.0, 2.0], effort=[0.0, 0.5 * i])
        acc = AccelStamped(header=h)
        acc.accel.linear.z = 9.81 + i
        acc.accel.angular.x = -0.5 * i
        clk = Clock(clock=stamp)
        diag = DiagnosticArray(header=h, status=[DiagnosticStatus(
            level=DiagnosticStatus.WARN if i % 2 else DiagnosticStatus.OK, name='susp',
            message=f'step {i}', hardware_id='sim',
            values=[KeyValue(key='travel_m', value=str(0.01 * i))])])
        for topic, typ, msg in (('/header', 'std_msgs/msg/Header', h),
                                ('/joint_states', 'sensor_msgs/msg/JointState', js),
                                ('/accel', 'geometry_msgs/msg/AccelStamped', acc),
                                ('/clock', 'rosgraph_msgs/msg/Clock', clk),
                                ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', diag)):
            out.append((topic, typ, serialize_message(msg), t + 17, t, msg))
    return out


def write_bag(bag_dir: Path, msgs, **kw) -> Path:
    w = BagWriter(bag_dir, **kw)
    for topic, typ, *_ in msgs:
        w.add_topic(topic, typ)
    for topic, _typ, data, log_ns, pub_ns, _m in msgs:
        w.write(topic, data, log_ns, pub_ns)
    w.close()
    return bag_dir


def expected_counts(msgs) -> dict[str, int]:
    counts: dict[str, int] = {}
    for topic, *_ in msgs:
        counts[topic] = counts.get(topic, 0) + 1
    return counts


# ---------------------------------------------------------------------------------------------
# round trip
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_rosbags_anyreader_decodes_everything(tmp_path, compression):
    from rosbags.highlevel import AnyReader

    msgs = make_messages()
    bag = write_bag(tmp_path / 'run', msgs, compression=compression, chunk_size=4096)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    meta_counts = {t['topic_metadata']['name']: t['message_count']
                   for t in meta['topics_with_message_count']}
    assert meta_counts == expected_counts(msgs)
    assert meta['message_count'] == len(msgs)

    seen: dict[str, int] = {}
    # AnyReader builds its types from the ros2msg schemas in the bag and checks every
    # type_description_hash (RIHS01) against them: definitions and hashes must agree.
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == meta_counts
        for conn, ts, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
            assert ts >= T0
            if conn.topic == '/accel':
                assert msg.accel.linear.z >= 9.81
            if conn.topic == '/diagnostics':
                assert msg.status[0].values[0].key == 'travel_m'
    assert seen == meta_counts


def test_mcap_ros2_decodes_everything(tmp_path):
    msgs = make_messages()
    bag = write_bag(tmp_path / 'run', msgs, chunk_size=2048)
    mcap_file = bag / 'run_0.mcap'
    originals = {(m[0], m[3]): m[5] for m in msgs}

    n = 0
    for m in read_ros2_messages(str(mcap_file)):
        n += 1
        orig = originals[(m.channel.topic, m.log_time_ns)]
        if m.channel.topic == '/joint_states':
            assert list(m.ros_msg.position) == pytest.approx(list(orig.position))
            assert m.ros_msg.header.frame_id == orig.header.frame_id
        if m.channel.topic == '/clock':
            assert m.ros_msg.clock.sec == orig.clock.sec
    assert n == len(msgs)

    with mcap_file.open('rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages())
    assert len(decoded) == len(msgs)
    assert all(d.decoded_message is not None for d in decoded)


def test_read_bag_api(tmp_path):
    msgs = make_messages(12)
    bag = read_bag(write_bag(tmp_path / 'b', msgs))
    assert bag.counts == expected_counts(msgs)
    assert bag.topics['/accel'] == 'geometry_msgs/msg/AccelStamped'
    assert 'diagnostic_msgs/msg/DiagnosticArray' in bag.types
    assert bag.message_count == len(msgs)
    assert bag.starting_time_ns == T0 + 17
    assert bag.duration_ns == 11 * 1_000_000
    per = bag.by_topic()
    assert {k: len(v) for k, v in per.items()} == bag.counts
    first = per['/joint_states'][0]
    assert first.msg.name == ['body', 'wheel']
    assert first.log_time_ns == T0 + 17 and first.publish_time_ns == T0
    assert [m.sequence for m in per['/clock']] == list(range(1, 13))
    assert sum(1 for _ in bag.messages(['/header'])) == 12


# ---------------------------------------------------------------------------------------------
# layout
# ---------------------------------------------------------------------------------------------

def test_metadata_yaml_has_every_jazzy_field(tmp_path):
    msgs = make_messages(5)
    bag = write_bag(tmp_path / 'layout', msgs)
    assert sorted(p.name for p in bag.iterdir()) == ['layout_0.mcap', 'metadata.yaml']
    doc = yaml.safe_load((bag / 'metadata.yaml').read_text())
    assert list(doc) == ['rosbag2_bagfile_information']
    info = doc['rosbag2_bagfile_information']
    assert list(info) == ['version', 'storage_identifier', 'duration', 'starting_time',
                          'message_count', 'topics_with_message_count', 'compression_format',
                          'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                          'ros_distro']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['duration'] == {'nanoseconds': 4 * 1_000_000}
    assert info['starting_time'] == {'nanoseconds_since_epoch': T0 + 17}
    assert info['message_count'] == 25
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['relative_file_paths'] == ['layout_0.mcap']
    assert info['files'] == [{'path': 'layout_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': T0 + 17},
                              'duration': {'nanoseconds': 4 * 1_000_000},
                              'message_count': 25}]
    assert info['custom_data'] is None
    assert info['ros_distro'] == 'jazzy'
    for t in info['topics_with_message_count']:
        md = t['topic_metadata']
        assert list(md) == ['name', 'type', 'serialization_format', 'offered_qos_profiles',
                            'type_description_hash']
        assert md['serialization_format'] == 'cdr'
        assert md['type_description_hash'].startswith('RIHS01_')
        assert md['type_description_hash'] == type_description_hash(md['type'])
        (qos,) = md['offered_qos_profiles']
        assert list(qos) == ['history', 'depth', 'reliability', 'durability', 'deadline',
                             'lifespan', 'liveliness', 'liveliness_lease_duration',
                             'avoid_ros_namespace_conventions']
        assert qos['reliability'] == 'reliable' and qos['durability'] == 'volatile'
        assert t['message_count'] == 5


def test_rosbags_reads_the_metadata_yaml_pyyaml_wrote(tmp_path):
    """metadata.yaml (PyYAML's block style) as rosbags' rosbag2 reader parses it: counts, times, QoS,
    distro; custom_data values that look like numbers stay strings."""
    from rosbags.interfaces import QosHistory, QosReliability
    from rosbags.rosbag2 import Reader

    msgs = make_messages(5)
    w = BagWriter(tmp_path / 'meta')
    for topic, typ, *_ in msgs:
        w.add_topic(topic, typ)
    for topic, _typ, data, log_ns, pub_ns, _m in msgs:
        w.write(topic, data, log_ns, pub_ns)
    w.custom_data = {'status': 'complete', 'first_stamp': '0', 'recorded_s': '1.5', 'note': 'a: b # c'}
    w.close()
    with Reader(tmp_path / 'meta') as reader:
        assert reader.message_count == 25 and reader.ros_distro == 'jazzy'
        assert reader.start_time == T0 + 17 and reader.duration == 4 * 1_000_000 + 1
        for conn in reader.connections:
            assert conn.msgcount == 5
            (qos,) = conn.ext.offered_qos_profiles
            assert (qos.history, qos.depth, qos.reliability) == (QosHistory.UNKNOWN, 0, QosReliability.RELIABLE)
    custom = yaml.safe_load((tmp_path / 'meta' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert custom['custom_data'] == w.custom_data


def test_mcap_records_match_rosbag2_layout(tmp_path):
    bag = write_bag(tmp_path / 'rec', make_messages(3))
    with (bag / 'rec_0.mcap').open('rb') as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
        metas = list(reader.iter_metadata())
    assert header.profile == 'ros2'
    assert header.library
    assert {s.name for s in summary.schemas.values()} == {
        'std_msgs/msg/Header', 'sensor_msgs/msg/JointState', 'geometry_msgs/msg/AccelStamped',
        'rosgraph_msgs/msg/Clock', 'diagnostic_msgs/msg/DiagnosticArray'}
    for schema in summary.schemas.values():
        assert schema.encoding == 'ros2msg'
        assert schema.data.decode() == message_definition(schema.name)
    for ch in summary.channels.values():
        assert ch.message_encoding == 'cdr'
        assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        assert yaml.safe_load(ch.metadata['offered_qos_profiles'])[0]['history'] == 'unknown'
        assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
    assert summary.statistics.message_count == 15
    (meta,) = metas
    assert meta.name == 'rosbag2'
    serialized = yaml.safe_load(meta.metadata['serialized_metadata'])
    on_disk = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert serialized == on_disk


@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_bag_bytes_equal_the_mcap_writers_own(tmp_path, compression):
    """The project's MCAP writer against mcap's ``Writer`` (its public API, CRCs of the chunks, the
    data section and the summary on) fed the same schemas, channels, messages and metadata: the two
    files are the same bytes (several chunks: a small chunk size)."""
    from mcap.writer import CompressionType, Writer

    msgs = make_messages(60)
    bag = write_bag(tmp_path / 'ours', msgs, chunk_size=2048, compression=compression)
    ours = bag / 'ours_0.mcap'
    with ours.open('rb') as fh:
        reader = make_reader(fh)
        header, summary = reader.get_header(), reader.get_summary()
        (meta,) = list(reader.iter_metadata())
    theirs = tmp_path / 'theirs.mcap'
    with theirs.open('wb') as fh:
        w = Writer(fh, chunk_size=2048, enable_crcs=True, enable_data_crcs=True,
                   compression=CompressionType.ZSTD if compression == 'zstd' else CompressionType.NONE)
        w.start(profile=header.profile, library=header.library)
        registered: set[int] = set()
        for ch in summary.channels.values():  # as add_topic registers: a type's schema with its first topic
            schema = summary.schemas[ch.schema_id]
            if schema.id not in registered:
                assert w.register_schema(schema.name, schema.encoding, schema.data) == schema.id
                registered.add(schema.id)
            assert w.register_channel(ch.topic, ch.message_encoding, ch.schema_id, ch.metadata) == ch.id
        by_topic = {ch.topic: ch.id for ch in summary.channels.values()}
        sequence: dict[str, int] = {}
        for topic, _typ, data, log_ns, pub_ns, _m in msgs:
            sequence[topic] = sequence.get(topic, 0) + 1
            w.add_message(by_topic[topic], log_ns, data, pub_ns, sequence[topic])
        w.add_metadata(meta.name, meta.metadata)
        w.finish()
    with ours.open('rb') as fh:
        assert sum(isinstance(r, Chunk) for r in StreamReader(fh, emit_chunks=True).records) >= 3
    assert ours.read_bytes() == theirs.read_bytes()
    # and every CRC is there (0 would mean "not computed"), as an independent reader checks them
    with ours.open('rb') as fh:
        records = list(StreamReader(fh, emit_chunks=True).records)
    crcs = [r.uncompressed_crc for r in records if isinstance(r, Chunk)]
    crcs += [r.data_section_crc for r in records if type(r).__name__ == 'DataEnd']
    crcs += [r.summary_crc for r in records if type(r).__name__ == 'Footer']
    assert len(crcs) >= 5 and all(crcs)
    with ours.open('rb') as fh:
        assert sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages()) == len(msgs)


def test_mcap_writer_bytes_equal_the_mcap_writers_own_with_attachments_and_lz4(tmp_path):
    """Records BagWriter never writes, which the recovery carries over: attachments, other metadata,
    lz4 chunks, a channel registered between messages, a flush."""
    from mcap.writer import CompressionType, Writer

    from susp_ros.bag.mcap_writer import McapWriter

    def feed(w):
        w.start(profile='ros2', library='x')
        sid = w.register_schema('std_msgs/msg/Header', 'ros2msg', b'builtin_interfaces/Time stamp\nstring frame_id\n')
        a = w.register_channel('/a', 'cdr', sid, {'k': 'v'})
        for i in range(40):
            w.add_message(a, T0 + 40 - i, bytes(range(i % 50)), T0, i)  # log times out of order
            if i == 10:
                w.add_attachment(1, 2, 'notes.txt', 'text/plain', b'kept')
                w.register_channel('/b', 'cdr', 0)
            if i == 20:
                w.add_metadata('site', {'road': 'A1'})
                w.flush()
            if i > 10:
                w.add_message(2, T0 + i, b'\x00' * 12, T0, i)
        w.finish()

    for compression, theirs_c in (('lz4', CompressionType.LZ4), ('', CompressionType.NONE)):
        with (tmp_path / 'ours.mcap').open('wb') as fh:
            feed(McapWriter(fh, chunk_size=300, compression=compression))
        with (tmp_path / 'theirs.mcap').open('wb') as fh:
            feed(Writer(fh, chunk_size=300, compression=theirs_c, enable_crcs=True, enable_data_crcs=True))
        assert (tmp_path / 'ours.mcap').read_bytes() == (tmp_path / 'theirs.mcap').read_bytes(), compression


def test_message_definition_order_matches_rosbag2():
    text = message_definition('geometry_msgs/msg/AccelStamped')
    # Dependencies: sorted per level (std::set), depth first, each once; name as written.
    heads = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert heads == ['MSG: geometry_msgs/Accel', 'MSG: geometry_msgs/Vector3',
                     'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert text.count(SEP + '\nMSG: ') == 4
    assert '\n\n' + SEP + '\nMSG: geometry_msgs/Accel\n' in text
    diag = message_definition('diagnostic_msgs/msg/DiagnosticArray')
    assert [line for line in diag.splitlines() if line.startswith('MSG: ')] == [
        'MSG: diagnostic_msgs/DiagnosticStatus', 'MSG: diagnostic_msgs/KeyValue',
        'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    clock = message_definition('rosgraph_msgs/Clock')
    assert [line for line in clock.splitlines() if line.startswith('MSG: ')] == [
        'MSG: builtin_interfaces/Time']
    with pytest.raises(LookupError, match='nosuch_msgs/msg/Thing'):
        message_definition('nosuch_msgs/msg/Thing')


def test_writer_errors(tmp_path):
    w = BagWriter(tmp_path / 'e')
    with pytest.raises(KeyError, match='/nope'):
        w.write('/nope', b'', T0)
    with pytest.raises(LookupError):
        w.add_topic('/x', 'nosuch_msgs/msg/Thing')
    w.add_topic('/h', 'std_msgs/Header')
    w.add_topic('/h', 'std_msgs/msg/Header')  # same type again: no-op
    with pytest.raises(ValueError, match='already added'):
        w.add_topic('/h', 'std_msgs/msg/String')
    assert w.close() == w.close()  # idempotent
    with pytest.raises(RuntimeError, match='closed'):
        w.write('/h', b'', T0)
    with pytest.raises(ValueError, match='compression'):
        BagWriter(tmp_path / 'c', compression='lz4')


def test_fastcdr_trailing_padding(tmp_path):
    # rclpy (Fast CDR 2) serializes JointState with an empty trailing effort[] with 4 extra
    # alignment bytes; the bag stores the bytes as received and our reader decodes them.
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    js = JointState(name=['a'], position=[1.5], velocity=[2.5], effort=[])
    w = BagWriter(tmp_path / 'pad')
    w.add_topic('/js', 'sensor_msgs/msg/JointState')
    w.write('/js', serialize_message(js), T0)
    w.close()
    (m,) = read_bag(tmp_path / 'pad')['/js']
    assert list(m.msg.position) == [1.5] and list(m.msg.effort) == []


def test_empty_bag_is_readable(tmp_path):
    w = BagWriter(tmp_path / 'empty')
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    w.close()
    bag = read_bag(tmp_path / 'empty')
    assert bag.counts == {'/clock': 0} and list(bag.messages()) == []


# ---------------------------------------------------------------------------------------------
# refusing to overwrite / unwritable targets
# ---------------------------------------------------------------------------------------------

def test_overwrite_refused(tmp_path):
    bag = write_bag(tmp_path / 'keep', make_messages(2))
    before = (bag / 'keep_0.mcap').read_bytes()
    with pytest.raises(FileExistsError) as exc:
        BagWriter(bag)
    assert str(bag) in str(exc.value) and '\n' not in str(exc.value)
    assert (bag / 'keep_0.mcap').read_bytes() == before
    (tmp_path / 'plain_file').write_text('x')
    with pytest.raises(FileExistsError, match='not a directory'):
        BagWriter(tmp_path / 'plain_file')
    (tmp_path / 'empty_dir').mkdir()
    BagWriter(tmp_path / 'empty_dir').close()  # an existing empty dir is fine


def test_unwritable_target_fails_at_construction(tmp_path):
    (tmp_path / 'blocker').write_text('x')
    with pytest.raises(OSError, match='cannot create bag directory'):
        BagWriter(tmp_path / 'blocker' / 'bag')
    if os.geteuid() != 0:  # root ignores permission bits
        ro = tmp_path / 'ro'
        ro.mkdir()
        ro.chmod(0o500)
        try:
            with pytest.raises(PermissionError, match='not writable'):
                BagWriter(ro)
        finally:
            ro.chmod(0o700)


# ---------------------------------------------------------------------------------------------
# recovery of SIGKILLed / truncated recordings
# ---------------------------------------------------------------------------------------------

WRITER_CHILD = textwrap.dedent('''
    import sys
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from susp_ros.bag.writer import BagWriter
    n = int(sys.argv[2])
    w = BagWriter(sys.argv[1], chunk_size=int(sys.argv[3]))
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    for i in range(n):
        js = JointState(name=['body'], position=[float(i)])
        js.header.stamp.sec = i
        w.write('/joint_states', serialize_message(js), 10**18 + i, 10**18 + i)
    print('written', n, flush=True)
    sys.stdin.read()  # wait to be killed; never closes the writer
''')


def test_recover_after_sigkill(tmp_path):
    bag_dir = tmp_path / 'killed'
    n, chunk = 3000, 2048
    proc = subprocess.Popen([sys.executable, '-c', WRITER_CHILD, str(bag_dir), str(n), str(chunk)],
                            cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.append(proc.stdout.readline()), daemon=True)
    reader.start()
    try:
        assert wait_for(lambda: lines, timeout=120), 'writer child did not report'
        assert lines[0].split() == ['written', str(n)], proc.stderr.read()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    assert not (bag_dir / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='metadata.yaml'):
        read_bag(bag_dir)
    damaged = (bag_dir / 'killed_0.mcap').read_bytes()

    result = recover_bag(bag_dir)
    (fr,) = result.repaired
    assert fr.original == bag_dir / 'killed_0.mcap.orig'
    assert (bag_dir / 'killed_0.mcap.orig').read_bytes() == damaged
    assert sorted(p.name for p in bag_dir.iterdir()) == [
        'killed_0.mcap', 'killed_0.mcap.orig', 'metadata.yaml']
    info = yaml.safe_load(result.metadata_path.read_text())['rosbag2_bagfile_information']
    recovered = info['message_count']
    assert fr.messages == recovered
    # One JointState record here is > 80 bytes, so an unfinished chunk holds < chunk/80 msgs.
    per_chunk = chunk // 80 + 1
    assert n - per_chunk <= recovered <= n
    assert recovered > 0
    assert info['relative_file_paths'] == ['killed_0.mcap']
    topic = info['topics_with_message_count'][0]
    assert topic['message_count'] == recovered
    assert topic['topic_metadata']['type'] == 'sensor_msgs/msg/JointState'
    assert topic['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    assert topic['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'reliable'

    bag = read_bag(bag_dir)
    msgs = bag['/joint_states']
    assert len(msgs) == recovered
    assert [m.msg.position[0] for m in msgs] == [float(i) for i in range(recovered)]
    assert [m.sequence for m in msgs] == list(range(1, recovered + 1))
    from rosbags.highlevel import AnyReader

    with AnyReader([bag_dir]) as areader:
        assert sum(1 for _ in areader.messages()) == recovered


def _records(data: bytes) -> list[tuple[int, int]]:
    """(opcode, end offset) of every record of a complete MCAP file (walking the length fields)."""
    out, pos = [], 8
    while pos < len(data) - 8:
        opcode, length = struct.unpack_from('<BQ', data, pos)
        pos += 9 + length
        out.append((opcode, pos))
    return out


def test_recover_truncated_copy_keeps_every_complete_chunk(tmp_path):
    from rosbags.highlevel import AnyReader

    msgs = make_messages(60)
    full = write_bag(tmp_path / 'full', msgs, chunk_size=1500)
    data = (full / 'full_0.mcap').read_bytes()
    with (full / 'full_0.mcap').open('rb') as fh:
        summary = make_reader(fh).get_summary()
    records = _records(data)
    ends = [8] + [end for _op, end in records]
    (data_end,) = [end for op, end in records if op == 0x0F]  # DataEnd: the summary follows
    middle = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
    assert len(summary.chunk_indexes) >= 4
    cuts = {
        'inside a chunk': middle.chunk_start_offset + middle.chunk_length // 2,
        'after a chunk, before its message indexes': middle.chunk_start_offset + middle.chunk_length,
        'inside the summary': data_end + 20,
        'end magic torn': len(data) - 3,
    }
    for what, cut in cuts.items():
        complete = [c for c in summary.chunk_indexes if c.chunk_start_offset + c.chunk_length <= cut]
        expect = 0  # messages in the chunks that lie completely inside the kept prefix
        with (full / 'full_0.mcap').open('rb') as fh:
            for c in complete:
                fh.seek(c.chunk_start_offset + 1 + 8)
                chunk = Chunk.read(ReadDataStream(fh))
                expect += sum(isinstance(r, Message) for r in breakup_chunk(chunk))
        assert 0 < expect <= len(msgs), what
        cut_dir = tmp_path / f'cut{cut}'
        cut_dir.mkdir()
        (cut_dir / f'{cut_dir.name}_0.mcap').write_bytes(data[:cut])
        result = recover_bag(cut_dir)
        (fr,) = result.repaired
        assert fr.messages == expect, what
        assert fr.chunks == len(complete), what
        assert fr.dropped_bytes == cut - max(e for e in ends if e <= cut), what
        assert f'{fr.dropped_bytes} bytes dropped from the tail' in result.summary()
        assert (cut_dir / f'{cut_dir.name}_0.mcap.orig').read_bytes() == data[:cut]
        bag = read_bag(cut_dir)
        assert bag.message_count == expect
        assert sum(bag.counts.values()) == expect
        assert sum(1 for _ in bag.messages()) == expect
        with AnyReader([cut_dir]) as reader:
            assert sum(1 for _ in reader.messages()) == expect
        if cut > data_end:  # the data section was complete: the very same messages
            assert expect == len(msgs)
            assert [(m.topic, m.log_time_ns, m.publish_time_ns, m.sequence, m.data) for m in bag.messages()] == \
                [(m.topic, m.log_time_ns, m.publish_time_ns, m.sequence, m.data) for m in read_bag(full).messages()]
        else:
            assert expect < len(msgs)


def test_recover_intact_bag_is_a_noop_unless_forced(tmp_path):
    bag = write_bag(tmp_path / 'ok', make_messages(4))
    original = (bag / 'metadata.yaml').read_text()
    mcap_bytes = (bag / 'ok_0.mcap').read_bytes()
    result = recover_bag(bag)
    assert not result.metadata_written and not result.repaired
    assert 'nothing to recover' in result.summary() and '(20 messages)' in result.summary()
    again = recover_bag(bag)  # a second call: the same no-op
    assert again.metadata_path == bag / 'metadata.yaml' and not again.metadata_written and not again.repaired
    assert (bag / 'metadata.yaml').read_text() == original
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'ok_0.mcap']
    assert recover_bag(bag, force=True).metadata_written
    a = yaml.safe_load(original)['rosbag2_bagfile_information']
    b = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert a == b  # a complete bag recovers to identical metadata
    (bag / 'metadata.yaml').write_text(original[: len(original) // 3])
    recover_bag(bag)  # an invalid metadata.yaml is replaced (and kept as .bad)
    assert (bag / 'metadata.yaml.bad').exists()
    assert read_bag(bag).message_count == 20
    assert (bag / 'ok_0.mcap').read_bytes() == mcap_bytes  # a complete file is never rewritten
    assert not (bag / 'ok_0.mcap.orig').exists()


# ---------------------------------------------------------------------------------------------
# bad inputs: one-line BagError naming the file
# ---------------------------------------------------------------------------------------------

def _one_line_naming(exc: BagError, path: Path) -> None:
    text = str(exc)
    assert '\n' not in text
    assert str(path) in text, text


def test_bad_inputs_name_the_file(tmp_path):
    missing = tmp_path / 'missing'
    with pytest.raises(BagError) as e:
        read_bag(missing)
    _one_line_naming(e.value, missing)

    good = write_bag(tmp_path / 'good', make_messages(3))

    no_meta = tmp_path / 'no_meta'
    shutil.copytree(good, no_meta)
    (no_meta / 'metadata.yaml').unlink()
    with pytest.raises(BagError) as e:
        read_bag(no_meta)
    _one_line_naming(e.value, no_meta / 'metadata.yaml')

    foreign = tmp_path / 'foreign'
    shutil.copytree(good, foreign)
    (foreign / 'metadata.yaml').write_text('name: something else\nvalues: [1, 2]\n')
    with pytest.raises(BagError, match='not a rosbag2 metadata') as e:
        read_bag(foreign)
    _one_line_naming(e.value, foreign / 'metadata.yaml')

    truncated = tmp_path / 'truncated'
    shutil.copytree(good, truncated)
    text = (truncated / 'metadata.yaml').read_text()
    for cut in (len(text) // 4, len(text) // 2, len(text) - 40):
        (truncated / 'metadata.yaml').write_text(text[:cut])
        with pytest.raises(BagError) as e:
            read_bag(truncated)
        _one_line_naming(e.value, truncated / 'metadata.yaml')

    not_mcap = tmp_path / 'not_mcap'
    shutil.copytree(good, not_mcap)
    target = not_mcap / 'good_0.mcap'
    target.write_bytes(b'this is not an mcap file at all\n' * 10)
    with pytest.raises(BagError, match='not an MCAP') as e:
        read_bag(not_mcap)
    _one_line_naming(e.value, target)
    (not_mcap / 'metadata.yaml').unlink()
    with pytest.raises(BagError, match='not an MCAP') as e:
        recover_bag(not_mcap)
    _one_line_naming(e.value, target)

    broken = tmp_path / 'broken'
    shutil.copytree(good, broken)
    raw = (broken / 'good_0.mcap').read_bytes()
    (broken / 'good_0.mcap').write_bytes(raw[:8] + b'\xff' * 64)  # magic, then garbage
    with pytest.raises(BagError, match='unreadable MCAP') as e:
        read_bag(broken)
    _one_line_naming(e.value, broken / 'good_0.mcap')

    gone = tmp_path / 'gone'
    shutil.copytree(good, gone)
    (gone / 'good_0.mcap').unlink()
    with pytest.raises(BagError, match='missing') as e:
        read_bag(gone)
    _one_line_naming(e.value, gone / 'good_0.mcap')
