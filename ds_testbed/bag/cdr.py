"""CDR, the bytes of a message as DDS and the bag carry them: the rosbags Jazzy type store for
any message, and fast decoders of the two things the bag tools read from every loop message
(the header's stamp, and a whole sensor_msgs/JointState)."""
import functools
import struct

import numpy as np

from ..timing import stamp_ns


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


def header_stamp(raw):
    """header.stamp [ns] straight from the CDR bytes of a message that starts with a Header."""
    endian = '<' if raw[1] & 1 else '>'
    return stamp_ns(*struct.unpack_from(endian + 'iI', raw, 4))


class JointStateDecoder:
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
