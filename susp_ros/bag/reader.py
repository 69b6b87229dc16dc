"""Read rosbag2 (MCAP) bags written by :mod:`susp_ros.bag.writer` or ``ros2 bag record``.

No rclpy: messages are decoded with ``mcap_ros2`` from the ``ros2msg`` schemas stored in the
bag, so decoded objects have attribute access (``msg.header.stamp.sec``).

Every failure to read a bag is a :class:`BagError` (a ``ValueError``) with a one-line message
that names the offending file or directory.

Every MCAP file is checked as the bag is opened (:func:`verify_mcap`): the CRC of every chunk,
of the data section and of the summary (those the file stores; 0 means "not computed"); a
damaged file is refused in one line naming it, the chunk and its time range.

A file without footer/summary (a killed recording) is still read, by a file-order scan of its
complete chunks (:func:`iter_complete_records`, which :mod:`susp_ros.bag.recover` also uses to
rewrite such a file into a complete one that every MCAP/rosbag2 reader opens).
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory

from susp_ros.errors import InputError

METADATA_FILE = 'metadata.yaml'
ROOT_KEY = 'rosbag2_bagfile_information'
MCAP_MAGIC = b'\x89MCAP0\r\n'
CHUNK_OPCODE = 0x06
FOOTER_OPCODE = 0x02
DATA_END_OPCODE = 0x0F
_REQUIRED = ('version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
             'topics_with_message_count', 'relative_file_paths')


class BagError(InputError):
    """A bag (directory, metadata.yaml or MCAP file) cannot be read."""


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes
    msg: Any  # decoded message (attribute access)


@dataclass
class Bag:
    """A bag directory with its parsed ``metadata.yaml``; messages are read on demand."""

    path: Path
    metadata: dict[str, Any]
    files: list[Path]
    topics: dict[str, str]  # topic -> type
    counts: dict[str, int]  # topic -> message_count from metadata.yaml
    _by_topic: dict[str, list[BagMessage]] | None = field(default=None, repr=False)

    @property
    def types(self) -> set[str]:
        return set(self.topics.values())

    @property
    def message_count(self) -> int:
        return int(self.metadata['message_count'])

    @property
    def starting_time_ns(self) -> int:
        return int(self.metadata['starting_time']['nanoseconds_since_epoch'])

    @property
    def duration_ns(self) -> int:
        return int(self.metadata['duration']['nanoseconds'])

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Decoded messages in log-time order per file (files in metadata order)."""
        wanted = None if topics is None else set(topics)
        for path in self.files:
            yield from _iter_file(path, wanted)

    __iter__ = messages

    def file_counts(self) -> dict[str, int]:
        """Messages per topic the MCAP files hold, as read (without decoding): a complete file's
        summary statistics, else a scan of its complete chunks. Compare with :attr:`counts`."""
        out: dict[str, int] = defaultdict(int)
        for path in self.files:
            for topic, n in _file_counts(path).items():
                out[topic] += n
        return dict(out)

    def by_topic(self) -> dict[str, list[BagMessage]]:
        """All decoded messages grouped per topic (cached)."""
        if self._by_topic is None:
            out: dict[str, list[BagMessage]] = {t: [] for t in self.topics}
            for m in self.messages():
                out.setdefault(m.topic, []).append(m)
            self._by_topic = out
        return self._by_topic

    def __getitem__(self, topic: str) -> list[BagMessage]:
        return self.by_topic()[topic]


# ---------------------------------------------------------------------------------------------
# metadata.yaml
# ---------------------------------------------------------------------------------------------

