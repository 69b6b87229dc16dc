"""``--recover`` of a SIGKILLed recording: a complete MCAP file that every reader opens.

The recorder is a child Python process writing real CDR JointState messages with the
project's BagWriter; it is SIGKILLed mid-run. The recovered bag is read back with rosbags'
AnyReader and mcap's SeekingReader (both need the summary and footer) and compared record
for record with the complete chunks of the damaged original, which must stay byte-identical
beside it as ``<file>.orig``. No ROS processes are needed.
"""

from __future__ import annotations

import hashlib
import io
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
from helpers import assert_one_line_error, run_cli
from mcap.reader import SeekingReader, make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from susp_ros.bag import recover as rec
from susp_ros.bag.reader import BagError, ScanEnd, iter_complete_records, read_bag
from susp_ros.bag.recover import recover_bag
from susp_ros.bag.writer import BagWriter

REPO = Path(__file__).resolve().parents[1]
CHUNK = 16 * 1024
KILL_AFTER = 3000  # messages the child must have reported before it is killed
T0 = 10**18
PERIOD = 1_000_000  # 1 ms between stamps
# MCAP message record: opcode 1 + length 8 + channel_id 2 + sequence 4 + log 8 + publish 8 + data
MESSAGE_RECORD_OVERHEAD = 31

CHILD = textwrap.dedent('''
    import sys
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from susp_ros.bag.writer import BagWriter

    def message(i):
        js = JointState(name=['body', 'wheel'], position=[float(i), -0.5 * i],
                        velocity=[1.0, 2.0], effort=[0.25, 0.5])
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(i * 1_000_000, 10**9)
        js.header.frame_id = 'base'
        return serialize_message(js)

    size = len(message(0))
    w = BagWriter(sys.argv[1], chunk_size=int(sys.argv[2]))
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    print('size', size, flush=True)
    for i in range(int(sys.argv[3])):
        data = message(i)
        assert len(data) == size, (i, len(data), size)
        t = 10**18 + i * 1_000_000
        w.write('/joint_states', data, t + 17, t)
        print(i + 1, flush=True)
    print('done', flush=True)  # never reached before the kill: the test fails if it is
    sys.stdin.read()
''')


def report_cli(capsys, *args: str) -> tuple[int, str]:
    """``python -m susp_ros.report ARGS`` in this process: (exit status, stderr)."""
    from susp_ros.apps.report import main

    capsys.readouterr()
    try:
        code = main(list(args))
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


