"""An MCAP writer of the project's own: the records of the MCAP format, version 0
(https://mcap.dev/spec), written by the recorder (through :class:`~susp_ros.bag.writer.BagWriter`)
and by :mod:`susp_ros.bag.recover` alike.

What it writes, in file order: the magic; a Header record; per chunk, a Chunk record (its
schemas, channels and messages, compressed with zstd or lz4 or not at all, with the CRC-32 of
the uncompressed records) followed by one Message Index record per channel it holds; Metadata
and Attachment records between chunks; then a Data End record holding the CRC-32 of the data
section (every byte before it), the summary (Schema, Channel, Statistics, Chunk Index,
Attachment Index, Metadata Index records, then one Summary Offset record per group), a Footer
with the CRC-32 of the summary, and the magic again.

The bytes are those of ``mcap.writer.Writer`` (the ``mcap`` package) configured with
``enable_crcs=True, enable_data_crcs=True`` and its other defaults: the same chunk boundaries
(a chunk is finished as soon as its uncompressed records exceed ``chunk_size``), the same record
order, the same summary. test_bag.py compares the two byte for byte.

Each finished chunk (with its message indexes) goes to the OS in one write and is flushed at
once, so a writer killed mid-run leaves every finished chunk on disk for the recovery.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from itertools import chain
from typing import BinaryIO

import zstandard

MAGIC = b'\x89MCAP0\r\n'
# opcodes (MCAP spec, "Records")
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK, MESSAGE_INDEX, CHUNK_INDEX = 1, 2, 3, 4, 5, 6, 7, 8
ATTACHMENT, ATTACHMENT_INDEX, STATISTICS, METADATA, METADATA_INDEX, SUMMARY_OFFSET, DATA_END = (
    9, 10, 11, 12, 13, 14, 15)
COMPRESSIONS = ('zstd', 'lz4', '')  # '' = not compressed

_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_RECORD_HEAD = struct.Struct('<BQ')  # opcode, length of the record's body
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')  # opcode, length, channel id, sequence, log time, publish time
_MESSAGE_FIELDS = 2 + 4 + 8 + 8  # a message record's body before its data
_pack_message_head = _MESSAGE_HEAD.pack
_INDEX_HEAD = struct.Struct('<BQHI')  # opcode, length, channel id, byte length of the entries
_CHUNK_FIELDS = struct.Struct('<QQQI')  # start, end, uncompressed size, uncompressed CRC
_NO_TIME = 1 << 64  # above every log time (u64)


def _file_crc(path: str, size: int) -> int:
    """CRC-32 of the first ``size`` bytes of the file ``path``."""
    crc = 0
    with open(path, 'rb') as fh:
        while size > 0:
            block = fh.read(min(size, 1 << 22))
            if not block:
                raise OSError(f'{path}: ends before the {size} bytes written')
            crc = zlib.crc32(block, crc)
            size -= len(block)
    return crc


def _string(text: str) -> bytes:
    data = text.encode('utf-8')
    return _U32.pack(len(data)) + data


def _map(values: Mapping[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in values.items())
    return _U32.pack(len(body)) + body


def record(opcode: int, body: bytes) -> bytes:
    """One MCAP record: opcode, the body's length, the body."""
    return _RECORD_HEAD.pack(opcode, len(body)) + body


def schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    return record(SCHEMA, _U16.pack(schema_id) + _string(name) + _string(encoding) + _U32.pack(len(data)) + data)


def channel_record(channel_id: int, schema_id: int, topic: str, message_encoding: str,
                   metadata: Mapping[str, str]) -> bytes:
    return record(CHANNEL, _U16.pack(channel_id) + _U16.pack(schema_id) + _string(topic)
                  + _string(message_encoding) + _map(metadata))


def _compressor(compression: str):
    if compression == 'zstd':
        return zstandard.ZstdCompressor(level=3).compress  # what zstandard.compress() does
    if compression == 'lz4':
        import lz4.frame

        return lz4.frame.compress
    if compression == '':
        return None
    raise ValueError(f"compression must be one of 'zstd', 'lz4' or '' (none), got {compression!r}")


