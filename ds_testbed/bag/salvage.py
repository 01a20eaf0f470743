"""Repair of a bag whose recorder was killed (`salvage`): the MCAP file is parsed record by
record up to its last whole message, and written again as a complete bag beside the original."""
import dataclasses
import os
import shutil
import struct
import tempfile
import zlib
from collections import Counter
from pathlib import Path


from .cdr import BagError, typestore
from .reader import bag_summary
from .writer import _msgtype


_MCAP_MAGIC = b'\x89MCAP0\r\n'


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