def _load_metadata(bag_dir: Path) -> dict[str, Any]:
    meta = bag_dir / METADATA_FILE
    if not meta.is_file():
        raise BagError(f'missing {METADATA_FILE} in bag directory: {meta}')
    try:
        text = meta.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as exc:
        raise BagError(f'cannot read {meta}: {exc}') from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, 'problem_mark', None)
        pos = f' (line {where.line + 1})' if where is not None else ''
        raise BagError(f'truncated or invalid YAML in {meta}{pos}') from None
    if not isinstance(doc, dict) or ROOT_KEY not in doc:
        raise BagError(f'not a rosbag2 metadata file (no {ROOT_KEY!r} key): {meta}')
    info = doc[ROOT_KEY]
    if not isinstance(info, dict):
        raise BagError(f'{ROOT_KEY!r} is not a mapping (truncated?): {meta}')
    required = list(_REQUIRED)
    try:
        version = int(info.get('version', 0))
    except (TypeError, ValueError):
        version = 0
    # fields rosbag2's yaml.hpp decode requires from the given metadata version on
    for since, keys in ((3, ('compression_format', 'compression_mode')), (5, ('files',)),
                        (6, ('custom_data',)), (8, ('ros_distro',))):
        if version >= since:
            required.extend(keys)
    missing = [k for k in required if k not in info]
    if missing:
        raise BagError(f'metadata is missing {", ".join(missing)} (truncated?): {meta}')
    try:
        int(info['version'])
        int(info['message_count'])
        int(info['duration']['nanoseconds'])
        int(info['starting_time']['nanoseconds_since_epoch'])
        topics = info['topics_with_message_count'] or []
        for t in topics:
            str(t['topic_metadata']['name'])
            str(t['topic_metadata']['type'])
            int(t['message_count'])
        files = [str(p) for p in info['relative_file_paths']]
    except (KeyError, TypeError, ValueError):
        raise BagError(f'malformed rosbag2 metadata (bad field types): {meta}') from None
    if str(info['storage_identifier']) != 'mcap':
        raise BagError(f"unsupported storage_identifier {info['storage_identifier']!r} "
                       f"(only 'mcap'): {meta}")
    if not files:
        raise BagError(f'metadata lists no relative_file_paths: {meta}')
    info['topics_with_message_count'] = topics
    return info


def _check_mcap(path: Path) -> None:
    if not path.is_file():
        raise BagError(f'bag file listed in metadata.yaml is missing: {path}')
    try:
        with path.open('rb') as fh:
            head = fh.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                raise BagError(f'not an MCAP file (bad magic): {path}')
            rec = next(StreamReader(fh, skip_magic=True).records)
    except BagError:
        raise
    except (OSError, McapError, StopIteration, ValueError) as exc:
        raise BagError(f'unreadable MCAP file ({type(exc).__name__}): {path}') from None
    if not isinstance(rec, Header):
        raise BagError(f'unreadable MCAP file (no header record): {path}')


def read_bag(bag_dir: str | os.PathLike[str]) -> Bag:
    """Open a bag directory: parse ``metadata.yaml`` and check its MCAP file(s), their CRCs
    included (:func:`verify_mcap`: a damaged file is refused in one line)."""
    d = Path(bag_dir)
    if not d.is_dir():
        raise BagError(f'bag directory not found: {d}')
    info = _load_metadata(d)
    files = [d / p for p in info['relative_file_paths']]
    for f in files:
        _check_mcap(f)
        verify_mcap(f)  # the CRCs of its chunks, its data section and its summary
    topics: dict[str, str] = {}
    counts: dict[str, int] = {}
    for t in info['topics_with_message_count']:
        md = t['topic_metadata']
        topics[md['name']] = md['type']
        counts[md['name']] = int(t['message_count'])
    return Bag(path=d, metadata=info, files=files, topics=topics, counts=counts)


# ---------------------------------------------------------------------------------------------
# MCAP access
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DamagedChunk:
    """A chunk record whose bytes are all in the file but whose records fail their CRC (or do not
    decompress): its messages cannot be trusted."""

    number: int  # 1-based, in file order
    offset: int  # byte offset of the chunk record
    start_ns: int  # log time of its first and last message, as its record says
    end_ns: int
    why: str

    def describe(self, first_ns: int | None) -> str:
        """``chunk N (byte B, log time ... UTC, a-b s into the recording)``."""
        span = f'log time {_utc(self.start_ns)}-{_utc(self.end_ns, time_only=True)} UTC'
        if first_ns is not None:
            span += (f', {max(0, self.start_ns - first_ns) / 1e9:.3f}-{max(0, self.end_ns - first_ns) / 1e9:.3f} s '
                     'into the recording')
        return f'chunk {self.number} (byte {self.offset}, {span})'