def assert_one_line(err: str, *needles: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'Traceback' not in err, err
    for needle in needles:
        assert needle in lines[0], lines[0]


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def kill_writer_mid_run(bag_dir: Path, *, chunk: int = CHUNK, kill_after: int = KILL_AFTER,
                        limit: int = 10**6) -> tuple[int, int]:
    """Run the writer child, SIGKILL it once it reported ``kill_after`` messages.

    Returns (message size in bytes, messages the child reported before it died).
    """
    proc = subprocess.Popen([sys.executable, '-c', CHILD, str(bag_dir), str(chunk), str(limit)],
                            cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    watchdog = threading.Timer(120, proc.kill)  # a hung child ends the readline loop below
    watchdog.start()
    reported = 0
    size = 0
    try:
        first = proc.stdout.readline().split()
        assert first[:1] == ['size'], (first, proc.stderr.read() if proc.poll() is not None else '')
        size = int(first[1])
        for line in proc.stdout:
            if line.strip() == 'done':
                break
            reported = int(line)
            if reported >= kill_after:
                proc.send_signal(signal.SIGKILL)
                break
        proc.wait(timeout=30)
        # lines the child printed before it died but not read yet: the last one is the true
        # count handed to the writer before the kill (the child runs ahead of this reader)
        for line in proc.stdout.read().splitlines():
            if line.strip().isdigit():
                reported = int(line)
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
        proc.stdout.close()
        proc.stdin.close()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL, f'writer child was not killed mid-run (rc {proc.returncode})'
    assert reported >= kill_after
    return size, reported


def complete_records(path: Path):
    """Schemas, channels and messages of the complete chunks of a (damaged) file, in order."""
    schemas, channels, messages, chunks = [], [], [], 0
    for r, inner in iter_complete_records(path):
        chunks += isinstance(r, Chunk)
        for x in inner:
            if isinstance(x, Schema):
                schemas.append(x)
            elif isinstance(x, Channel):
                channels.append(x)
            elif isinstance(x, Message):
                messages.append(x)
    return schemas, channels, messages, chunks


def count_with_mcap_stream_reader(path: Path) -> int:
    """Messages mcap's StreamReader (CRC-checking chunks) yields before the torn tail stops it."""
    n = 0
    with path.open('rb') as fh:
        try:
            for r in StreamReader(fh, validate_crcs=True).records:
                n += isinstance(r, Message)
        except Exception:  # noqa: BLE001 - the missing footer / torn tail
            pass
    return n


@pytest.fixture(scope='module')
def killed(tmp_path_factory):
    """A bag whose writer was SIGKILLed mid-run: (bag dir, message size, reported, sha256)."""
    bag = tmp_path_factory.mktemp('kill') / 'killed'
    size, reported = kill_writer_mid_run(bag)
    mcap = bag / 'killed_0.mcap'
    assert sorted(p.name for p in bag.iterdir()) == ['killed_0.mcap']  # no metadata.yaml
    return bag, size, reported, sha(mcap)


def recovered_copy(killed, tmp_path: Path) -> Path:
    bag, *_ = killed
    copy = tmp_path / bag.name
    shutil.copytree(bag, copy)
    return copy


def test_killed_file_is_refused_by_seeking_readers(killed, tmp_path):
    from rosbags.highlevel import AnyReader, AnyReaderError

    # what the old --recover left: a valid metadata.yaml beside the torn MCAP file
    bag = recovered_copy(killed, tmp_path)
    rec.write_metadata_yaml(bag / 'metadata.yaml', rec._build_info([rec._FileStats('killed_0.mcap')], None))
    with (bag / 'killed_0.mcap').open('rb') as fh, pytest.raises(Exception):  # noqa: B017
        SeekingReader(fh).get_summary()
    with pytest.raises(AnyReaderError, match='File end magic is invalid'):
        with AnyReader([bag]) as reader:
            list(reader.messages())


def test_recover_after_sigkill_opens_everywhere(killed, tmp_path):
    from rosbags.highlevel import AnyReader

    bag = recovered_copy(killed, tmp_path)
    _, size, reported, original_sha = killed
    mcap = bag / 'killed_0.mcap'
    want_schemas, want_channels, want_msgs, want_chunks = complete_records(mcap)
    assert want_chunks >= 2

    proc = run_cli('susp_ros.report', '--recover', str(bag))
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    n = len(want_msgs)
    assert f'killed_0.mcap: {n} messages recovered from {want_chunks} complete chunks' in lines[0]
    assert 'bytes dropped from the tail' in lines[0] and 'killed_0.mcap.orig' in lines[0]

    # layout: repaired file under its own name, the damaged original byte-identical beside it
    assert sorted(p.name for p in bag.iterdir()) == ['killed_0.mcap', 'killed_0.mcap.orig',
                                                     'metadata.yaml']
    assert sha(bag / 'killed_0.mcap.orig') == original_sha

    # nothing lost but the unfinished chunk: an unfinished chunk holds at most
    # CHUNK // record + 1 messages (the writer closes a chunk once it exceeds CHUNK bytes)
    per_chunk = CHUNK // (size + MESSAGE_RECORD_OVERHEAD) + 1
    assert 20 < per_chunk < KILL_AFTER // 10
    # (at most one more message than reported can have reached the writer before the kill)
    assert reported - (per_chunk + 1) <= n <= reported + 1
    # and exactly what mcap's own streaming reader finds in the original's complete chunks
    assert n == count_with_mcap_stream_reader(bag / 'killed_0.mcap.orig')

    # mcap's seeking reader: summary, statistics, chunk and message indexes
    with mcap.open('rb') as fh:
        reader = make_reader(fh)
        assert isinstance(reader, SeekingReader)
        header = reader.get_header()
        summary = reader.get_summary()
        got = [m for _s, _c, m in reader.iter_messages()]
        metas = list(reader.iter_metadata())
    assert header.profile == 'ros2'
    assert summary.statistics.message_count == n
    assert summary.statistics.chunk_count == want_chunks == len(summary.chunk_indexes)
    assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
    assert [(s.id, s.name, s.encoding, s.data) for s in summary.schemas.values()] == \
        [(s.id, s.name, s.encoding, s.data) for s in want_schemas]
    assert [s.encoding for s in summary.schemas.values()] == ['ros2msg']
    assert [(c.id, c.topic, c.message_encoding, c.schema_id, c.metadata) for c in summary.channels.values()] == \
        [(c.id, c.topic, c.message_encoding, c.schema_id, c.metadata) for c in want_channels]
    (ch,) = summary.channels.values()
    assert ch.message_encoding == 'cdr'
    assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
    assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
    key = [(m.channel_id, m.log_time, m.publish_time, m.sequence, bytes(m.data)) for m in want_msgs]
    assert [(m.channel_id, m.log_time, m.publish_time, m.sequence, bytes(m.data)) for m in got] == key
    assert [m.sequence for m in got] == list(range(1, n + 1))

    # metadata.yaml (version 9) counts = what is in the file; the rosbag2 record agrees
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['message_count'] == n
    assert info['relative_file_paths'] == ['killed_0.mcap']
    assert info['files'][0]['message_count'] == n
    assert info['starting_time']['nanoseconds_since_epoch'] == T0 + 17
    assert info['duration']['nanoseconds'] == (n - 1) * PERIOD
    (topic,) = info['topics_with_message_count']
    assert topic['message_count'] == n
    assert topic['topic_metadata']['type'] == 'sensor_msgs/msg/JointState'
    assert topic['topic_metadata']['type_description_hash'] == ch.metadata['topic_type_hash']
    (meta,) = metas
    assert meta.name == 'rosbag2'
    assert yaml.safe_load(meta.metadata['serialized_metadata']) == info

    # rosbags: opens it (footer, summary, type hashes) and deserializes every message;
    # stamps contiguous from the first message
    stamps = []
    with AnyReader([bag]) as reader:
        assert [c.msgcount for c in reader.connections] == [n]
        for conn, ts, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            assert ts == T0 + stamps[-1] + 17
            assert msg.position[0] == stamps[-1] / PERIOD
    assert len(stamps) == n
    assert stamps == [i * PERIOD for i in range(n)]

    # the project's reader agrees
    assert read_bag(bag).message_count == n
    assert len(read_bag(bag)['/joint_states']) == n


def test_second_recover_changes_nothing(killed, tmp_path, capsys):
    bag = recovered_copy(killed, tmp_path)
    first = recover_bag(bag)
    assert [f.original.name for f in first.repaired] == ['killed_0.mcap.orig']
    before = {p.name: sha(p) for p in bag.iterdir()}
    again = recover_bag(bag)
    assert not again.metadata_written and not again.repaired
    assert 'nothing to recover' in again.summary()
    assert {p.name: sha(p) for p in bag.iterdir()} == before
    code, err = report_cli(capsys, '--recover', str(bag))
    assert code == 0 and 'nothing to recover' in err, err
    assert_one_line(err)
    assert {p.name: sha(p) for p in bag.iterdir()} == before
    # --force rebuilds metadata.yaml from the (now complete) file: same content
    code, err = report_cli(capsys, '--recover', '--force', str(bag))
    assert code == 0, err
    assert_one_line(err, 'killed_0.mcap: complete', 'wrote metadata.yaml')
    assert {p.name: sha(p) for p in bag.iterdir()} == before
    assert sha(bag / 'killed_0.mcap.orig') == killed[3]


def test_failure_halfway_leaves_the_original_untouched(killed, tmp_path, monkeypatch):
    bag = recovered_copy(killed, tmp_path)

    def broken(path, expected):
        raise RuntimeError('simulated failure after writing the repaired file')

    monkeypatch.setattr(rec, '_verify', broken)
    with pytest.raises(RuntimeError, match='simulated'):
        recover_bag(bag)
    assert sorted(p.name for p in bag.iterdir()) == ['killed_0.mcap']  # no temp file left
    assert sha(bag / 'killed_0.mcap') == killed[3]

    # interrupted after keeping the original (hard link) but before the swap: a rerun goes on
    monkeypatch.undo()
    real_replace = rec.os.replace
    calls = []

    def replace_fails_once(src, dst):
        calls.append(dst)
        if len(calls) == 1:
            raise OSError('simulated crash before the rename')
        return real_replace(src, dst)

    monkeypatch.setattr(rec.os, 'replace', replace_fails_once)
    with pytest.raises(BagError, match='simulated crash') as exc:
        recover_bag(bag)
    assert str(bag / 'killed_0.mcap') in str(exc.value)
    assert sha(bag / 'killed_0.mcap') == killed[3]
    assert sha(bag / 'killed_0.mcap.orig') == killed[3]
    assert not (bag / 'metadata.yaml').exists()
    result = recover_bag(bag)
    assert result.repaired and sha(bag / 'killed_0.mcap.orig') == killed[3]
    assert read_bag(bag).message_count == result.message_count > 0


def test_a_different_orig_file_is_never_overwritten(killed, tmp_path, capsys):
    bag = recovered_copy(killed, tmp_path)
    (bag / 'killed_0.mcap.orig').write_bytes(b'something else')
    code, err = report_cli(capsys, '--recover', str(bag))
    assert code == 2
    assert_one_line(err, 'killed_0.mcap.orig', 'already exists')
    assert (bag / 'killed_0.mcap.orig').read_bytes() == b'something else'
    assert sha(bag / 'killed_0.mcap') == killed[3]


def test_old_style_recovered_bag_is_repaired_and_keeps_custom_data(killed, tmp_path):
    # A bag "recovered" by the old --recover: a valid metadata.yaml, the MCAP file still torn.
    bag = recovered_copy(killed, tmp_path)
    _, _, msgs, _ = complete_records(bag / 'killed_0.mcap')
    custom = {'scenario': 'same_time', 'controller': 'passive'}
    info = rec._build_info([rec._FileStats('killed_0.mcap')], custom)
    rec.write_metadata_yaml(bag / 'metadata.yaml', info)
    result = recover_bag(bag)
    assert result.message_count == len(msgs)
    bag_info = read_bag(bag).metadata
    # the label is kept and what the bag holds is written anew: no state topic in this bag (0 periods),
    # and the killed writer's file ends between records (no chunk torn)
    assert bag_info['custom_data'] == {'scenario': 'same_time', 'controller': 'passive', 'periods': '0',
                                       'status': 'recovered'}
    assert bag_info['message_count'] == len(msgs)


def test_zero_complete_chunks_is_a_one_line_error(tmp_path, capsys):
    # The recorder died before its first chunk reached the disk: only the header is there.
    # Choice: a clear one-line error (exit 2), the file left as it is (no empty bag is made).
    live = tmp_path / 'live'
    w = BagWriter(live, chunk_size=1 << 20)
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    for i in range(20):
        w.write('/joint_states', b'\x00\x01\x00\x00' + bytes(60), T0 + i)
    bag = tmp_path / 'early'
    bag.mkdir()
    shutil.copy(live / 'live_0.mcap', bag / 'early_0.mcap')  # what a SIGKILL would leave now
    w.close()
    before = sha(bag / 'early_0.mcap')
    end = ScanEnd()
    assert [type(r).__name__ for r, _ in iter_complete_records(bag / 'early_0.mcap', end)] == ['Header']
    assert not end.complete

    with pytest.raises(BagError, match='no complete chunk') as exc:
        recover_bag(bag)
    assert str(bag / 'early_0.mcap') in str(exc.value) and '\n' not in str(exc.value)
    code, err = report_cli(capsys, '--recover', str(bag))
    assert code == 2
    assert_one_line(err, 'no complete chunk', str(bag / 'early_0.mcap'))
    assert sorted(p.name for p in bag.iterdir()) == ['early_0.mcap']
    assert sha(bag / 'early_0.mcap') == before


def test_bad_targets_are_one_line_errors(tmp_path, capsys):
    missing = tmp_path / 'missing'
    code, err = report_cli(capsys, '--recover', str(missing))
    assert code == 2
    assert_one_line(err, 'bag directory not found', str(missing))

    foreign = tmp_path / 'foreign'
    foreign.mkdir()
    (foreign / 'foreign_0.mcap').write_bytes(b'not an mcap file\n' * 4)
    proc = run_cli('susp_ros.report', '--recover', str(foreign))  # as a user runs it
    assert_one_line_error(proc, 'not an MCAP', str(foreign / 'foreign_0.mcap'))
    assert proc.returncode == 2
    assert sorted(p.name for p in foreign.iterdir()) == ['foreign_0.mcap']

    empty = tmp_path / 'empty'
    empty.mkdir()
    code, err = report_cli(capsys, '--recover', str(empty))
    assert code == 2
    assert_one_line(err, 'no .mcap file', str(empty))


def test_records_outside_chunks_and_other_compression_are_kept(tmp_path):
    # Not what BagWriter writes, but a valid MCAP prefix: unchunked messages, an lz4 chunk
    # writer elsewhere, an attachment and a foreign metadata record are all carried over.
    from mcap.writer import CompressionType, Writer
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Header

    from susp_ros.bag.writer import message_definition, qos_profiles_yaml, type_description_hash

    for chunked in (False, True):
        bag = tmp_path / f'foreign{int(chunked)}'
        bag.mkdir()
        path = bag / f'{bag.name}_0.mcap'
        with path.open('wb') as fh:
            w = Writer(fh, use_chunking=chunked, chunk_size=512, compression=CompressionType.LZ4)
            w.start(profile='ros2', library='someone else')
            sid = w.register_schema('std_msgs/msg/Header', 'ros2msg',
                                    message_definition('std_msgs/msg/Header').encode())
            cid = w.register_channel('/h', 'cdr', sid, {
                'offered_qos_profiles': qos_profiles_yaml(),
                'topic_type_hash': type_description_hash('std_msgs/msg/Header')})
            w.add_attachment(1, 2, 'notes.txt', 'text/plain', b'kept')
            w.add_metadata('site', {'road': 'A1'})
            for i in range(50):
                h = Header(frame_id=f'f{i}')
                h.stamp.sec = i
                w.add_message(cid, T0 + i, serialize_message(h), T0 + i - 1, sequence=100 + i)
            w.finish()
        data = path.read_bytes()
        records = []
        pos = 8
        while pos < len(data) - 8:
            opcode, length = struct.unpack_from('<BQ', data, pos)
            records.append((opcode, pos, pos + 9 + length))
            pos += 9 + length
        # cut in the middle of the last message (unchunked) / last chunk (chunked) record
        op = 0x06 if chunked else 0x05
        _, start, stop = [r for r in records if r[0] == op][-1]
        cut = (start + stop) // 2
        path.write_bytes(data[:cut])
        result = recover_bag(bag)
        (fr,) = result.repaired
        assert fr.dropped_bytes == cut - start
        with path.open('rb') as fh:
            reader = make_reader(fh)
            assert reader.get_header().library == 'someone else'
            summary = reader.get_summary()
            msgs = [m for _s, _c, m in reader.iter_messages()]
            attachments = list(reader.iter_attachments())
            metas = {m.name: m.metadata for m in reader.iter_metadata()}
        assert 0 < len(msgs) == fr.messages < 50
        assert [(m.log_time, m.publish_time, m.sequence) for m in msgs] == \
            [(T0 + i, T0 + i - 1, 100 + i) for i in range(len(msgs))]
        assert {c.compression for c in summary.chunk_indexes} == {'lz4' if chunked else 'zstd'}
        assert [(a.name, a.data) for a in attachments] == [('notes.txt', b'kept')]
        assert metas['site'] == {'road': 'A1'} and 'rosbag2' in metas
        assert read_bag(bag).message_count == len(msgs)


def test_a_killed_file_with_a_damaged_chunk_keeps_every_other_chunk(killed, tmp_path, capsys):
    """A torn tail and, before it, one chunk whose bytes were flipped: the recovery drops that chunk,
    keeps the ones after it, and says so (status, lost_chunks, the summary line)."""
    bag = recovered_copy(killed, tmp_path)
    path = bag / 'killed_0.mcap'
    data = bytearray(path.read_bytes())
    chunks = [(pos, length) for pos, length, _ in _records(bytes(data)) if data[pos] == 0x06]
    assert len(chunks) >= 4
    pos, length = chunks[1]
    data[pos + length // 2] ^= 0x04  # inside the second chunk's compressed records
    path.write_bytes(bytes(data))
    per_chunk = []
    for at, ln in chunks:
        try:
            rec = next(StreamReader(io.BytesIO(bytes(data[at:at + ln])), skip_magic=True, emit_chunks=True).records)
            per_chunk.append(sum(isinstance(r, Message) for r in breakup_chunk(rec, validate_crc=True)))
        except Exception:  # noqa: BLE001 - the flipped chunk, as mcap's own reader sees it
            per_chunk.append(None)
    assert per_chunk[1] is None and None not in per_chunk[:1] + per_chunk[2:]
    result = recover_bag(bag)
    (fr,) = result.repaired
    assert fr.messages == sum(per_chunk[:1] + per_chunk[2:])
    tail = max(at + ln for at, ln, _ in _records(bytes(data)))
    torn = tail < len(data) and data[tail] == 0x06  # the kill cut a chunk (else it fell between two)
    assert fr.chunks_lost == 1 + torn
    assert f'dropped chunk 2 (byte {pos}' in result.summary()
    label = read_bag(bag).metadata['custom_data']
    assert label['status'] == f'recovered, {1 + torn} chunk{"s" if torn else ""} lost'
    assert label['lost_chunks'].startswith(f'chunk 2 (byte {pos}')
    assert ('; torn chunk at byte' in label['lost_chunks']) == torn


def _records(data: bytes):
    """(offset, length, opcode) of the top-level records of an MCAP file's bytes, up to a torn tail."""
    pos = 8
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if pos + 9 + length > len(data):
            return
        yield pos, 9 + length, opcode
        pos += 9 + length
