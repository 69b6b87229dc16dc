"""Repair a rosbag2 (MCAP) bag whose recorder died before closing it (SIGKILL, power loss), or
whose bytes were damaged (a chunk, an index or the summary failing its CRC).

Such a file has every finished chunk on disk (:class:`~susp_ros.bag.writer.BagWriter`
flushes each one), then a torn tail, and no summary, footer or end magic; ``metadata.yaml``
is missing too.  Readers that seek to the footer (``rosbags.highlevel.AnyReader``,
``mcap.reader.SeekingReader``, ``ros2 bag``) refuse it.  :func:`recover_bag`:

1. checks every ``*.mcap`` file of the bag directory (one-line :class:`BagError` naming the
   file if it is not MCAP) and leaves complete ones (end magic, footer, summary, every CRC
   holding: :func:`~susp_ros.bag.reader.check_mcap`) alone;
2. streams each damaged file with :func:`~susp_ros.bag.reader.iter_complete_records` (every
   complete, CRC-valid chunk and every complete record outside chunks; a complete chunk that
   fails its CRC is dropped and the scan goes on; the first torn or invalid record ends it)
   and replays the records into a new file with the MCAP writer
   ``BagWriter`` writes with (:class:`~susp_ros.bag.mcap_writer.McapWriter`): same header (profile
   ``ros2``, library), schemas and channels in their original order (names, encodings,
   ``ros2msg`` text, channel metadata ``offered_qos_profiles`` / ``topic_type_hash``),
   messages with their data bytes, log/publish times and sequence numbers, one new chunk per
   original chunk (same records, same compression), message indexes, the ``rosbag2``
   metadata record, and the summary (schemas, channels, statistics, chunk/metadata indexes,
   summary offsets), footer and end magic, with the CRCs of the chunks, the data section and
   the summary;
3. writes that file to a temporary name beside the original, re-reads it with
   ``SeekingReader`` to check its summary, keeps the original as ``<file>.orig`` (a hard
   link, else a copy: byte-identical) and only then renames the repaired file into place,
   so a failure at any step leaves the original untouched under its own name;
4. writes ``metadata.yaml`` (version 9, as the writer does) for the files now in the bag;
   ``relative_file_paths`` lists the ``.mcap`` files only, never the ``.orig`` copies, and
   ``custom_data`` is carried over from a valid previous ``metadata.yaml`` or the file's
   own ``rosbag2`` record (else taken from the nodes' recorded configuration reports), and
   what the bag holds is written anew from the messages recovered
   (:func:`~susp_ros.bag.labels.bag_label`: periods, first and last stamp, recorded_s, and
   the status ``recovered`` or ``recovered, <n> chunks lost``, n the chunks dropped or found
   torn, with ``lost_chunks`` and ``lost_sim_time``).

Schema and channel ids are assigned in order of appearance, as the writer assigned them, so
for bags written by ``BagWriter`` (and rosbag2) they come out unchanged.  A damaged file with
no complete message left (the recorder died before its first chunk reached the disk) is an
error and is left as it is: there is nothing to recover.  Running it again on a repaired or
intact bag with a valid ``metadata.yaml`` does nothing (``force`` rebuilds
``metadata.yaml`` from the files, which are never rewritten once complete).
"""

from __future__ import annotations

import filecmp
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Chunk, DataEnd, Header, Message, Metadata, Schema

from susp_ros.bag.labels import (
    CONFIG_TOPIC,
    STATE_TOPIC,
    StateStamps,
    bag_label,
    label_from_reports,
    recovered_status,
    reports_from_statuses,
    reports_in_mcap,
)
from susp_ros.bag.mcap_writer import McapWriter
from susp_ros.bag.reader import (
    MCAP_MAGIC,
    METADATA_FILE,
    ROOT_KEY,
    BagError,
    ScanEnd,
    _load_metadata,
    _open_mcap,
    check_mcap,
    iter_complete_records,
)
from susp_ros.bag.writer import NS_MAX, build_metadata, dump_yaml, write_metadata_yaml

ORIG_SUFFIX = '.orig'  # the damaged original is kept as <file>.orig beside the repaired file
_TMP_SUFFIX = '.recover.tmp'
_NO_AUTO_CHUNK = 1 << 62  # chunk boundaries come from the original file, not from a size
_UNCHUNKED_FLUSH = 1 << 20  # messages found outside chunks: one new chunk per MiB
_COMPRESSIONS = ('zstd', 'lz4', '')