def _utc(ns: int, *, time_only: bool = False) -> str:
    import datetime as dt

    t = dt.datetime.fromtimestamp(ns / 1e9, tz=dt.UTC)
    return t.strftime('%H:%M:%S.%f')[:-3] if time_only else t.strftime('%Y-%m-%d %H:%M:%S.%f')[:-3]


@dataclass
class ScanEnd:
    """Where :func:`iter_complete_records` (or :func:`check_mcap`) stopped reading an MCAP file,
    and what it found about the file's CRCs on the way."""

    size: int = 0  # bytes in the file
    good_end: int = 0  # offset just past the last complete, valid record
    complete: bool = False  # footer and end magic reached
    reason: str = ''  # why the scan stopped before the end ('' when complete)
    opcode: int | None = None  # the opcode of the torn or invalid record it stopped at, if one
    chunks: int = 0  # complete chunk records seen (damaged ones included)
    damaged: list[DamagedChunk] = field(default_factory=list)  # chunks that failed their CRC, skipped
    first_ns: int | None = None  # the earliest message log time of the chunks seen
    data_crc: tuple[int, int] | None = None  # (stored, computed) of the Data End record, when it stores one
    summary_crc: tuple[int, int] | None = None  # (stored, computed) of the Footer, when it stores one
    ends_with_magic: bool = False  # the file's last bytes are the MCAP magic (it claims to be complete)

    @property
    def torn_chunk(self) -> bool:
        """The scan stopped at a chunk record it could not use: that chunk's messages are lost."""
        return self.opcode == CHUNK_OPCODE

    @property
    def dropped(self) -> int:
        """Bytes at the tail that are not part of a complete, valid record."""
        return self.size - self.good_end

    def problems(self) -> list[str]:
        """What fails the file's CRCs or its structure (empty: nothing; a torn tail without end
        magic, what a killed recorder leaves, is not a problem here)."""
        out = [f'{d.describe(self.first_ns)}: {d.why}' for d in self.damaged]
        if self.data_crc is not None and self.data_crc[0] != self.data_crc[1] and not self.damaged:  # else implied
            out.append(f'the data section fails its CRC (stored 0x{self.data_crc[0]:08x}, '
                       f'computed 0x{self.data_crc[1]:08x}): a record outside the chunks\' CRCs is damaged')
        if self.summary_crc is not None and self.summary_crc[0] != self.summary_crc[1]:
            out.append(f'the summary fails its CRC (stored 0x{self.summary_crc[0]:08x}, '
                       f'computed 0x{self.summary_crc[1]:08x})')
        if self.ends_with_magic and not self.complete:
            out.append(f'the file ends with the MCAP magic but its records break off: {self.reason}')
        return out


_CHUNK_HEAD = struct.Struct('<QQQII')  # start, end, uncompressed size, CRC, compression's length
_FOOTER_BODY = 8 + 8 + 4


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f'unknown chunk compression {compression!r}')


def _chunk_records(body: bytes) -> tuple[int, int, bytes | None, str]:
    """(start, end, the chunk's uncompressed records or None, why not) of a chunk record's body."""
    try:
        start, end, size, crc, n = _CHUNK_HEAD.unpack_from(body, 0)
        at = _CHUNK_HEAD.size
        compression = body[at:at + n].decode('utf-8')
        (length,) = struct.unpack_from('<Q', body, at + n)
        data = body[at + n + 8:at + n + 8 + length]
        if len(data) != length or at + n + 8 + length != len(body):
            return start, end, None, 'its fields do not add up to its length'
        records = _decompress(compression, data, size)
    except Exception as exc:  # noqa: BLE001 - a damaged chunk fails in many ways
        start, end = struct.unpack_from('<QQ', body, 0) if len(body) >= 16 else (0, 0)
        return start, end, None, f'does not decompress: {type(exc).__name__}'
    if len(records) != size:
        return start, end, None, f'{len(records)} bytes decompressed, {size} declared'
    if crc != 0:
        got = zlib.crc32(records)
        if got != crc:
            return start, end, None, f'CRC stored 0x{crc:08x}, computed 0x{got:08x}'
    return start, end, records, ''


