"""Write ROS 2 bags in the layout ``ros2 bag record -s mcap`` produces on Jazzy.

Pure Python (the MCAP records of :mod:`susp_ros.bag.mcap_writer`, YAML by PyYAML); no rclpy.
Messages are handed in already CDR-serialized (e.g. by ``rclpy.serialization.serialize_message`` or a raw subscription).

Layout (rosbag2 Jazzy, see ``ros2/rosbag2``):

* ``<bag_dir>/<bag_dir.name>_0.mcap`` (``SequentialWriter::format_storage_uri``) plus
  ``<bag_dir>/metadata.yaml`` written on close (``MetadataIO::write_metadata``).
* MCAP header profile ``ros2`` (``rosbag2_storage_mcap`` ``McapWriterOptions("ros2")``).
* One schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data = the
  type's ``.msg`` text followed by every dependency, each after a line of 80 ``=`` and a
  line ``MSG: <type as written in the referencing .msg>`` (``LocalMessageDefinitionSource``).
* One channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles`` (YAML
  list, metadata version 9 form) and ``topic_type_hash`` (``RIHS01_...``)
  (``MCAPStorage::create_topic``).
* Message log_time = receive time, publish_time = send time, sequence = per-topic counter.
* On close an MCAP metadata record ``rosbag2`` with key ``serialized_metadata`` holding the
  bag metadata YAML (``MCAPStorage::update_metadata``), then the MCAP summary/footer.
* Every chunk carries the CRC-32 of its records, the Data End record the CRC-32 of the data
  section, the Footer the CRC-32 of the summary: the bag's readers check all three.
* Every finished chunk is flushed to the OS at once, so a killed writer leaves a file whose
  complete chunks :mod:`susp_ros.bag.recover` rewrites into a complete one.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from susp_ros.bag.mcap_writer import McapWriter

METADATA_VERSION = 9
STORAGE_IDENTIFIER = 'mcap'
ROS_DISTRO = 'jazzy'
MCAP_PROFILE = 'ros2'
LIBRARY = 'susp_ros BagWriter'
SCHEMA_ENCODING_MSG = 'ros2msg'
SCHEMA_ENCODING_IDL = 'ros2idl'
MESSAGE_ENCODING = 'cdr'
DELIMITER = '=' * 80 + '\n'
# rcutils "infinite" duration as rmw reports it (RMW_DURATION_INFINITE: sec, nsec).
INFINITE = {'sec': 9223372036, 'nsec': 854775807}
# rosbag2 initialises starting_time to nanoseconds::max() and only lowers it per message.
NS_MAX = 2**63 - 1

# ---------------------------------------------------------------------------------------------
# Message definitions (port of rosbag2_cpp LocalMessageDefinitionSource)
# ---------------------------------------------------------------------------------------------

# Field types of a .msg ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), same regex as rosbag2.
_MSG_FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_IDL_FIELD_TYPE_RE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'})
_ROS_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_RE = re.compile(rf'^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$')


def _prefixes() -> list[Path]:
    out: list[Path] = []
    for entry in [*os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep), sys.prefix]:
        if entry and Path(entry) not in out:
            out.append(Path(entry))
    return out


def _split_type(type_name: str) -> tuple[str, str, str]:
    m = _TYPE_RE.match(type_name)
    if not m:
        raise ValueError(f'invalid ROS type name {type_name!r} (expected pkg/msg/Type)')
    return m.group(1), m.group(2) or 'msg', m.group(3)


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    pkg, ns, name = _split_type(type_name)
    return f'{pkg}/{ns}/{name}'


def _find_interface_file(type_name: str, ext: str) -> Path | None:
    pkg, ns, name = _split_type(type_name)
    for prefix in _prefixes():
        candidate = prefix / 'share' / pkg / ns / f'{name}{ext}'
        if candidate.is_file():
            return candidate
    return None


def _dependencies(fmt: str, text: str, package: str) -> list[str]:
    deps: set[str] = set()
    if fmt == 'msg':
        for m in _MSG_FIELD_TYPE_RE.finditer(text):
            t = m.group(1)
            if t in _PRIMITIVE_TYPES:
                continue
            deps.add(t if '/' in t else f'{package}/{t}')
    else:
        deps.update(m.group(1) for m in _IDL_FIELD_TYPE_RE.finditer(text))
    return sorted(deps)  # std::set<std::string> iteration order


def _full_text(root: str, fmt: str) -> str:
    ext = '.' + fmt
    seen: set[str] = set()
    cache: dict[str, tuple[str, list[str]]] = {}

    def load(type_name: str) -> tuple[str, list[str]]:
        if type_name not in cache:
            path = _find_interface_file(type_name, ext)
            if path is None:
                raise FileNotFoundError(type_name)
            text = path.read_bytes().decode('utf-8')
            cache[type_name] = (text, _dependencies(fmt, text, _split_type(type_name)[0]))
        return cache[type_name]

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise RuntimeError(f'max recursion depth reached resolving definition of {root}')
        text, deps = load(type_name)
        result = text
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                tag = 'MSG: ' if fmt == 'msg' else 'IDL: '
                result += '\n' + DELIMITER + tag + dep + '\n' + append(dep, depth - 1)
        return result

    return append(root, 50)


def message_definition_with_encoding(type_name: str) -> tuple[str, str]:
    """Return ``(encoding, text)`` of the complete definition of ``type_name``.

    Same algorithm as rosbag2 Jazzy ``LocalMessageDefinitionSource::get_full_text``: the
    ``.msg`` text, then each not-yet-seen dependency (sorted per level, depth first) after
    ``'=' * 80`` and ``MSG: <name as referenced>``; falls back to ``.idl`` (``ros2idl``).
    """
    _split_type(type_name)
    try:
        return SCHEMA_ENCODING_MSG, _full_text(type_name, 'msg')
    except FileNotFoundError as err_msg:
        try:
            text = _full_text(type_name, 'idl')
        except FileNotFoundError as err_idl:
            where = ', '.join(str(p / 'share') for p in _prefixes())
            raise LookupError(
                f'no .msg/.idl definition for {type_name} (missing {err_msg} / {err_idl}) '
                f'under {where}') from None
        return SCHEMA_ENCODING_IDL, DELIMITER + 'IDL: ' + type_name + '\n' + text


def message_definition(type_name: str) -> str:
    """Complete ``ros2msg`` definition text of ``pkg/msg/Type`` (see rosbag2 Jazzy)."""
    return message_definition_with_encoding(type_name)[1]


def type_description_hash(type_name: str) -> str:
    """``RIHS01_...`` hash of a type from ``share/<pkg>/msg/<Type>.json`` ('' if unknown)."""
    full = normalize_type(type_name)
    path = _find_interface_file(full, '.json')
    if path is None:
        return ''
    try:
        for entry in json.loads(path.read_text('utf-8')).get('type_hashes', []):
            if entry.get('type_name') == full:
                return str(entry.get('hash_string', ''))
    except (OSError, ValueError, AttributeError):
        return ''
    return ''


# ---------------------------------------------------------------------------------------------
# YAML (metadata.yaml, the rosbag2 metadata record, the channels' offered_qos_profiles)
# ---------------------------------------------------------------------------------------------

def dump_yaml(value: Any) -> str:
    """``value`` as block-style YAML by PyYAML (keys in their order, no trailing newline)."""
    return yaml.safe_dump(value, default_flow_style=False, sort_keys=False, allow_unicode=True,
                          width=1 << 16).rstrip('\n')


def qos_profile(*, history: str = 'unknown', depth: int = 0, reliability: str = 'reliable',
                durability: str = 'volatile', deadline: dict[str, int] | None = None,
                lifespan: dict[str, int] | None = None, liveliness: str = 'automatic',
                liveliness_lease_duration: dict[str, int] | None = None,
                avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    """One offered QoS profile in rosbag2 metadata-version-9 form.

    Defaults are what rmw_fastrtps (Jazzy) reports through the graph for a publisher with
    rclpy's default profile (KEEP_LAST 10, reliable, volatile): history is not propagated
    by discovery, so it reads ``unknown`` with depth 0; durations are infinite.
    """
    return {
        'history': history,
        'depth': int(depth),
        'reliability': reliability,
        'durability': durability,
        'deadline': dict(deadline or INFINITE),
        'lifespan': dict(lifespan or INFINITE),
        'liveliness': liveliness,
        'liveliness_lease_duration': dict(liveliness_lease_duration or INFINITE),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


def qos_profiles_yaml(profiles: Iterable[dict[str, Any]] | None = None) -> str:
    """Channel-metadata string ``offered_qos_profiles`` (``serialize_rclcpp_qos_vector``)."""
    return dump_yaml(list(profiles) if profiles is not None else [qos_profile()])


def _parse_qos_yaml(qos_yaml: str) -> list[dict[str, Any]]:
    try:
        data = yaml.safe_load(qos_yaml) if qos_yaml.strip() else []
    except yaml.YAMLError as exc:
        raise ValueError(f'offered_qos_profiles is not valid YAML: {exc}') from None
    if not isinstance(data, list) or not all(isinstance(x, dict) for x in data):
        raise ValueError('offered_qos_profiles must be a YAML list of QoS mappings')
    return data


# ---------------------------------------------------------------------------------------------
# Writer
# ---------------------------------------------------------------------------------------------

@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos: list[dict[str, Any]]
    qos_yaml: str
    type_hash: str
    count: int = 0
    sequence: int = 0


class BagWriter:
    """Single-file rosbag2 (MCAP) writer; see the module docstring for the layout."""

    def __init__(self, bag_dir: str | os.PathLike[str], *, chunk_size: int = 1 << 20,
                 compression: str = 'zstd') -> None:
        self.bag_dir = Path(bag_dir)
        if compression not in ('zstd', 'none'):
            raise ValueError(f"compression must be 'zstd' or 'none', got {compression!r}")
        if int(chunk_size) <= 0:
            raise ValueError(f'chunk_size must be > 0, got {chunk_size!r}')
        self._check_target()
        self.mcap_path = self.bag_dir / f'{self.bag_dir.name}_0.mcap'
        self.metadata_path = self.bag_dir / 'metadata.yaml'
        try:
            self._fh = open(self.mcap_path, 'xb')  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise OSError(f'cannot create {self.mcap_path}: {exc.strerror or exc}') from None
        self._mcap = McapWriter(self._fh, chunk_size=int(chunk_size),
                                compression='zstd' if compression == 'zstd' else '', data_crc='at_finish')
        self._add = self._mcap.add_message
        self._mcap.start(profile=MCAP_PROFILE, library=LIBRARY)
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._closed = False
        self.custom_data: dict[str, str] = {}  # written to metadata.yaml custom_data on close

    # -- setup -------------------------------------------------------------------------------

    def _check_target(self) -> None:
        d = self.bag_dir
        if d.exists() or d.is_symlink():
            if not d.is_dir():
                raise FileExistsError(f'bag path exists and is not a directory: {d}')
            if any(d.iterdir()):
                raise FileExistsError(f'refusing to overwrite non-empty bag directory: {d}')
        else:
            try:
                d.mkdir(parents=True)
            except OSError as exc:
                raise OSError(f'cannot create bag directory {d}: {exc.strerror or exc}') from None
        if not os.access(d, os.W_OK | os.X_OK):
            raise PermissionError(f'bag directory is not writable: {d}')

    @property
    def topics(self) -> dict[str, str]:
        return {t.name: t.type for t in self._topics.values()}

    def add_topic(self, name: str, type_name: str, qos_yaml: str | None = None) -> None:
        """Register ``name`` with ``type_name`` (``pkg/msg/Type``) before writing to it.

        ``qos_yaml``: the ``offered_qos_profiles`` YAML list as rosbag2 stores it; default is
        :func:`qos_profiles_yaml` ``()`` (one default rclpy publisher).
        Re-adding a topic with the same type is a no-op (rosbag2 warns and keeps the first).
        """
        self._check_open()
        if not name.startswith('/'):
            raise ValueError(f'topic name must be absolute (start with "/"): {name!r}')
        full_type = normalize_type(type_name)
        if name in self._topics:
            if self._topics[name].type != full_type:
                raise ValueError(f'topic {name} already added with type '
                                 f'{self._topics[name].type}, not {full_type}')
            return
        qos_text = qos_profiles_yaml() if qos_yaml is None else qos_yaml.rstrip('\n')
        qos = _parse_qos_yaml(qos_text)
        schema_id = self._schemas.get(full_type)
        if schema_id is None:
            encoding, text = message_definition_with_encoding(full_type)
            schema_id = self._mcap.register_schema(full_type, encoding, text.encode('utf-8'))
            self._schemas[full_type] = schema_id
        type_hash = type_description_hash(full_type)
        channel_id = self._mcap.register_channel(
            topic=name, message_encoding=MESSAGE_ENCODING, schema_id=schema_id,
            metadata={'offered_qos_profiles': qos_text, 'topic_type_hash': type_hash})
        self._topics[name] = _Topic(name, full_type, channel_id, qos, qos_text, type_hash)

    # -- writing -----------------------------------------------------------------------------

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one CDR-serialized message; ``log_time_ns`` = receive time (ns)."""
        if self._closed:
            self._check_open()
        t = self._topics.get(topic)
        if t is None:
            raise KeyError(f"topic '{topic}' not added; call add_topic() before write()")
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise ValueError(f'log_time_ns must be >= 0, got {log_time_ns}')
        t.sequence += 1
        t.count += 1
        self._add(t.channel_id, log_time_ns, bytes(data),
                  log_time_ns if publish_time_ns is None else int(publish_time_ns), t.sequence)

    def flush(self) -> None:
        """Finish the current chunk and push everything written so far to the OS."""
        self._check_open()
        self._mcap.flush()

    # -- metadata ----------------------------------------------------------------------------

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def metadata(self) -> dict[str, Any]:
        """``rosbag2_bagfile_information`` content (field order as rosbag2 Jazzy yaml.hpp)."""
        count, start, end = self._mcap.statistics()
        fname = self.mcap_path.name
        return build_metadata(
            topics=[{'name': t.name, 'type': t.type, 'qos': t.qos, 'type_hash': t.type_hash,
                     'count': t.count} for t in self._topics.values()],
            file_name=fname, starting_ns=start if count else NS_MAX, duration_ns=end - start if count else 0,
            message_count=count, custom_data=self.custom_data)

    def close(self) -> Path:
        """Write the ``rosbag2`` metadata record, MCAP summary/footer and ``metadata.yaml``.

        Idempotent; returns the path of ``metadata.yaml``.
        """
        if self._closed:
            return self.metadata_path
        self._closed = True
        try:
            info = self.metadata()
            self._mcap.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(info)})
            self._mcap.finish()
            os.fsync(self._fh.fileno())
        finally:
            self._fh.close()
        write_metadata_yaml(self.metadata_path, info)
        return self.metadata_path

    def abandon(self) -> None:
        """Close the file as it is, without summary or ``metadata.yaml``: after a write failed (a
        full disk) nothing more can be written, and the complete chunks already on disk are what
        :func:`susp_ros.bag.recover.recover_bag` repairs."""
        if self._closed:
            return
        self._closed = True
        try:
            self._fh.close()
        except OSError:  # the buffered tail cannot be written either: the chunks before it are on disk
            pass

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f'bag writer for {self.bag_dir} is closed')

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def build_metadata(*, topics: list[dict[str, Any]], file_name: str, starting_ns: int,
                   duration_ns: int, message_count: int,
                   custom_data: dict[str, str] | None = None) -> dict[str, Any]:
    """Bag metadata dict (version 9) for one MCAP file; ``topics`` entries have keys
    name, type, qos (list of dicts), type_hash, count. ``custom_data``: rosbag2's free
    string map (``ros2 bag record --custom-data``), None when empty."""
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': {'nanoseconds': int(duration_ns)},
        'starting_time': {'nanoseconds_since_epoch': int(starting_ns)},
        'message_count': int(message_count),
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t['name'],
                'type': t['type'],
                'serialization_format': MESSAGE_ENCODING,
                'offered_qos_profiles': list(t['qos']),
                'type_description_hash': t['type_hash'],
            }, 'message_count': int(t['count'])} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': int(starting_ns)},
            'duration': {'nanoseconds': int(duration_ns)},
            'message_count': int(message_count),
        }],
        'custom_data': {str(k): str(v) for k, v in custom_data.items()} if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }


def write_metadata_yaml(path: Path, info: dict[str, Any]) -> None:
    """Atomically write ``metadata.yaml`` with the ``rosbag2_bagfile_information`` root."""
    text = dump_yaml({'rosbag2_bagfile_information': info})
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(text, encoding='utf-8')
    os.replace(tmp, path)


__all__ = ['BagWriter', 'build_metadata', 'dump_yaml', 'message_definition',
           'message_definition_with_encoding', 'normalize_type', 'qos_profile',
           'qos_profiles_yaml', 'type_description_hash', 'write_metadata_yaml']
