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
        if not isinstance(raw, (bytes, bytearray)):
            raw = memoryview(raw).cast('B')
        # offsets count from after the 4-byte encapsulation, as CDR's alignment does; the
        # positions are a view into `raw`; the names block is compared as bytes (a memoryview
        # slice compared with bytes goes item by item: 25 us for the laminar box's 133 names,
        # against 1 us)
        sec, nanosec, n = struct.unpack_from('<iII', raw, 4)
        start = 12 + n                        # past frame_id
        start += -start % 4
        block = self._block
        if start == self._start and bytes(raw[4 + start:4 + start + len(block)]) == block:
            names, pos = self._names, start + len(block)
        else:
            (count,) = struct.unpack_from('<I', raw, 4 + start)
            pos = start + 4
            names = []
            for _ in range(count):
                pos += -pos % 4
                (n,) = struct.unpack_from('<I', raw, 4 + pos)
                if n == 0 or pos + 4 + n > len(raw) - 4:
                    raise ValueError('bad string')
                names.append(bytes(raw[8 + pos:7 + pos + n]).decode())
                pos += 4 + n
            names = tuple(names)
            self._start, self._block, self._names = start, bytes(raw[4 + start:4 + pos]), names
        pos += -pos % 4
        (count,) = struct.unpack_from('<I', raw, 4 + pos)
        pos += 4
        if count:
            pos += -pos % 8
        if pos + 8 * count > len(raw) - 4:
            raise ValueError('short position array')
        values = np.frombuffer(raw, dtype='<f8', count=count, offset=4 + pos)
        return stamp_ns(sec, nanosec), names, values


class JointStateEncoder:
    """sensor_msgs/JointState in little-endian CDR, the bytes rclpy's serialiser writes, for a
    publisher whose frames keep their `names` and `frame_id` and carry positions only (a
    sensor frame): the fixed part is laid out once, each frame only writes its stamp and its
    values (``publisher.publish(bytes)``; 2-3 against rclpy's 45-50 us per frame here)."""

    def __init__(self, names, frame_id=''):
        def string(text, pos):
            data = text.encode() + b'\0'
            pad = -pos % 4
            return b'\0' * pad + struct.pack('<I', len(data)) + data
        head = string(frame_id, 8)                    # after sec and nanosec
        body = b'\0' * (-(8 + len(head)) % 4) + struct.pack('<I', len(names))
        for name in names:
            body += string(name, 8 + len(head) + len(body))
        pos = 8 + len(head) + len(body)
        body += b'\0' * (-pos % 4) + struct.pack('<I', len(names))
        pos = 8 + len(head) + len(body)
        body += b'\0' * (-pos % 8 if names else 0)
        self._offset = 4 + 8 + len(head) + len(body)   # of the first position
        self._buf = bytearray(b'\x00\x01\x00\x00' + bytes(8) + head + body +
                              bytes(8 * len(names)) + bytes(8))  # velocity, effort: empty
        self._width = 8 * len(names)

    def __call__(self, ns, values):
        """The bytes of the frame at `ns` [sample time] with `values` (float64, one per
        name)."""
        buf = self._buf
        struct.pack_into('<iI', buf, 4, *divmod(ns, 1_000_000_000))
        data = np.asarray(values, dtype='<f8').tobytes()
        if len(data) != self._width:
            raise ValueError(f'{len(data) // 8} values for {self._width // 8} names')
        buf[self._offset:self._offset + self._width] = data
        return bytes(buf)