def _raw_records(fh: io.BufferedReader, end: ScanEnd) -> Iterator[tuple[int, int, bytes, bytes]]:
    """``(offset, opcode, head, body)`` of every complete record after the magic, in file order,
    with the data section and summary CRCs accounted in ``end``; stops at the first torn or
    invalid record header, the Footer, or the end of the file (``end`` says which)."""
    end.size = os.fstat(fh.fileno()).st_size
    if end.size >= 2 * len(MCAP_MAGIC):
        fh.seek(end.size - len(MCAP_MAGIC))
        end.ends_with_magic = fh.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    fh.seek(len(MCAP_MAGIC))
    pos = end.good_end = len(MCAP_MAGIC)
    data_crc = zlib.crc32(MCAP_MAGIC)
    summary_crc: int | None = None  # from the Data End record on
    while True:
        head = fh.read(9)
        if not head:
            end.reason = f'file ends at byte {pos} without a footer'
            return
        if len(head) < 9:
            end.reason = f'torn record header at byte {pos}'
            return
        opcode, length = struct.unpack('<BQ', head)
        if opcode == 0:  # reserved opcode: zero-filled or garbage tail
            end.reason = f'invalid record (opcode 0x00) at byte {pos}'
            return
        if length > end.size - pos - 9:
            end.opcode = opcode
            end.reason = (f'torn record (opcode 0x{opcode:02x}, {length} bytes declared, '
                          f'{end.size - pos - 9} present) at byte {pos}')
            return
        body = fh.read(length)
        if opcode == FOOTER_OPCODE:
            if length != _FOOTER_BODY:
                end.opcode = opcode
                end.reason = f'invalid footer ({length} bytes) at byte {pos}'
                return
            stored = struct.unpack_from('<I', body, 16)[0]
            if stored and summary_crc is not None:
                end.summary_crc = (stored, zlib.crc32(head + body[:16], summary_crc))
        elif summary_crc is not None:
            summary_crc = zlib.crc32(body, zlib.crc32(head, summary_crc))
        elif opcode == DATA_END_OPCODE:
            stored = struct.unpack_from('<I', body, 0)[0] if length >= 4 else 0
            if stored:
                end.data_crc = (stored, data_crc)
            summary_crc = 0
        else:
            data_crc = zlib.crc32(body, zlib.crc32(head, data_crc))
        yield pos, opcode, head, body
        pos += 9 + length
        end.good_end = pos
        if opcode == FOOTER_OPCODE:
            if fh.read(len(MCAP_MAGIC) + 1) == MCAP_MAGIC:
                end.good_end = end.size
                end.complete = True
            else:
                end.reason = f'no end magic right after the footer at byte {pos}'
            return


def _open_mcap(path: Path) -> io.BufferedReader:
    try:
        fh = path.open('rb')
    except OSError as exc:
        raise BagError(f'cannot open {path}: {exc.strerror or exc}') from None
    if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        fh.close()
        raise BagError(f'not an MCAP file (bad magic): {path}')
    return fh


def check_mcap(path: str | os.PathLike[str]) -> ScanEnd:
    """One pass over an MCAP file checking its CRCs without parsing its messages: every chunk's
    (those that store one: 0 means "not computed"), the data section's and the summary's
    (:meth:`ScanEnd.problems` lists what fails). Raises :class:`BagError` if the file cannot be
    opened or has no MCAP magic."""
    end = ScanEnd()
    with _open_mcap(Path(path)) as fh:
        for pos, opcode, _head, body in _raw_records(fh, end):
            if opcode == CHUNK_OPCODE:
                _note_chunk(end, pos, body)
    return end


def _note_chunk(end: ScanEnd, pos: int, body: bytes) -> bytes | None:
    """Count the chunk at ``pos`` in ``end``; its records, or None (noted as damaged)."""
    end.chunks += 1
    start, stop, records, why = _chunk_records(body)
    if records is None:
        end.damaged.append(DamagedChunk(end.chunks, pos, start, stop, why))
    elif end.first_ns is None or start < end.first_ns:
        end.first_ns = start
    return records