@dataclass
class FileRecovery:
    """What recovery did to one MCAP file of the bag."""

    path: Path  # the file as it is now in the bag (repaired or untouched)
    original: Path | None  # where the damaged original is kept; None: it was complete
    messages: int  # messages in the file now
    chunks: int  # complete chunks read from the original (0 for an untouched file)
    dropped_bytes: int  # bytes at the original's tail that were no complete record
    reason: str = ''  # why reading the original stopped ('' when it was complete)
    skipped: int = 0  # complete messages left out (their channel record was lost)
    chunks_lost: int = 0  # chunks dropped: failing their CRC, or torn at the original's tail
    lost: list[str] = field(default_factory=list)  # the chunks dropped, described

    def describe(self) -> str:
        if self.original is None:
            return f'{self.path.name}: complete, {self.messages} messages, 0 bytes dropped'
        text = (f'{self.path.name}: {self.messages} messages recovered from {self.chunks} '
                f'complete chunks whose CRCs hold')
        if self.lost:
            text += f', dropped {"; ".join(self.lost)}'
        text += f', {self.dropped_bytes} bytes dropped from the tail ({self.reason})'
        if self.skipped:
            text += f', {self.skipped} messages without a channel record skipped'
        return text + f', original kept as {self.original.name}'


@dataclass
class Recovery:
    """Result of :func:`recover_bag`."""

    bag_dir: Path
    metadata_path: Path
    files: list[FileRecovery]
    metadata_written: bool

    @property
    def repaired(self) -> list[FileRecovery]:
        return [f for f in self.files if f.original is not None]

    @property
    def message_count(self) -> int:
        return sum(f.messages for f in self.files)

    def summary(self) -> str:
        """One line: per file the messages recovered and the bytes dropped from the tail."""
        if not self.metadata_written:
            return (f'{self.bag_dir}: nothing to recover, every MCAP file is complete and '
                    f'{METADATA_FILE} is valid ({self.message_count} messages)')
        parts = [f.describe() for f in self.files]
        return f'{self.bag_dir}: ' + '; '.join(parts) + f'; wrote {self.metadata_path.name}'


# ---------------------------------------------------------------------------------------------
# per-file statistics -> metadata
# ---------------------------------------------------------------------------------------------

@dataclass
class _FileStats:
    name: str
    topics: dict[str, dict[str, Any]] = field(default_factory=dict)  # in channel order
    count: int = 0
    start: int | None = None
    end: int | None = None
    custom_data: dict[str, str] | None = None  # from the file's rosbag2 metadata record

    def add_channel(self, ch: Channel, schema: Schema | None) -> dict[str, Any]:
        return self.topics.setdefault(ch.topic, {
            'name': ch.topic, 'type': schema.name if schema else '', 'qos': _qos(ch),
            'type_hash': ch.metadata.get('topic_type_hash', ''), 'count': 0})

    def add_times(self, start: int, end: int) -> None:
        self.start = start if self.start is None else min(self.start, start)
        self.end = end if self.end is None else max(self.end, end)


def _qos(ch: Channel) -> list[dict[str, Any]]:
    text = ch.metadata.get('offered_qos_profiles', '')
    try:
        data = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return data if isinstance(data, list) else []


def _custom_data(serialized: str | None) -> dict[str, str] | None:
    """``custom_data`` of a ``rosbag2`` metadata record's YAML (None if absent / unreadable)."""
    try:
        doc = yaml.safe_load(serialized) if serialized else None
    except yaml.YAMLError:
        return None
    if isinstance(doc, dict) and ROOT_KEY in doc:
        doc = doc[ROOT_KEY]
    data = doc.get('custom_data') if isinstance(doc, dict) else None
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) and data else None



def _build_info(files: list[_FileStats], custom_data: dict[str, str] | None) -> dict[str, Any]:
    """Bag metadata (version 9) for ``files``; same shape as ``BagWriter.metadata()``."""
    topics: dict[str, dict[str, Any]] = {}
    start = end = None
    for f in files:
        for name, t in f.topics.items():
            merged = topics.setdefault(name, {**t, 'count': 0})
            merged['count'] += t['count']
        if f.start is not None:
            start = f.start if start is None else min(start, f.start)
            end = f.end if end is None else max(end, f.end)
    info = build_metadata(topics=list(topics.values()), file_name=files[0].name,
                          starting_ns=NS_MAX if start is None else start,
                          duration_ns=0 if start is None else end - start,
                          message_count=sum(f.count for f in files), custom_data=custom_data)
    info['relative_file_paths'] = [f.name for f in files]
    info['files'] = [{
        'path': f.name,
        'starting_time': {'nanoseconds_since_epoch': NS_MAX if f.start is None else f.start},
        'duration': {'nanoseconds': 0 if f.start is None else f.end - f.start},
        'message_count': f.count,
    } for f in files]
    return info


