"""Writing a bag (`BagWriter`): a rosbag2 directory, version 9, MCAP storage, written with
rosbags and the Jazzy type store, so ``ros2 bag info``/``play`` and rosbags read it. Messages
are stored as the CDR bytes received by the recorder's raw subscriptions; the bag timestamp of a
message is its receive time (``time.time_ns()`` in the recorder), the sample time is the
message's ``header.stamp``.

Durability (docs/ros_notes.md section 4): rosbags writes ``metadata.yaml`` and the MCAP summary
only in ``close()``, and keeps the current chunk (up to 1 MiB) in memory. `BagWriter.flush`
closes the pending chunk and flushes the file, so a SIGKILL loses at most the messages since the
last flush; `salvage` (`ds_testbed.bag.salvage`) turns such a bag back into a readable one."""
from pathlib import Path


from ds_sim.params import ParameterError
from ..timing import split_ns
from .cdr import BagError, typestore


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
