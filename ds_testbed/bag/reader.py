"""Reading a bag into a `RunResult` (`read_bag`), per-topic counts (`bag_summary`), the stamps
of a topic (`read_stamps`), and the sample-clock checks (`check_sample_stamps`, `check_bag`)."""
import math
import struct
from pathlib import Path

import numpy as np
import yaml

from ..result import RunResult
from ..timing import sample_index, sample_time_ns, stamp_to_ns
from ..topics import (CONFIG, DIAGNOSTICS, END_STATES, MASTERS, PROGRAM_COMMAND, SENSORS,
                     TOPIC_TYPES, VALVE_COMMAND, header_frame_id)
from .cdr import BagError, JointStateDecoder, header_stamp, typestore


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
                               '(killed?); repair it with ds_testbed.bag.salvage()')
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
                stamps.append(header_stamp(raw))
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
        decode = JointStateDecoder()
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
        decode = JointStateDecoder()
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
