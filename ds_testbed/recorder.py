"""Bags of a test, without ROS: writing (`BagWriter`), repair after SIGKILL (`salvage`), reading
into a `RunResult` (`read_bag`), per-topic counts (`bag_summary`) and sample-clock checks
(`check_sample_stamps`, `check_bag`).

A bag is a rosbag2 directory, version 9, MCAP storage, written with rosbags and the Jazzy type
store, so ``ros2 bag info``/``play`` and rosbags read it. Messages are stored as the CDR bytes
received by the recorder's raw subscriptions; the bag timestamp of a message is its receive time
(``time.time_ns()`` in the recorder), the sample time is the message's ``header.stamp``.

Durability (docs/ros_notes.md section 4): rosbags writes ``metadata.yaml`` and the MCAP summary
only in ``close()``, and keeps the current chunk (up to 1 MiB) in memory. `BagWriter.flush`
closes the pending chunk and flushes the file, so a SIGKILL loses at most the messages since the
last flush; `salvage` turns such a bag back into a readable one.

This module imports no rclpy; the topic names are repeated here from `ros_common` (which does)
and a test checks that they agree.
"""
import dataclasses
import functools
import math
import os
import shutil
import struct
import tempfile
import zlib
from collections import Counter
from pathlib import Path

import numpy as np
import yaml

from ds_sim.params import ParameterError
from .result import RunResult
from .timing import sample_index, sample_time_ns, split_ns, stamp_ns, stamp_to_ns
from .topics import (CONFIG, DIAGNOSTICS, END_STATES, MASTERS, PROGRAM_COMMAND, SENSORS,
                     TOPIC_TYPES, VALVE_COMMAND, header_frame_id)

__all__ = ['BagError', 'BagWriter', 'SalvageResult', 'salvage', 'read_bag', 'bag_summary',
           'read_stamps', 'check_sample_stamps', 'check_bag', 'TOPIC_TYPES', 'qos_from']

_MCAP_MAGIC = b'\x89MCAP0\r\n'


class BagError(Exception):
    """A bag that cannot be used: not a rosbag2 bag, no sensor frames, unreadable MCAP, ..."""

    def __init__(self, path, problem):
        self.path, self.problem = str(path), problem
        super().__init__(f'bag {self.path}: {problem}')


@functools.lru_cache(maxsize=1)
def typestore():
    """The rosbags Jazzy type store (loaded once, 0.1 s)."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _msgtype(name):
    """'sensor_msgs/JointState' or 'sensor_msgs/msg/JointState' -> 'sensor_msgs/msg/JointState'."""
    parts = str(name).split('/')
    if len(parts) == 2:
        parts.insert(1, 'msg')
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'message type {name!r}: expected pkg/msg/Type')
    return '/'.join(parts)


# -- QoS -------------------------------------------------------------------------------------
_QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
             'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


def _qos_enum(cls, key, value):
    if isinstance(value, cls):
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return cls(value)
    name = getattr(value, 'name', value)                 # an rclpy policy enum, or a string
    try:
        return cls.__members__[str(name).upper()]
    except KeyError:
        raise ValueError(f'QoS {key} = {value!r}: one of {[m.lower() for m in cls.__members__]}')\
            from None


def _qos_time(key, value):
    from rosbags.interfaces import QosTime
    if isinstance(value, QosTime):
        return value
    if isinstance(value, dict):
        return QosTime(int(value.get('sec', 0)), int(value.get('nsec', 0)))
    ns = getattr(value, 'nanoseconds', value)             # an rclpy Duration, or int ns
    if not isinstance(ns, int) or ns < 0:
        raise ValueError(f'QoS {key} = {value!r}: a duration ({{sec, nsec}} or ns)')
    return QosTime(*split_ns(ns))


def qos_from(profile):
    """A rosbags `Qos` from a rosbags `Qos` or a mapping with the rosbag2 keys: ``history``,
    ``depth``, ``reliability``, ``durability`` (required; names like 'keep_last'), ``deadline``,
    ``lifespan``, ``liveliness``, ``liveliness_lease_duration`` (default 0 / system default),
    ``avoid_ros_namespace_conventions``."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability)
    if isinstance(profile, Qos):
        return profile
    if not isinstance(profile, dict):
        raise ValueError(f'QoS profile {profile!r}: a rosbags Qos or a mapping')
    unknown = set(profile) - set(_QOS_KEYS)
    if unknown:
        raise ValueError(f'QoS keys {sorted(unknown)}: allowed {list(_QOS_KEYS)}')
    missing = [k for k in _QOS_KEYS[:4] if k not in profile]
    if missing:
        raise ValueError(f'QoS profile {profile!r} lacks {missing}')
    depth = profile['depth']
    if not isinstance(depth, int) or isinstance(depth, bool) or depth < 0:
        raise ValueError(f'QoS depth = {depth!r}: an integer >= 0')
    return Qos(_qos_enum(QosHistory, 'history', profile['history']), depth,
               _qos_enum(QosReliability, 'reliability', profile['reliability']),
               _qos_enum(QosDurability, 'durability', profile['durability']),
               _qos_time('deadline', profile.get('deadline', 0)),
               _qos_time('lifespan', profile.get('lifespan', 0)),
               _qos_enum(QosLiveliness, 'liveliness', profile.get('liveliness', 'system_default')),
               _qos_time('liveliness_lease_duration',
                         profile.get('liveliness_lease_duration', 0)),
               bool(profile.get('avoid_ros_namespace_conventions', False)))