class McapWriter:
    """Write one MCAP file to ``stream`` (a binary file object open for writing).

    :meth:`start`, then :meth:`register_schema` / :meth:`register_channel` (ids from 1, in order)
    and :meth:`add_message` (and :meth:`add_metadata`, :meth:`add_attachment`, :meth:`flush`),
    then :meth:`finish`. ``chunk_size``: a chunk is finished once its uncompressed records exceed
    it. The stream is not closed.

    ``data_crc``: ``'inline'`` computes the data section's CRC as it is written; ``'at_finish'`` reads
    the data section back from the file (``stream.name``) in :meth:`finish` instead, so that
    finishing a chunk costs one CRC pass over its records, not two (the recorder's way: it finishes
    chunks on its realtime path). The bytes are the same.
    """

    def __init__(self, stream: BinaryIO, *, chunk_size: int = 1 << 20, compression: str = 'zstd',
                 data_crc: str = 'inline') -> None:
        if data_crc not in ('inline', 'at_finish'):
            raise ValueError(f"data_crc must be 'inline' or 'at_finish', got {data_crc!r}")
        self._stream = stream
        self._inline_crc = data_crc == 'inline'
        self._chunk_size = int(chunk_size)
        self._compression = compression
        self._compress = _compressor(compression)
        self._offset = 0  # bytes written so far
        self._data_crc = 0
        self._schemas: list[bytes] = []  # the records, for the summary
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._attachment_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._counts: dict[int, int] = {}  # messages per channel id, in order of the first message
        self.message_count = 0  # messages in finished chunks
        self._start = self._end = 0  # log times of the finished chunks' messages
        self._chunk_count = self._metadata_count = self._attachment_count = 0
        # the chunk in progress: its records, their byte count, per channel the (log time, offset)
        # of each message, in order of each channel's first message
        self._parts: list[bytes] = []
        self._size = 0
        self._indexes: dict[int, list[tuple[int, int]]] = {}
        self._first = _NO_TIME  # the chunk's earliest and latest log time (none yet)
        self._last = -1

    # -- writing ---------------------------------------------------------------------------------

    def _write(self, *parts: bytes) -> None:
        """Write ``parts`` and push them to the OS."""
        for data in parts:
            if self._inline_crc:
                self._data_crc = zlib.crc32(data, self._data_crc)
            self._stream.write(data)
            self._offset += len(data)
        self._stream.flush()

    def start(self, profile: str = '', library: str = '') -> None:
        """The magic and the Header record."""
        self._write(MAGIC + record(HEADER, _string(profile) + _string(library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A new schema (in the chunk in progress and the summary); returns its id."""
        schema_id = len(self._schemas) + 1
        rec = schema_record(schema_id, name, encoding, bytes(data))
        self._schemas.append(rec)
        self._add_record(rec)
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Mapping[str, str] | None = None) -> int:
        """A new channel (in the chunk in progress and the summary); returns its id."""
        channel_id = len(self._channels) + 1
        rec = channel_record(channel_id, schema_id, topic, message_encoding, dict(metadata or {}))
        self._channels.append(rec)
        self._add_record(rec)
        return channel_id

    def _add_record(self, rec: bytes) -> None:
        self._parts.append(rec)
        self._size += len(rec)
        if self._size > self._chunk_size:
            self._finish_chunk()

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """One Message record into the chunk in progress (finished once it exceeds ``chunk_size``)."""
        index = self._indexes.get(channel_id)
        if index is None:
            index = self._indexes[channel_id] = []
        size = self._size
        index.append((log_time, size))
        if log_time < self._first:
            self._first = log_time
        if log_time > self._last:
            self._last = log_time
        parts = self._parts
        parts.append(_pack_message_head(MESSAGE, _MESSAGE_FIELDS + len(data), channel_id, sequence, log_time,
                                        publish_time))
        parts.append(data)
        self._size = size = size + 9 + _MESSAGE_FIELDS + len(data)
        if size > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        """Write the chunk in progress with its message indexes (nothing without a message)."""
        indexes = self._indexes
        if not indexes:
            return
        data = b''.join(self._parts)
        start, end = self._first, self._last
        packed = data if self._compress is None else self._compress(data)
        body = (_CHUNK_FIELDS.pack(start, end, len(data), zlib.crc32(data)) + _string(self._compression)
                + _U64.pack(len(packed)))
        chunk_offset = self._offset
        chunk_length = 9 + len(body) + len(packed)
        index_start = chunk_offset + chunk_length
        offsets, index_records = [], []
        at = index_start
        n_messages = 0
        for channel_id, entries in indexes.items():
            n = len(entries)
            n_messages += n
            rec = (_INDEX_HEAD.pack(MESSAGE_INDEX, 2 + 4 + 16 * n, channel_id, 16 * n)
                   + struct.pack(f'<{2 * n}Q', *chain.from_iterable(entries)))
            offsets.append(_U16.pack(channel_id) + _U64.pack(at))
            index_records.append(rec)
            at += len(rec)
            self._counts[channel_id] = self._counts.get(channel_id, 0) + n
        index_bytes = b''.join(index_records)
        self._write(_RECORD_HEAD.pack(CHUNK, len(body) + len(packed)) + body, packed, index_bytes)
        self._chunk_indexes.append(record(CHUNK_INDEX, b''.join((
            _U64.pack(start), _U64.pack(end), _U64.pack(chunk_offset), _U64.pack(chunk_length),
            _U32.pack(10 * len(offsets)), *offsets, _U64.pack(len(index_bytes)), _string(self._compression),
            _U64.pack(len(packed)), _U64.pack(len(data))))))
        if self.message_count == 0:
            self._start, self._end = start, end
        else:
            self._start, self._end = min(self._start, start), max(self._end, end)
        self.message_count += n_messages
        self._chunk_count += 1
        self._parts, self._size, self._indexes = [], 0, {}
        self._first, self._last = _NO_TIME, -1

    def add_metadata(self, name: str, metadata: Mapping[str, str]) -> None:
        """A Metadata record (after the chunks finished so far; the chunk in progress stays open)."""
        rec = record(METADATA, _string(name) + _map(metadata))
        self._metadata_indexes.append(record(METADATA_INDEX, _U64.pack(self._offset) + _U64.pack(len(rec))
                                             + _string(name)))
        self._metadata_count += 1
        self._write(rec)

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        """An Attachment record (with the CRC-32 of its fields)."""
        fields = (_U64.pack(log_time) + _U64.pack(create_time) + _string(name) + _string(media_type)
                  + _U64.pack(len(data)) + bytes(data))
        rec = record(ATTACHMENT, fields + _U32.pack(zlib.crc32(fields)))
        self._attachment_indexes.append(record(ATTACHMENT_INDEX, b''.join((
            _U64.pack(self._offset), _U64.pack(len(rec)), _U64.pack(log_time), _U64.pack(create_time),
            _U64.pack(len(data)), _string(name), _string(media_type)))))
        self._attachment_count += 1
        self._write(rec)

    def flush(self) -> None:
        """Finish the chunk in progress (if it holds a message) and push it to the OS."""
        self._finish_chunk()
        self._stream.flush()

    # -- what was written ------------------------------------------------------------------------

    def statistics(self) -> tuple[int, int, int]:
        """(messages, first log time, last log time) written so far, the chunk in progress included
        (times 0 without a message)."""
        count, start, end = self.message_count, self._start, self._end
        if self._indexes:
            first, last = self._first, self._last
            start, end = (first, last) if count == 0 else (min(start, first), max(end, last))
            count += sum(len(entries) for entries in self._indexes.values())
        return count, start, end

    # -- the end -----------------------------------------------------------------------------------

    def finish(self) -> None:
        """Finish the chunk in progress, then Data End, the summary, the Footer and the magic."""
        self._finish_chunk()
        if not self._inline_crc:
            self._data_crc = _file_crc(self._stream.name, self._offset)
        self._write(record(DATA_END, _U32.pack(self._data_crc)))
        summary_start = self._offset
        statistics = record(STATISTICS, b''.join((
            _U64.pack(self.message_count), _U16.pack(len(self._schemas)), _U32.pack(len(self._channels)),
            _U32.pack(self._attachment_count), _U32.pack(self._metadata_count), _U32.pack(self._chunk_count),
            _U64.pack(self._start), _U64.pack(self._end), _U32.pack(10 * len(self._counts)),
            *(_U16.pack(cid) + _U64.pack(n) for cid, n in self._counts.items()))))
        groups = [(SCHEMA, self._schemas), (CHANNEL, self._channels), (STATISTICS, [statistics]),
                  (CHUNK_INDEX, self._chunk_indexes), (ATTACHMENT_INDEX, self._attachment_indexes),
                  (METADATA_INDEX, self._metadata_indexes)]
        parts, offsets, at = [], [], summary_start
        for opcode, records in groups:
            data = b''.join(records)
            parts.append(data)
            offsets.append(record(SUMMARY_OFFSET, bytes([opcode]) + _U64.pack(at) + _U64.pack(len(data))))
            at += len(data)
        summary_offset_start = at
        summary = b''.join(parts + offsets)
        footer_head = _RECORD_HEAD.pack(FOOTER, 8 + 8 + 4) + _U64.pack(summary_start if summary else 0) \
            + _U64.pack(summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._stream.write(summary + footer_head + _U32.pack(crc) + MAGIC)
        self._stream.flush()
        self._offset += len(summary) + len(footer_head) + 4 + len(MAGIC)


__all__ = ['COMPRESSIONS', 'MAGIC', 'McapWriter', 'channel_record', 'record', 'schema_record']