def _complete_summary(path: Path):
    """The summary of a complete file (end magic, footer, statistics), else None."""
    try:
        with path.open('rb') as fh:
            fh.seek(-len(MCAP_MAGIC), os.SEEK_END)
            if fh.read() != MCAP_MAGIC:
                return None
            fh.seek(0)
            summary = SeekingReader(fh).get_summary()
    except Exception:  # noqa: BLE001 - anything unreadable is "not complete"
        return None
    return summary if summary is not None and summary.statistics is not None else None


def _stats_of_complete(path: Path) -> _FileStats:
    with path.open('rb') as fh:
        reader = SeekingReader(fh)
        summary = reader.get_summary()
        stats = _FileStats(path.name)
        st = summary.statistics
        for ch in sorted(summary.channels.values(), key=lambda c: c.id):
            stats.add_channel(ch, summary.schemas.get(ch.schema_id))['count'] += \
                st.channel_message_counts.get(ch.id, 0)
        stats.count = st.message_count
        if st.message_count:
            stats.add_times(st.message_start_time, st.message_end_time)
        for meta in reader.iter_metadata():
            if meta.name == 'rosbag2':
                stats.custom_data = _custom_data(meta.metadata.get('serialized_metadata'))
    return stats


# ---------------------------------------------------------------------------------------------
# rewriting one damaged file
# ---------------------------------------------------------------------------------------------

def _rewrite(src: Path, dst: Path, custom_data: dict[str, str] | None) -> tuple[FileRecovery, _FileStats]:
    """Replay the complete records of ``src`` into the new, complete MCAP file ``dst``."""
    end = ScanEnd()
    stats = _FileStats(src.name)
    result = FileRecovery(path=src, original=src.with_name(src.name + ORIG_SUFFIX),
                          messages=0, chunks=0, dropped_bytes=0)
    schema_ids: dict[int, int] = {0: 0}  # original id -> new id (0 = no schema)
    schemas: dict[int, Schema] = {}
    channel_ids: dict[int, int] = {}
    channel_topics: dict[int, dict[str, Any]] = {}
    channel_by_id: dict[int, Channel] = {}
    record_custom: dict[str, str] | None = None
    stamps = StateStamps()  # what the recovered state holds, for the label
    reports: dict[str, dict[str, str]] = {}  # the nodes' configuration reports it holds
    decode_config = None
    header: Header | None = None
    writer: McapWriter | None = None
    data_done = False  # DataEnd seen: the rest is the old summary, regenerated here
    unchunked = 0
    try:
        out = dst.open('wb')
    except OSError as exc:
        raise BagError(f'cannot write {dst}: {exc.strerror or exc}') from None
    with out:
        for rec, inner in iter_complete_records(src, end, skip_damaged=True):
            if header is None:
                if not isinstance(rec, Header):
                    raise BagError(f'unreadable MCAP file (no header record): {src}')
                header = rec
                continue
            if data_done:
                continue
            if isinstance(rec, DataEnd):
                data_done = True
                continue
            if writer is None:
                writer = McapWriter(out, chunk_size=_NO_AUTO_CHUNK, compression=_compression(src))
                writer.start(profile=header.profile, library=header.library)
            for r in inner:
                if isinstance(r, Schema):
                    if r.id not in schema_ids:
                        schema_ids[r.id] = writer.register_schema(r.name, r.encoding, r.data)
                        schemas[r.id] = r
                elif isinstance(r, Channel):
                    if r.id not in channel_ids and r.schema_id in schema_ids:
                        channel_ids[r.id] = writer.register_channel(
                            topic=r.topic, message_encoding=r.message_encoding,
                            schema_id=schema_ids[r.schema_id], metadata=dict(r.metadata))
                        channel_topics[r.id] = stats.add_channel(r, schemas.get(r.schema_id))
                        channel_by_id[r.id] = r
                elif isinstance(r, Message):
                    cid = channel_ids.get(r.channel_id)
                    if cid is None:
                        result.skipped += 1
                        continue
                    writer.add_message(channel_id=cid, log_time=r.log_time, data=r.data,
                                       publish_time=r.publish_time, sequence=r.sequence)
                    topic = channel_topics[r.channel_id]['name']
                    if topic == STATE_TOPIC:
                        stamps.add_cdr(r.data)
                    elif topic == CONFIG_TOPIC:
                        decode_config = decode_config or _decoder(channel_by_id[r.channel_id], schemas)
                        if decode_config is not None:
                            reports_from_statuses(decode_config(r.data).status, reports)
                    channel_topics[r.channel_id]['count'] += 1
                    stats.count += 1
                    stats.add_times(r.log_time, r.log_time)
                    if not isinstance(rec, Chunk):
                        unchunked += len(r.data)
                elif isinstance(r, Metadata):
                    if r.name == 'rosbag2':  # replaced by one describing the repaired file
                        record_custom = _custom_data(r.metadata.get('serialized_metadata'))
                    else:
                        writer.add_metadata(r.name, dict(r.metadata))
                elif isinstance(r, Attachment):
                    writer.add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)
            if isinstance(rec, Chunk):
                result.chunks += 1
                writer.flush()  # one new chunk per original chunk
            elif unchunked > _UNCHUNKED_FLUSH:
                writer.flush()
                unchunked = 0
        result.reason = end.reason or 'file was complete'
        result.dropped_bytes = end.dropped
        result.lost = _lost_labels(end)
        result.chunks_lost = len(result.lost)
        label = custom_data or record_custom
        if stats.count == 0:
            why = end.reason or 'no messages'
            raise BagError(f'no complete chunk with messages in {src} ({why}; '
                           f'{end.dropped} of {end.size} bytes unusable): nothing to recover, '
                           f'file left as it is')
        result.messages = stats.count
        stats.custom_data, _ = bag_label(None if label else reports, label, stamps,
                                         recovered_status(result.chunks_lost), _lost_labels(end))
        info = _build_info([stats], stats.custom_data)
        writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(info)})
        writer.finish()
        out.flush()
        os.fsync(out.fileno())
    _verify(dst, stats.count)
    return result, stats