def verify_mcap(path: str | os.PathLike[str]) -> None:
    """Refuse a damaged MCAP file: :class:`BagError`, one line naming the file, the first damaged
    chunk and its time range (and how many more), or the data section or summary whose CRC fails."""
    end = check_mcap(path)
    problems = end.problems()
    if problems:
        more = f' (and {len(problems) - 1} more problem{"s" if len(problems) > 2 else ""})' if len(problems) > 1 else ''
        raise BagError(f'{path}: damaged: {problems[0]}{more}; python -m susp_ros.report --recover '
                       f'{Path(path).parent} keeps the chunks whose CRCs hold')


def iter_complete_records(path: str | os.PathLike[str], end: ScanEnd | None = None, *,
                          skip_damaged: bool = False) -> Iterator[tuple[McapRecord, list[McapRecord]]]:
    """``(record, records inside it)`` for every complete record of an MCAP file, in file order.

    Streaming and tolerant of a truncated / torn tail (SIGKILLed writer): a record is used
    only if all the bytes its length field declares are in the file and it parses; a chunk
    only if it also decompresses and its CRC matches.  The first record that fails ends the
    scan (nothing after it is trusted), except, with ``skip_damaged``, a complete chunk that
    fails its CRC: it is left out (noted in ``end.damaged``) and the scan goes on with the next
    record.  ``end`` (if given) tells where and why the scan stopped, and the CRCs it checked.
    The inner list is the chunk's schemas/channels/messages for a :class:`Chunk`, else
    ``[record]``.  Raises :class:`BagError` if the file cannot be opened or has no MCAP magic.
    """
    end = end if end is not None else ScanEnd()
    with _open_mcap(Path(path)) as fh:
        for pos, opcode, head, body in _raw_records(fh, end):
            try:
                rec = next(StreamReader(io.BytesIO(head + body), skip_magic=True,
                                        emit_chunks=True).records, None)
            except Exception as exc:  # noqa: BLE001 - a torn tail can fail in many ways
                end.opcode = opcode
                end.reason = f'invalid record (opcode 0x{opcode:02x}, {type(exc).__name__}) at byte {pos}'
                end.good_end = pos
                end.complete = False
                return
            if isinstance(rec, Chunk):
                records = _note_chunk(end, pos, body)
                if records is None:
                    if skip_damaged:
                        continue
                    end.opcode = opcode  # not skipped: the scan ends at it, as at a torn chunk
                    end.reason = f'chunk at byte {pos} fails its CRC or does not decompress'
                    end.good_end = pos
                    end.complete = False
                    return
                try:
                    inner = breakup_chunk(replace(rec, compression='', data=records))  # decompressed once
                except Exception as exc:  # noqa: BLE001 - records that do not parse (a chunk without CRC)
                    end.opcode = opcode
                    end.reason = f'chunk at byte {pos} holds records that do not parse ({type(exc).__name__})'
                    end.good_end = pos
                    end.complete = False
                    return
            elif rec is None:  # unknown opcode: skipped, as the MCAP spec asks
                continue
            else:
                inner = [rec]
            yield rec, inner


@dataclass
class _Scan:
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=lambda: defaultdict(int))
    start: int | None = None
    end: int | None = None
    chunks: int = 0
    rosbag2_metadata: str | None = None
    tail: ScanEnd = field(default_factory=ScanEnd)

    @property
    def complete(self) -> bool:  # footer reached
        return self.tail.complete


def _scan_records(path: Path, on_message: Callable[[Message, _Scan], None] | None = None
                  ) -> _Scan:
    """Read every complete record (see :func:`iter_complete_records`) into a :class:`_Scan`."""
    scan = _Scan()
    for rec, inner in iter_complete_records(path, scan.tail):
        if isinstance(rec, Chunk):
            scan.chunks += 1
        for r in inner:
            if isinstance(r, Header):
                scan.header = r
            elif isinstance(r, Schema):
                scan.schemas.setdefault(r.id, r)
            elif isinstance(r, Channel):
                scan.channels.setdefault(r.id, r)
            elif isinstance(r, Message):
                scan.counts[r.channel_id] += 1
                scan.start = r.log_time if scan.start is None else min(scan.start, r.log_time)
                scan.end = r.log_time if scan.end is None else max(scan.end, r.log_time)
                if on_message is not None:
                    on_message(r, scan)
            elif isinstance(r, Metadata) and r.name == 'rosbag2':
                scan.rosbag2_metadata = r.metadata.get('serialized_metadata')
    if scan.header is None:
        raise BagError(f'unreadable MCAP file (no header record): {path}')
    return scan