# -- writing ---------------------------------------------------------------------------------
class BagWriter:
    """A rosbag2 v9 MCAP bag being written. ``add_topic`` then ``write(topic, t_ns, cdr)``;
    ``flush()`` bounds what a SIGKILL can lose; ``close()`` (idempotent) writes the index and
    ``metadata.yaml``. Also a context manager."""

    def __init__(self, path):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.errors import WriterError
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            raise ParameterError('output', str(self.path),
                                 'a bag directory that does not exist yet (a bag is never '
                                 'overwritten)')
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise ParameterError('output', str(self.path),
                                 f'a bag directory that can be created ({exc})') from exc
        self._connections = {}
        self.counts = {}                 # topic -> messages written
        self.flushed = 0                 # messages on disk at the last flush()
        self._closed = False

    @property
    def closed(self):
        return self._closed

    @property
    def message_count(self):
        return sum(self.counts.values())

    def add_topic(self, topic, msgtype, qos=None):
        """Add a topic of type `msgtype` ('pkg/msg/Type'); `qos`: the offered QoS profile (a
        rosbags Qos or a mapping, see `qos_from`), a list of them, or None."""
        if self._closed:
            raise BagError(self.path, f'add_topic({topic!r}) after close')
        if topic in self._connections:
            raise ValueError(f'topic {topic!r} added twice')
        profiles = [] if qos is None else qos if isinstance(qos, (list, tuple)) and not \
            hasattr(qos, '_fields') else [qos]
        self._connections[topic] = self._writer.add_connection(
            topic, _msgtype(msgtype), typestore=typestore(),
            offered_qos_profiles=[qos_from(q) for q in profiles])
        self.counts[topic] = 0

    def write(self, topic, timestamp_ns, raw):
        """Write the serialised (CDR) message `raw` with bag time `timestamp_ns`."""
        if self._closed:
            raise BagError(self.path, f'write to {topic!r} after close')
        try:
            connection = self._connections[topic]
        except KeyError:
            raise ValueError(f'topic {topic!r} was not added (add_topic)') from None
        self._writer.write(connection, int(timestamp_ns), raw)
        self.counts[topic] += 1

    def flush(self):
        """Put everything written so far on disk (as a complete MCAP chunk) and flush the file:
        a SIGKILL then loses only what is written after this call. Uses rosbags' McapWriter
        internals (`close_chunk`, `bio`), checked by the tests against rosbags 0.11.9."""
        if self._closed:
            return
        storage = self._writer.storage
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        self.flushed = self.message_count

    def close(self):
        """Finish the bag (MCAP summary, metadata.yaml). Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.close()
        except Exception as exc:
            try:
                self._writer.abort()
            except Exception:  # noqa: BLE001 - the close error is the one to report
                pass
            raise BagError(self.path, f'could not be closed ({type(exc).__name__}: {exc}); '
                           'try salvage()') from exc

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


# -- salvage ---------------------------------------------------------------------------------
@dataclasses.dataclass
class SalvageResult:
    """What `salvage` recovered."""

    path: Path                      # the bag directory, now readable
    messages: int                   # messages in the repaired bag
    topics: dict                    # topic -> messages
    already_complete: bool = False  # the bag had its metadata.yaml: nothing was changed
    chunks: int = 0                 # complete MCAP chunks read from the damaged file
    partial_chunk_messages: int = 0  # messages taken from a chunk cut off by the kill
    discarded_bytes: int = 0        # bytes at the end of the damaged file that were not used
    original: Path = None           # the damaged file, kept (keep_original=True) or None
    problems: list = dataclasses.field(default_factory=list)


class _Truncated(Exception):
    pass


def _take(buf, pos, n):
    if pos + n > len(buf):
        raise _Truncated
    return buf[pos:pos + n], pos + n


def _string(buf, pos):
    raw, pos = _take(buf, pos, 4)
    data, pos = _take(buf, pos, struct.unpack('<I', raw)[0])
    return bytes(data).decode('utf-8', errors='replace'), pos


def _parse_records(buf, events, problems, where):
    """Parse the MCAP records of `buf` (a chunk's content or a damaged tail) into `events`:
    ('schema', id, name, encoding, data), ('channel', id, schema_id, topic, encoding, metadata),
    ('message', channel_id, log_time, data). Stops at the first incomplete record."""
    pos = 0
    while pos < len(buf):
        if pos + 9 > len(buf):
            problems.append(f'{where}: incomplete record header at +{pos}')
            return pos
        op = buf[pos]
        (length,) = struct.unpack_from('<Q', buf, pos + 1)
        end = pos + 9 + length
        if end > len(buf):
            problems.append(f'{where}: record 0x{op:02x} cut off at +{pos}')
            return pos
        body = buf[pos + 9:end]
        try:
            _record_event(op, body, events)
        except (_Truncated, struct.error, UnicodeDecodeError):
            problems.append(f'{where}: malformed record 0x{op:02x} at +{pos}')
            return pos
        pos = end
    return pos


def _record_event(op, body, events):
    if op == 0x03:                                            # Schema
        (sid,) = struct.unpack_from('<H', body, 0)
        name, p = _string(body, 2)
        encoding, p = _string(body, p)
        data, p = _string(body, p)
        events.append(('schema', sid, name, encoding, data))
    elif op == 0x04:                                          # Channel
        cid, sid = struct.unpack_from('<HH', body, 0)
        topic, p = _string(body, 4)
        encoding, p = _string(body, p)
        raw, p = _take(body, p, 4)
        metadata, p = _take(body, p, struct.unpack('<I', raw)[0])
        events.append(('channel', cid, sid, topic, encoding, bytes(metadata)))
    elif op == 0x05:                                          # Message
        if len(body) < 22:
            raise _Truncated
        cid, _seq, log_time, _pub = struct.unpack_from('<HIQQ', body, 0)
        events.append(('message', cid, log_time, bytes(body[22:])))


def _scan_damaged_mcap(path, problems):
    """(generator, stats): the generator yields, per top-level record, the list of events of
    the complete records of an MCAP file left without summary (writer killed), and stops at
    the first incomplete record (or at DataEnd/Footer); `stats` is filled as it goes: complete
    chunks, messages from a cut-off chunk, bytes used, file size."""
    stats = {'chunks': 0, 'partial': 0, 'used': 0, 'size': os.path.getsize(path)}

    def events():
        with open(path, 'rb') as f:
            if f.read(8) != _MCAP_MAGIC:
                raise BagError(path, 'not an MCAP file (bad magic)')
            pos = 8
            stats['used'] = pos
            while True:
                head = f.read(9)
                if len(head) < 9:
                    if head:
                        problems.append(f'incomplete record header at offset {pos}')
                    return
                op = head[0]
                (length,) = struct.unpack_from('<Q', head, 1)
                body = f.read(length) if length <= stats['size'] else b''
                if len(body) < length:
                    if op == 0x06:
                        yield _partial_chunk(body, pos, problems, stats)
                    else:
                        problems.append(f'record 0x{op:02x} cut off at offset {pos}')
                    return
                if op in (0x0F, 0x02):                       # DataEnd/Footer: data complete
                    stats['used'] = pos + 9 + length
                    return
                out = []
                if op == 0x06:
                    out = _chunk_events(body, pos, problems)
                    if out is None:
                        return
                    stats['chunks'] += 1
                elif op in (0x03, 0x04, 0x05):
                    try:
                        _record_event(op, body, out)
                    except (_Truncated, struct.error, UnicodeDecodeError):
                        problems.append(f'malformed record 0x{op:02x} at offset {pos}')
                        return
                pos += 9 + length
                stats['used'] = pos
                yield out

    return events(), stats


def _chunk_header(body):
    start, end, usize, crc = struct.unpack_from('<QQQI', body, 0)
    compression, p = _string(body, 28)
    (csize,) = struct.unpack_from('<Q', body, p)
    return usize, crc, compression, p + 8, csize


def _chunk_events(body, pos, problems):
    """The events of a complete chunk record, or None if it is unusable (the scan stops)."""
    try:
        usize, crc, compression, data_at, csize = _chunk_header(body)
    except (_Truncated, struct.error):
        problems.append(f'malformed chunk at offset {pos}')
        return None
    data = body[data_at:data_at + csize]
    if len(data) < csize:
        problems.append(f'chunk at offset {pos}: data exceeds the record')
        return None
    if compression == 'zstd':
        try:
            from compression import zstd             # Python >= 3.14
        except ImportError:
            from backports import zstd
        try:
            data = zstd.decompress(data)
        except Exception as exc:  # noqa: BLE001
            problems.append(f'chunk at offset {pos}: zstd error {exc}')
            return None
    elif compression:
        problems.append(f'chunk at offset {pos}: unsupported compression {compression!r}')
        return None
    if crc and zlib.crc32(data) != crc:
        problems.append(f'chunk at offset {pos}: CRC mismatch')
        return None
    events = []
    used = _parse_records(memoryview(data), events, problems, f'chunk at offset {pos}')
    if used != len(data):
        return events                              # what was complete inside it
    if len(data) != usize:
        problems.append(f'chunk at offset {pos}: size {len(data)} != {usize}')
    return events


def _partial_chunk(body, pos, problems, stats):
    """Messages of a chunk record cut off by the kill (only for uncompressed chunks)."""
    try:
        _usize, _crc, compression, data_at, _csize = _chunk_header(body)
    except (_Truncated, struct.error):
        problems.append(f'chunk at offset {pos} cut off in its header')
        return []
    if compression:
        problems.append(f'chunk at offset {pos} cut off ({compression}): not recoverable')
        return []
    events = []
    _parse_records(memoryview(body)[data_at:], events, [], 'cut-off chunk')
    problems.append(f'chunk at offset {pos} cut off by the kill: '
                    f'{sum(e[0] == "message" for e in events)} complete messages taken from it')
    stats['partial'] = sum(e[0] == 'message' for e in events)
    return events


def _channel_qos(metadata):
    """offered_qos_profiles of an MCAP channel's metadata map."""
    from rosbags.rosbag2.metadata import parse_qos
    pos, buf, found = 0, memoryview(metadata), ''
    try:
        while pos < len(buf):
            key, pos = _string(buf, pos)
            value, pos = _string(buf, pos)
            if key == 'offered_qos_profiles':
                found = value
        return parse_qos(found)
    except Exception:  # noqa: BLE001 - QoS is informative; a bag without it is still a bag
        return []


def _split_msgdef(name, text):
    sep = '\n' + '=' * 80 + '\n'
    parts = text.split(sep)
    out = [(name, parts[0])]
    for part in parts[1:]:
        head, _, body = part.partition('\n')
        if head.startswith('MSG: '):
            out.append((_msgtype(head[5:].strip()), body))
    return out


def _digest(msgtype, msgdef):
    """RIHS01 hash of a type: from the Jazzy store, else from the bag's own definition."""
    ts = typestore()
    if msgtype in ts.fielddefs:
        return ts.hash_rihs01(msgtype)
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name, body in _split_msgdef(msgtype, msgdef):
        if name not in store.fielddefs:
            types.update(get_types_from_msg(body, name))
    store.register(types)
    return store.hash_rihs01(msgtype)


def _bag_mcap(directory):
    files = sorted(directory.glob('*.mcap'))
    if not files:
        raise BagError(directory, 'no .mcap file in the directory')
    if len(files) > 1:
        named = directory / f'{directory.name}.mcap'
        if named not in files:
            raise BagError(directory, f'several .mcap files and none named {named.name}')
        return named
    return files[0]


def salvage(path, keep_original=True):
    """Repair a bag whose recorder was killed (no ``metadata.yaml``, MCAP without summary).

    Procedure: read the damaged .mcap record by record and keep every complete record: the
    complete chunks (their message indexes are not needed: the chunk is parsed), and the
    complete messages of an uncompressed chunk cut off by the kill; stop at the first record
    that is incomplete. The schemas, channels (with their offered QoS) and messages are
    written, in file order, into a new bag with rosbags' own `Writer` (so the result has a
    proper MCAP summary and a ``metadata.yaml`` computed by rosbags); the new files then
    replace the damaged one. The damaged file is kept as ``<name>.mcap.unsalvaged`` when
    `keep_original` (the bag's reader ignores it), else deleted.

    A bag that already has ``metadata.yaml`` is only checked (``already_complete=True``).
    Returns a `SalvageResult`; raises `BagError` if nothing can be recovered.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    directory = Path(path)
    if directory.is_file() and directory.suffix == '.mcap':
        directory = directory.parent
    if not directory.is_dir():
        raise BagError(path, 'not a bag directory')
    if (directory / 'metadata.yaml').exists():
        summary = bag_summary(directory)
        topics = {t: s['count'] for t, s in summary.items()}
        return SalvageResult(directory, sum(topics.values()), topics, already_complete=True)
    damaged = _bag_mcap(directory)
    problems = []
    events, stats = _scan_damaged_mcap(damaged, problems)
    tmp = Path(tempfile.mkdtemp(prefix='.salvage-', dir=directory.parent))
    try:
        new = tmp / directory.name
        writer = Writer(new, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        schemas, channels, topics, orphans = {}, {}, Counter(), 0
        try:
            for batch in events:
                for ev in batch:
                    if ev[0] == 'schema':
                        schemas[ev[1]] = ev[2:]
                    elif ev[0] == 'channel':
                        cid, sid, topic, encoding, metadata = ev[1:]
                        if cid in channels or sid not in schemas:
                            if sid not in schemas:
                                problems.append(f'channel {topic!r} without its schema: skipped')
                            continue
                        name, _enc, msgdef = schemas[sid]
                        try:
                            digest = _digest(name, msgdef)
                        except Exception as exc:  # noqa: BLE001
                            problems.append(f'type {name} of {topic!r} unknown ({exc}): skipped')
                            continue
                        qos = _channel_qos(metadata)
                        same = next((c for c in writer.connections if (c.topic, c.msgtype) ==
                                     (topic, name) and c.ext.offered_qos_profiles == qos), None)
                        channels[cid] = (same or writer.add_connection(
                            topic, name, msgdef=msgdef, rihs01=digest,
                            serialization_format=encoding, offered_qos_profiles=qos), topic)
                        topics[topic] += 0
                    else:
                        _, cid, log_time, data = ev
                        if cid not in channels:
                            orphans += 1
                            continue
                        connection, topic = channels[cid]
                        writer.write(connection, log_time, data)
                        topics[topic] += 1
            if orphans:
                problems.append(f'{orphans} messages of unknown channels skipped')
            if not channels:
                raise BagError(damaged, 'no complete chunk with the topic definitions: '
                               'nothing to recover (killed before the first flush?)')
            writer.close()
        except BaseException:
            writer.abort()
            raise
        # the new bag is complete: swap it in, metadata.yaml last (it marks a complete bag)
        original = None
        if keep_original:
            original = damaged.with_name(damaged.name + '.unsalvaged')
            n = 1
            while original.exists():
                n += 1
                original = damaged.with_name(f'{damaged.name}.unsalvaged{n}')
            os.replace(damaged, original)
        else:
            damaged.unlink()
        os.replace(new / f'{new.name}.mcap', directory / f'{directory.name}.mcap')
        os.replace(new / 'metadata.yaml', directory / 'metadata.yaml')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return SalvageResult(directory, sum(topics.values()), dict(topics), False, stats['chunks'],
                         stats['partial'], stats['size'] - stats['used'], original, problems)


# -- reading ---------------------------------------------------------------------------------
class _Bag:
    """An open rosbags Reader with every failure turned into a BagError."""

    def __init__(self, path):
        from rosbags.rosbag2 import Reader
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(path, 'does not exist')
        if self.path.is_dir() and not (self.path / 'metadata.yaml').exists():
            if list(self.path.glob('*.mcap')):
                raise BagError(path, 'no metadata.yaml: the recorder did not close the bag '
                               '(killed?); repair it with ds_testbed.recorder.salvage()')
            raise BagError(path, 'not a rosbag2 bag (no metadata.yaml)')
        try:
            self.reader = Reader(self.path)
            self.reader.open()
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 - a foreign or corrupt bag is reported, not traced
            raise BagError(path, f'unreadable ({type(exc).__name__}: {exc})') from exc

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        try:
            self.reader.close()
        except Exception:  # noqa: BLE001
            pass
        return False

    def connections(self, topics=None):
        return [c for c in self.reader.connections if topics is None or c.topic in topics]

    def messages(self, connections):
        """(connection, bag time, raw) in bag-time order; errors become BagError."""
        if not connections:
            return                       # (rosbags reads every topic for an empty list)
        it = self.reader.messages(connections=connections)
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001
                raise BagError(self.path, f'unreadable MCAP data ({type(exc).__name__}: '
                               f'{exc})') from exc
            yield item

    def deserialize(self, raw, connection):
        try:
            return typestore().deserialize_cdr(raw, connection.msgtype)
        except Exception as exc:  # noqa: BLE001
            raise BagError(self.path, f'a {connection.msgtype} message on {connection.topic} '
                           f'cannot be decoded ({type(exc).__name__}: {exc})') from exc


def _header_stamp(raw):
    """header.stamp [ns] straight from the CDR bytes of a message that starts with a Header."""
    endian = '<' if raw[1] & 1 else '>'
    return stamp_ns(*struct.unpack_from(endian + 'iI', raw, 4))


class _JointStates:
    """Decoder of sensor_msgs/JointState in little-endian CDR: (stamp ns, names, positions),
    about 10x faster than the generic deserialiser (the names block, the same in every frame of
    a topic, is decoded once). The tests compare it with rosbags. Raises ValueError for
    anything it does not handle (the caller then uses rosbags)."""

    def __init__(self):
        self._start, self._block, self._names = -1, b'', ()

    def __call__(self, raw):
        if len(raw) < 16 or raw[0] != 0 or raw[1] != 1:
            raise ValueError('not little-endian CDR')
        buf = memoryview(raw)[4:]             # alignment counts from after the encapsulation
        sec, nanosec, n = struct.unpack_from('<iII', buf, 0)
        start = 12 + n                        # past frame_id
        start += -start % 4
        block = self._block
        if start == self._start and buf[start:start + len(block)] == block:
            names, pos = self._names, start + len(block)
        else:
            (count,) = struct.unpack_from('<I', buf, start)
            pos = start + 4
            names = []
            for _ in range(count):
                pos += -pos % 4
                (n,) = struct.unpack_from('<I', buf, pos)
                if n == 0 or pos + 4 + n > len(buf):
                    raise ValueError('bad string')
                names.append(bytes(buf[pos + 4:pos + 3 + n]).decode())
                pos += 4 + n
            names = tuple(names)
            self._start, self._block, self._names = start, bytes(buf[start:pos]), names
        pos += -pos % 4
        (count,) = struct.unpack_from('<I', buf, pos)
        pos += 4
        if count:
            pos += -pos % 8
        if pos + 8 * count > len(buf):
            raise ValueError('short position array')
        values = np.frombuffer(buf, dtype='<f8', count=count, offset=pos)
        return stamp_ns(sec, nanosec), names, values


def bag_summary(path):
    """{topic: {'msgtype', 'count', 'first_ns', 'last_ns', 'qos'}} counted by reading every
    message of the bag (bag times: receive times), 'qos' the offered QoS profiles as stored."""
    from rosbags.rosbag2.metadata import dump_qos_v9
    with _Bag(path) as bag:
        out = {}
        conns = bag.connections()
        for c in conns:
            entry = out.setdefault(c.topic, {'msgtype': c.msgtype, 'count': 0, 'first_ns': None,
                                             'last_ns': None, 'qos': []})
            entry['qos'] += dump_qos_v9(getattr(c.ext, 'offered_qos_profiles', []) or [])
        for c, t, _raw in bag.messages(conns):
            entry = out[c.topic]
            entry['count'] += 1
            entry['first_ns'] = t if entry['first_ns'] is None else min(entry['first_ns'], t)
            entry['last_ns'] = t if entry['last_ns'] is None else max(entry['last_ns'], t)
        return out


def read_stamps(path, topic=SENSORS):
    """header.stamp [ns] of every message of `topic` (a type with a Header), in bag order."""
    with _Bag(path) as bag:
        conns = bag.connections({topic})
        stamps = []
        for c, _t, raw in bag.messages(conns):
            try:
                stamps.append(_header_stamp(raw))
            except (struct.error, IndexError) as exc:
                raise BagError(path, f'a message on {topic} has no readable header') from exc
        return np.asarray(stamps, dtype=np.int64)


def _configs(bag, conns):
    out = []
    for c, _t, raw in bag.messages(conns):
        try:
            body = yaml.safe_load(bag.deserialize(raw, c).data)
        except yaml.YAMLError:
            continue                                      # not one of ours: ignored
        if isinstance(body, dict):
            out.append(body)
    return out


def _joint_state(decode, bag, connection, raw):
    """(stamp ns, names, values) of a JointState: the fast decoder, rosbags' as the fallback."""
    try:
        return decode(raw)
    except (ValueError, struct.error, UnicodeDecodeError):
        msg = bag.deserialize(raw, connection)
        return stamp_to_ns(msg.header.stamp), tuple(msg.name), np.asarray(msg.position, float)


def read_bag(path):
    """The sample data of a recorded test as a `RunResult`.

    `frames`: the /testbed/sensors frames sorted by header.stamp (duplicates kept, see
    `check_sample_stamps`), `program_command`: the command with the same stamp as each frame
    (NaN where none), `fs`: the plant's (master's) configured rate, else from the stamps,
    `status`/`reason`: the master's last ``test_state`` ('unknown' if the bag has none), of
    the run id of the bag's configs (a status of another run id is not this test's),
    `statistics`: the key/values of that status (loop real-time factor, latency, misses),
    `trips`: (node, reason) of every node that reported its interlock tripped,
    `node_statistics`: {node: key/values of its last end-of-test status},
    `resolved`: {spec: (params, groups)} from the config messages (last one per spec wins).
    """
    with _Bag(path) as bag:
        sensors = bag.connections({SENSORS})
        if not sensors:
            raise BagError(path, f'no {SENSORS} topic: not a ds_testbed bag')
        for c in sensors:
            if c.msgtype != TOPIC_TYPES[SENSORS]:
                raise BagError(path, f'{SENSORS} has type {c.msgtype}, not '
                               f'{TOPIC_TYPES[SENSORS]}')
        # the run's own messages, of the recorder's run id (its config, the bag's first
        # message: `RecorderNode`): a config, a loop message or a status of another run id is
        # not this test's (the nodes failed the test as cross-talk on it); it stays in the bag
        # as it came
        configs = [body for body in _configs(bag, bag.connections({CONFIG}))
                   if isinstance(body.get('params'), dict)]
        run_id = next((body['params'].get('run_id', '') for body in configs
                       if body.get('spec') == 'recorder'),
                      configs[0]['params'].get('run_id', '') if configs else '')
        resolved = {}
        for body in configs:
            spec = body.get('spec') or body.get('node')
            if spec and body['params'].get('run_id', '') == run_id:
                resolved[str(spec)] = (body['params'], body.get('groups') or {})
        stamps, rows, channels = [], [], None
        decode = _JointStates()
        for c, _t, raw in bag.messages(sensors):
            if header_frame_id(raw) != run_id:
                continue
            stamp, names, values = _joint_state(decode, bag, c, raw)
            if channels is None:
                channels = names
            elif names != channels:
                raise BagError(path, f'sensor channels change from {list(channels)} to '
                               f'{list(names)} at stamp {stamp} ns')
            if len(values) != len(names):
                raise BagError(path, f'a sensor frame has {len(values)} values for '
                               f'{len(names)} channels')
            stamps.append(stamp)
            rows.append(values)
        if not rows:
            raise BagError(path, f'no {SENSORS} messages')
        order = np.argsort(np.asarray(stamps, dtype=np.int64), kind='stable')
        stamps = np.asarray(stamps, dtype=np.int64)[order]
        frames = np.vstack(rows)[order]

        commands = {}
        decode = _JointStates()
        for c, _t, raw in bag.messages(bag.connections({PROGRAM_COMMAND})):
            if header_frame_id(raw) != run_id:
                continue
            stamp, names, values = _joint_state(decode, bag, c, raw)
            i = names.index('amd') if 'amd' in names else 0
            if i < len(values):
                commands[stamp] = float(values[i])
        program_command = np.array([commands.get(int(s), math.nan) for s in stamps])

        status, reason = 'unknown', 'no end-of-test status of the master in the bag'
        statistics = {}
        trips = {}
        finals = {}
        for c, _t, raw in bag.messages(bag.connections({DIAGNOSTICS})):
            for st in bag.deserialize(raw, c).status:
                values = {kv.key: kv.value for kv in st.values}
                if values.get('run_id', '') != run_id:
                    continue
                if values.get('test_state') in END_STATES:
                    finals[st.name] = values
                if st.name in MASTERS and values.get('test_state') in ('finished', 'failed'):
                    status, reason, statistics = values['test_state'], st.message, values
                if values.get('interlock') == 'tripped':
                    trips.setdefault(st.name, values.get('reason') or st.message)

    fs = None
    for spec in (*MASTERS, *sorted(resolved)):
        value = resolved.get(spec, ({}, {}))[0].get('fs')
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
            fs = float(value)
            break
    if fs is None:
        fs = _fs_from_stamps(stamps)
    return RunResult(channels, frames, program_command, fs, status, reason, resolved,
                     statistics, tuple(trips.items()), finals)


def _fs_from_stamps(stamps):
    """Sample rate from the stamps: the number of sample periods (median step, robust to gaps)
    over the whole span, so the ns rounding of single steps does not bias it."""
    uniq = np.unique(stamps)
    if len(uniq) < 2:
        return math.nan
    span = int(uniq[-1] - uniq[0])
    periods = round(span / float(np.median(np.diff(uniq))))
    return round(periods * 1e9 / span, 6)      # a configured rate has a few decimals


# -- checks ----------------------------------------------------------------------------------
def check_sample_stamps(stamps_ns, fs, start=0, tolerance_ns=0, limit=10, gaps=True):
    """Problems of a topic's sample stamps (one message per sample expected): stamps off the
    sample grid t_k = k/fs, samples recorded more than once, missing samples (gaps; not with
    `gaps` False), a first sample other than `start` (None: not checked), stamps out of order.
    An empty list means one message per sample from `start` to the last one. At most `limit`
    items of each kind are listed, then a count of the rest."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    if stamps.size == 0:
        return ['no samples']
    problems = []

    def listed(kind, items):
        problems.extend(items[:limit])
        if len(items) > limit:
            problems.append(f'... and {len(items) - limit} more {kind}')

    ks = np.array([sample_index(int(s), fs) for s in stamps], dtype=np.int64)
    off = [f'stamp {int(s)} ns is {int(s) - sample_time_ns(int(k), fs)} ns off sample {int(k)}'
           for s, k in zip(stamps, ks)
           if abs(int(s) - sample_time_ns(int(k), fs)) > tolerance_ns]
    listed('stamps off the sample grid', off)
    back = np.flatnonzero(np.diff(ks) < 0)
    if back.size:
        problems.append(f'{back.size} stamps out of order (first: sample {int(ks[back[0] + 1])} '
                        f'after {int(ks[back[0]])})')
    uniq, counts = np.unique(ks, return_counts=True)
    listed('duplicated samples', [f'sample {int(k)} recorded {int(n)} times'
                                  for k, n in zip(uniq, counts) if n > 1])
    if start is not None and uniq[0] != start:
        problems.append(f'first sample is {int(uniq[0])}, not {start}' +
                        (f' ({int(uniq[0]) - start} missing at the start)'
                         if uniq[0] > start else ''))
    steps = np.diff(uniq) if gaps else np.empty(0, dtype=np.int64)
    listed('gaps', [f'samples {int(uniq[i]) + 1}..{int(uniq[i + 1]) - 1} missing '
                    f'({int(steps[i]) - 1})' for i in np.flatnonzero(steps > 1)])
    return problems


def check_bag(path, fs=None, command_gaps=True, frame_gaps=True):
    """`check_sample_stamps` of each loop topic of the bag that has messages (fs from the bag's
    config unless given), each problem prefixed with its topic. `command_gaps` False: samples
    without a command are not problems (the wall clock, where a late command is skipped and
    the last one held; the master counts them). `frame_gaps` False: nor samples without a
    sensor frame (the rig, whose lost frames the bridge counts and never publishes)."""
    fs = read_bag(path).fs if fs is None else fs
    problems = []
    for topic in (SENSORS, PROGRAM_COMMAND, VALVE_COMMAND):
        stamps = read_stamps(path, topic)
        if topic == SENSORS:
            problems += [f'{topic}: {p}' for p in check_sample_stamps(stamps, fs,
                                                                      gaps=frame_gaps)]
        elif stamps.size:
            problems += [f'{topic}: {p}' for p in check_sample_stamps(
                stamps, fs, start=0 if command_gaps else None, gaps=command_gaps)]
    return problems