def _lost_labels(end: ScanEnd) -> list[str]:
    """The label's ``lost_chunks`` entries of one file: each dropped chunk and its log-time range."""
    out = [f'{d.describe(end.first_ns)} ({d.why})' for d in end.damaged]
    if end.torn_chunk:
        out.append(f'torn chunk at byte {end.good_end}')
    return out


def _decoder(channel: Channel, schemas: dict[int, Schema]):
    """The CDR decoder of ``channel``'s messages (None when its schema record was lost)."""
    from mcap_ros2.decoder import DecoderFactory

    schema = schemas.get(channel.schema_id)
    return None if schema is None else DecoderFactory().decoder_for(channel.message_encoding, schema)


def _compression(path: Path) -> str:
    """Compression of the file's first complete chunk (zstd, as BagWriter's default, if none)."""
    for rec, _inner in iter_complete_records(path):
        if isinstance(rec, Chunk):
            return rec.compression if rec.compression in _COMPRESSIONS else 'zstd'
        if isinstance(rec, (Message, DataEnd)):  # an unchunked file: no need to read on
            break
    return 'zstd'


def _verify(path: Path, expected: int) -> None:
    """Re-read the repaired file as a seeking reader would; a mismatch is a bug, not bad input."""
    with path.open('rb') as fh:
        reader = SeekingReader(fh)
        summary = reader.get_summary()
        n = sum(1 for _ in reader.iter_messages())
    if summary is None or summary.statistics is None or summary.statistics.message_count != expected \
            or n != expected:
        raise RuntimeError(f'repaired file {path} does not read back {expected} messages')


def _keep_original(src: Path, orig: Path) -> None:
    """``orig`` becomes a byte-identical copy of ``src`` (hard link if the filesystem can).

    An ``orig`` already holding the same bytes (a recovery interrupted after this step) is
    kept as it is; any other existing ``orig`` is never overwritten.
    """
    if orig.exists() and _same_bytes(src, orig):
        return
    try:
        os.link(src, orig)
        return
    except FileExistsError:
        raise BagError(f'{orig} already exists: move it away before recovering {src}') from None
    except OSError:
        pass  # no hard links here: copy
    tmp = orig.with_name(orig.name + '.tmp')
    try:
        shutil.copyfile(src, tmp)
        with tmp.open('rb') as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, orig)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise BagError(f'cannot keep the original as {orig}: {exc.strerror or exc}') from None


def _same_bytes(a: Path, b: Path) -> bool:
    try:
        return a.is_file() and b.is_file() and (os.path.samefile(a, b) or filecmp.cmp(a, b, shallow=False))
    except OSError:
        return False


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def state_stamps(files: list[Path]) -> StateStamps:
    """The stamps of the per-period state the (complete) MCAP ``files`` hold."""
    stamps = StateStamps()
    for path in files:
        with path.open('rb') as fh:
            for _, _, m in SeekingReader(fh).iter_messages(topics=[STATE_TOPIC]):
                stamps.add_cdr(m.data)
    return stamps