def _file_counts(path: Path) -> dict[str, int]:
    try:
        with path.open('rb') as fh:
            fh.seek(-len(MCAP_MAGIC), io.SEEK_END)
            if fh.read() == MCAP_MAGIC:
                fh.seek(0, io.SEEK_SET)
                summary = SeekingReader(fh).get_summary()
                if summary is not None and summary.statistics is not None:
                    counts = summary.statistics.channel_message_counts
                    return {ch.topic: counts.get(cid, 0) for cid, ch in summary.channels.items()}
    except OSError as exc:
        raise BagError(f'cannot open {path}: {exc.strerror or exc}') from None
    except Exception:  # noqa: BLE001 - no valid footer/summary: count by a scan
        pass
    scan = _scan_records(path)
    return {ch.topic: scan.counts.get(cid, 0) for cid, ch in scan.channels.items()}


class _Decoders:
    def __init__(self) -> None:
        self._factory = DecoderFactory()
        self._cache: dict[int, Callable[[bytes], Any]] = {}

    def decode(self, path: Path, schema: Schema | None, channel: Channel, data: bytes) -> Any:
        fn = self._cache.get(channel.id)
        if fn is None:
            fn = self._factory.decoder_for(channel.message_encoding, schema)
            if fn is None:
                raise BagError(f'no decoder for {channel.topic} '
                               f'(encoding {channel.message_encoding!r}): {path}')
            self._cache[channel.id] = fn
        try:
            return fn(data)
        except Exception as exc:  # noqa: BLE001
            raise BagError(f'cannot decode a message on {channel.topic} '
                           f'({type(exc).__name__}: {exc}): {path}') from None


def _message(path: Path, dec: _Decoders, schema: Schema | None, channel: Channel,
             m: Message) -> BagMessage:
    return BagMessage(topic=channel.topic, type=schema.name if schema else '',
                      log_time_ns=m.log_time, publish_time_ns=m.publish_time,
                      sequence=m.sequence, data=bytes(m.data),
                      msg=dec.decode(path, schema, channel, m.data))


def _iter_file(path: Path, topics: set[str] | None) -> Iterator[BagMessage]:
    dec = _Decoders()
    try:
        fh = path.open('rb')
    except OSError as exc:
        raise BagError(f'cannot open {path}: {exc.strerror or exc}') from None
    with fh:
        summary = None
        try:
            fh.seek(-len(MCAP_MAGIC), io.SEEK_END)
            if fh.read() == MCAP_MAGIC:  # complete file: trust footer + summary
                fh.seek(0, io.SEEK_SET)
                reader = SeekingReader(fh)
                summary = reader.get_summary()
        except Exception:  # noqa: BLE001 - no valid footer/summary: fall back to a scan
            summary = None
        if summary is not None:
            fh.seek(0, io.SEEK_SET)
            try:
                for schema, channel, m in reader.iter_messages(topics=topics,
                                                               log_time_order=True):
                    yield _message(path, dec, schema, channel, m)
            except BagError:
                raise
            except Exception as exc:  # noqa: BLE001
                raise BagError(f'unreadable MCAP file ({type(exc).__name__}): {path}') from None
            return
    # No footer/summary (a killed recording not yet repaired by susp_ros.bag.recover):
    # file-order scan of the complete chunks.
    found: list[BagMessage] = []

    def keep(m: Message, scan: _Scan) -> None:
        ch = scan.channels.get(m.channel_id)
        if ch is None or (topics is not None and ch.topic not in topics):
            return
        found.append(_message(path, dec, scan.schemas.get(ch.schema_id), ch, m))

    _scan_records(path, keep)
    found.sort(key=lambda b: b.log_time_ns)
    yield from found


__all__ = ['Bag', 'BagError', 'BagMessage', 'DamagedChunk', 'ScanEnd', 'check_mcap', 'iter_complete_records',
           'read_bag', 'verify_mcap']