def _file_index(p: Path) -> tuple[int, str]:
    tail = p.stem.rsplit('_', 1)[-1]
    return (int(tail) if tail.isdigit() else 1 << 30, p.name)


# ---------------------------------------------------------------------------------------------
# the bag
# ---------------------------------------------------------------------------------------------

def recover_bag(bag_dir: str | os.PathLike[str], *, force: bool = False) -> Recovery:
    """Make a bag whose recorder was killed readable everywhere; see the module docstring.

    Returns what was done (:meth:`Recovery.summary` is the one-line report).  Raises
    :class:`BagError` (one line naming the directory or file) for a missing directory, a
    directory without ``.mcap`` files, a file that is not MCAP, a damaged file without any
    complete message, or a ``<file>.orig`` already in the way; nothing is changed then.
    ``force``: rebuild ``metadata.yaml`` even when it is valid and every file is complete.
    """
    d = Path(bag_dir)
    if not d.is_dir():
        raise BagError(f'bag directory not found: {d}')
    files = sorted((p for p in d.glob('*.mcap') if p.is_file()), key=_file_index)
    if not files:
        raise BagError(f'no .mcap file to recover in bag directory: {d}')
    damaged: list[Path] = []
    for f in files:
        _open_mcap(f).close()  # BagError naming the file if it is not MCAP
        if _complete_summary(f) is None or check_mcap(f).problems():  # cut short, or failing a CRC
            damaged.append(f)
            orig = f.with_name(f.name + ORIG_SUFFIX)
            if (orig.exists() or orig.is_symlink()) and not _same_bytes(f, orig):
                raise BagError(f'{orig} already exists and differs from {f.name}: move it away '
                               f'before recovering {f}')

    meta = d / METADATA_FILE
    old_info: dict[str, Any] | None = None
    meta_invalid = False
    if meta.exists():
        try:
            old_info = _load_metadata(d)
        except BagError:
            meta_invalid = True
    if not damaged and old_info is not None and not force:
        return Recovery(d, meta, [FileRecovery(f, None, _stats_of_complete(f).count, 0, 0) for f in files],
                        metadata_written=False)
    old_custom = old_info.get('custom_data') if old_info else None
    old_custom = {str(k): str(v) for k, v in old_custom.items()} if isinstance(old_custom, dict) and old_custom \
        else None

    # Phase 1: every repaired file complete and checked under a temporary name.
    done: dict[Path, FileRecovery] = {}
    tmps: dict[Path, Path] = {}
    f = d
    try:
        for f in damaged:
            tmp = f.with_name(f'.{f.name}{_TMP_SUFFIX}')
            tmps[f] = tmp
            done[f], _ = _rewrite(f, tmp, old_custom)
        # Phase 2: keep each original as <file>.orig, then swap the repaired file in (atomic).
        for f in damaged:
            _keep_original(f, done[f].original)
            os.replace(tmps[f], f)
            del tmps[f]
        _fsync_dir(d)
    except OSError as exc:  # disk full, permissions, ...: one line, the original is untouched
        raise BagError(f'cannot recover {f}: {exc.strerror or exc}') from None
    finally:
        for tmp in tmps.values():
            tmp.unlink(missing_ok=True)

    stats = [_stats_of_complete(f) for f in files]
    results = [done.get(f) or FileRecovery(f, None, s.count, 0, 0) for f, s in zip(files, stats, strict=True)]
    custom = old_custom or next((s.custom_data for s in stats if s.custom_data), None)
    reports: dict[str, dict[str, str]] | None = None
    if not custom:  # a killed recorder wrote no label: take it from the nodes' recorded reports
        reports = {}
        for f in files:
            for node, values in reports_in_mcap(f).items():
                reports[node] = values
    if damaged:  # what the bag holds is what was recovered
        lost = [f'{r.path.name} {text}' if len(files) > 1 else text
                for r in results for text in r.lost]
        custom, _ = bag_label(reports, custom, state_stamps(files),
                              recovered_status(sum(r.chunks_lost for r in results)), lost)
    elif reports:  # every file complete, no label anywhere: the nodes' reports say what ran
        custom = label_from_reports(reports)[0] or None
    if meta_invalid:
        shutil.copy2(meta, meta.with_name(METADATA_FILE + '.bad'))
    write_metadata_yaml(meta, _build_info(stats, custom))
    return Recovery(d, meta, results, metadata_written=True)


__all__ = ['ORIG_SUFFIX', 'FileRecovery', 'Recovery', 'recover_bag']
