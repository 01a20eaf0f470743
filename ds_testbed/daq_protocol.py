"""The link between the hardware bridge and the rig's real-time target (docs/daq_protocol.md).

A packet is a fixed little-endian header, ``count`` float64 values, an optional UTF-8 text and
a CRC-32 of everything before it::

    magic 'DSTB' | version u16 | type u8 | flags u8 | sequence u32 | sample i64 |
    time_ns i64 | aux i64 | count u16 | text_length u16 | values f64[count] | text | crc32 u32

Sensor frames go from the rig each tick (values: the channels in volts, then the program
command in volts that the rig applies from this tick on; `aux` = the sample index of the frame
that command answered, -1 for none); command frames go back echoing the sample index of the
frame they answer (values: the program command in volts). The hello and its answer carry the
rig's description (fs, channels, calibrations, the I/O latencies and filter order it supports,
the table record's length and fingerprint). Before START the bridge sends the `LinkSetup`
(CONFIGURE): the I/O latency d, the interlock's limits, and for ``controller_location:
target`` the DS filter, which the target acknowledges (ACK, echoing the filter's checksum and
identifier) or refuses (REFUSED, with the reason). `Transport` is the small interface a TCP,
shared-memory or vendor link would implement; `UdpTransport` is the one we have.

An authenticated link (`AuthenticatedTransport`, a `LinkKey` that the lab provisions in a file
only its owner can read) appends to every datagram a 16-byte HMAC-SHA256 tag of the session's
nonces and the datagram: the bridge's nonce in its HELLO (`aux`), the target's in its
DESCRIPTION (`time_ns`); HELLO and DESCRIPTION themselves are tagged without a session.
"""
import dataclasses
import hmac
import math
import os
import secrets
import socket
import struct
import time
import zlib

import numpy as np

from ds_sim.units import G, INCH, LB, PSI

__all__ = ['VERSION', 'HELLO', 'DESCRIPTION', 'START', 'STOP', 'SENSORS', 'COMMAND', 'END',
           'CONFIGURE', 'ACK', 'REFUSED', 'Packet', 'LinkSetup', 'TargetFilter', 'ramp_in_gain',
           'ProtocolError',
           'VersionMismatch', 'encode', 'decode', 'RigDescription',
           'TABLE_3_2', 'COMMAND_CALIBRATION', 'RECORD_CHECK_SAMPLES', 'record_fingerprint',
           'Transport', 'UdpTransport', 'LinkKey', 'AuthenticatedTransport', 'new_nonce',
           'session_of', 'TAG_SIZE', 'MAX_UNAUTHENTICATED']

VERSION = 2
MAGIC = b'DSTB'
HEADER = struct.Struct('<4sHBBIqqqHH')
CRC = struct.Struct('<I')
MAX_PACKET = 65507                       # the largest UDP payload
# Linux's SO_TIMESTAMPNS (Python's socket module does not name it): the kernel stamps each
# datagram with its CLOCK_REALTIME receive time, which recvmsg hands over beside it
SO_TIMESTAMPNS = getattr(socket, 'SO_TIMESTAMPNS', 35)
_TIMESPEC = struct.Struct('qq')
_STAMP_SPACE = socket.CMSG_SPACE(_TIMESPEC.size)

HELLO, DESCRIPTION, START, STOP, SENSORS, COMMAND, END, CONFIGURE, ACK, REFUSED = range(1, 11)
TYPE_NAMES = {HELLO: 'hello', DESCRIPTION: 'description', START: 'start', STOP: 'stop',
              SENSORS: 'sensors', COMMAND: 'command', END: 'end', CONFIGURE: 'configure',
              ACK: 'ack', REFUSED: 'refused'}

# Table 3.2, in SI units per volt (the valve command is read back in volts)
TABLE_3_2 = {'lvdt': 0.4 * INCH, 'delta_p': 498.8 * PSI, 'amd_accel': G, 'ps_accel': G,
             'table_accel': G, 'valve_command': 1.0, 'load_cell': 1000 * LB}
COMMAND_CALIBRATION = TABLE_3_2['lvdt']  # m/V: the MTS 458 program command is in LVDT volts
RECORD_CHECK_SAMPLES = 16384             # samples of the table record in its fingerprint


class ProtocolError(ValueError):
    """A packet that is not one of ours, damaged, or of another protocol version."""


class VersionMismatch(ProtocolError):
    """A well-formed packet of another protocol version."""


@dataclasses.dataclass
class Packet:
    type: int
    sequence: int = 0
    sample: int = 0
    time_ns: int = 0
    aux: int = 0
    values: tuple = ()
    text: str = ''
    flags: int = 0
    version: int = VERSION


def encode(packet):
    text = packet.text.encode('utf-8')
    values = np.asarray(packet.values, dtype='<f8')
    body = HEADER.pack(MAGIC, packet.version, packet.type, packet.flags,
                       packet.sequence & 0xFFFFFFFF, packet.sample, packet.time_ns, packet.aux,
                       len(values), len(text)) + values.tobytes() + text
    return body + CRC.pack(zlib.crc32(body))


def decode(data, version=VERSION):
    """Packet from bytes; `ProtocolError` says what is wrong (never another exception).
    `version`: the only protocol version accepted (None: any, for a hello)."""
    if len(data) < HEADER.size + CRC.size:
        raise ProtocolError(f'{len(data)} bytes: shorter than a header')
    magic, ver, kind, flags, seq, sample, time_ns, aux, count, text_len = \
        HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f'magic {magic!r}, not {MAGIC!r}: not a ds_testbed packet')
    size = HEADER.size + 8 * count + text_len + CRC.size
    if len(data) != size:
        raise ProtocolError(f'{len(data)} bytes where the header says {size}')
    if CRC.unpack_from(data, size - CRC.size)[0] != zlib.crc32(data[:size - CRC.size]):
        raise ProtocolError('checksum mismatch')
    if version is not None and ver != version:
        raise VersionMismatch(f'protocol version {ver}, this side speaks {version}')
    if kind not in TYPE_NAMES:
        raise ProtocolError(f'unknown packet type {kind}')
    values = np.frombuffer(data, dtype='<f8', count=count, offset=HEADER.size)
    try:
        text = bytes(data[HEADER.size + 8 * count:size - CRC.size]).decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ProtocolError(f'text is not UTF-8 ({exc})') from None
    return Packet(kind, seq, sample, time_ns, aux, tuple(values.tolist()), text, flags, ver)


def record_fingerprint(table):
    """(length, CRC-32 of the first `RECORD_CHECK_SAMPLES` samples as float64): how the bridge
    checks that the rig plays the record the signal generator streams."""
    head = np.asarray(table[:RECORD_CHECK_SAMPLES], dtype='<f8')
    return len(table), zlib.crc32(head.tobytes())


@dataclasses.dataclass(frozen=True)
class RigDescription:
    """What the rig says of itself in its DESCRIPTION packet."""

    fs: float
    channels: tuple
    calibration: tuple          # SI unit per volt, per channel
    offset: tuple               # volts, per channel: SI = calibration * (volts - offset)
    command_calibration: float  # m/V of the program command
    record_samples: int
    record_crc: int
    max_latency: int = 1        # the largest I/O latency d [samples] the link supports (>= 1)
    filter_states: int = 0      # the largest DS filter the target runs (states; 0: none) ...
    filter_latency: int = 0     # ... and the samples between its frame and its command acting

    def packet(self):
        values = (self.fs, self.command_calibration, self.max_latency, self.filter_states,
                  self.filter_latency, *self.calibration, *self.offset)
        return Packet(DESCRIPTION, sample=self.record_samples, aux=self.record_crc,
                      values=values, text=','.join(self.channels))

    @classmethod
    def from_packet(cls, packet):
        channels = tuple(packet.text.split(',')) if packet.text else ()
        n = len(channels)
        if len(packet.values) != 5 + 2 * n:
            raise ProtocolError(f'description of {n} channels carries {len(packet.values)} '
                                f'values, expected {5 + 2 * n}')
        v = packet.values
        return cls(v[0], channels, tuple(v[5:5 + n]), tuple(v[5 + n:]), v[1], packet.sample,
                   packet.aux, int(v[2]), int(v[3]), int(v[4]))

    def mismatches(self, fs, channels, calibration, offset, command_calibration):
        """What disagrees with the bridge's configuration, one line each (empty: agreed)."""
        out = []
        if self.fs != fs:
            out.append(f'sample rate: rig {self.fs:g} Hz, bridge fs = {fs:g} Hz')
        if tuple(channels) != self.channels:
            out.append(f'channels: rig sends {len(self.channels)} {list(self.channels)}, '
                       f'the rig description expects {len(channels)} {list(channels)}')
            return out
        for name, rig, ours in zip(channels, self.calibration, calibration):
            if not math.isclose(rig, ours, rel_tol=1e-9):
                out.append(f'calibration.{name}: rig {rig:.9g}, bridge {ours:.9g} per V')
        for name, rig, ours in zip(channels, self.offset, offset):
            if not math.isclose(rig, ours, rel_tol=1e-9, abs_tol=1e-12):
                out.append(f'offset.{name}: rig {rig:.9g} V, bridge {ours:.9g} V')
        if not math.isclose(self.command_calibration, command_calibration, rel_tol=1e-9):
            out.append(f'calibration.program_command: rig {self.command_calibration:.9g}, '
                       f'bridge {command_calibration:.9g} m/V')
        return out


def ramp_in_gain(k, ramp_in):
    """The command's gain at sample k, ramped in linearly over `ramp_in` samples (0: none).
    The bridge, the target and the in-process rig all use this one, so that the target's
    commands equal the bridge's shadow of them bit for bit."""
    return 1.0 if ramp_in <= 0 else min(1.0, k / ramp_in)


@dataclasses.dataclass(frozen=True)
class TargetFilter:
    """The DS filter run on the target (``controller_location: target``): the discrete state
    space of `ds_controller.filter.DiscreteFilter` (float64, dt = 1/fs), the channel it reads
    (its index in the rig's channel list) and whether the AMD reference of the record is added;
    `identifier` names the design (the target echoes it)."""

    A: tuple                    # n x n, row-major
    B: tuple                    # n
    C: tuple                    # n
    D: float
    input: int
    use_reference: bool
    identifier: str

    @property
    def states(self):
        return len(self.B)


@dataclasses.dataclass(frozen=True)
class LinkSetup:
    """The CONFIGURE packet, sent before START: the I/O latency d (the command answering frame
    k acts from tick k + d), the interlock's `SafetyLimits` (stroke, rate, force, ramp_time)
    that the target applies too (its ramp to zero on STOP takes ramp_time), the command's
    ramp-in [samples], the ticks without a fresh command after which the target ramps down on
    its own (a link that died both ways), the DS filter for ``controller_location:
    target`` (None: the graph sends the commands), and whether the bridge is in bench mode
    (a target refuses limits beyond its rating otherwise)."""

    latency: int
    limits: tuple               # stroke [m], rate [m/s], force [N], ramp_time [s]
    ramp_in: float = 0.0        # samples
    max_held: int = 2 ** 31
    filter: TargetFilter = None
    bench: bool = False         # limits beyond the target's rating asked for (flag bit 0)

    def values(self):
        f = self.filter
        head = (self.latency, *self.limits, self.ramp_in, self.max_held)
        if f is None:
            return head + (-1,)
        return head + (f.states, f.input, float(f.use_reference), *f.A, *f.B, *f.C, f.D)

    def checksum(self):
        """CRC-32 of the values as float64: what the target verifies and echoes."""
        return zlib.crc32(np.asarray(self.values(), dtype='<f8').tobytes())

    def packet(self):
        return Packet(CONFIGURE, aux=self.checksum(), values=self.values(),
                      text=self.filter.identifier if self.filter else '', flags=int(self.bench))

    @classmethod
    def from_packet(cls, packet):
        """The setup of a CONFIGURE packet; `ProtocolError` if its layout or its checksum
        (`aux`) is wrong."""
        v = packet.values
        if len(v) < 8:
            raise ProtocolError(f'configure carries {len(v)} values, at least 8 expected')
        if zlib.crc32(np.asarray(v, dtype='<f8').tobytes()) != packet.aux:
            raise ProtocolError('filter checksum mismatch: the setup is not loaded')
        latency, limits, ramp_in, max_held, n = int(v[0]), tuple(v[1:5]), v[5], int(v[6]), \
            int(v[7])
        bench = bool(packet.flags & 1)
        if n < 0:
            return cls(latency, limits, ramp_in, max_held, bench=bench)
        a, b, c = 10 + n * n, 10 + n * n + n, 10 + n * n + 2 * n
        if len(v) != c + 1:
            raise ProtocolError(f'configure of a {n}-state filter carries {len(v)} values, '
                                f'expected {c + 1}')
        return cls(latency, limits, ramp_in, max_held,
                   TargetFilter(v[10:a], v[a:b], v[b:c], v[c], int(v[8]), bool(v[9]),
                                packet.text), bench)


class Transport:
    """A datagram link to one peer: `send(bytes)`, `receive(timeout) -> bytes or None`,
    `close()`, and `lock_peer()` (a target's: from now on only the peer of the session; a link
    whose peer is fixed already keeps this no-op). `session`: the session's nonces
    (`session_of`), which an authenticated link tags with; `unauthenticated`: the datagrams it
    dropped for a wrong tag; `arrived_ns`: the kernel's receive time of the last datagram
    `receive` returned [ns, CLOCK_REALTIME], or None on a link without one. Implementations
    must allow `send` and `receive` from two threads."""

    session = b''
    unauthenticated = 0
    arrived_ns = None

    def lock_peer(self):
        pass

    def send(self, data):
        raise NotImplementedError

    def receive(self, timeout):
        raise NotImplementedError

    def close(self):
        raise NotImplementedError


class UdpTransport(Transport):
    """UDP on `bind` (host, port; port 0 = ephemeral). With a `peer` the socket is connected
    to it: `send` goes there and the kernel drops datagrams from anyone else. A server
    (``peer=None``) answers whoever sent it the last datagram until `lock_peer`: from then on
    it answers that peer only and drops (and counts in `foreign`) datagrams from any other
    address."""

    def __init__(self, bind=('127.0.0.1', 0), peer=None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        except OSError:
            pass                            # not Linux: arrived_ns stays None
        self.sock.bind(bind)
        if peer is not None:
            self.sock.connect(peer)
        self.peer = peer
        self._server = peer is None
        self.foreign = 0
        self.address = self.sock.getsockname()

    def send(self, data):
        if self.peer is not None:
            try:
                self.sock.sendto(data, self.peer)
            except OSError:
                pass                        # e.g. ICMP port unreachable: like a lost datagram

    def receive(self, timeout):
        self.sock.settimeout(timeout)
        while True:
            try:
                data, ancillary, _, sender = self.sock.recvmsg(MAX_PACKET, _STAMP_SPACE)
            except (socket.timeout, BlockingIOError):
                return None
            except ConnectionRefusedError:
                continue                    # the peer's port is closed: keep listening
            except OSError:
                return None                 # closed under us
            if self._server:
                self.peer = sender
            elif sender != self.peer:
                self.foreign += 1           # a locked server: not the peer of the session
                continue
            self.arrived_ns = None
            for level, kind, raw in ancillary:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and \
                        len(raw) >= _TIMESPEC.size:
                    seconds, nanoseconds = _TIMESPEC.unpack_from(raw)
                    self.arrived_ns = seconds * 1_000_000_000 + nanoseconds
            return data

    def lock_peer(self):
        """A server: from now on only the current peer (the sender of the last datagram)."""
        self._server = False

    def close(self):
        self.sock.close()



TAG_SIZE = 16                             # bytes of HMAC-SHA256 kept
MAX_UNAUTHENTICATED = 10   # datagrams with a wrong tag that end a session (either side): no glitch


def new_nonce():
    """A session nonce: 64 random bits, as the signed i64 of a packet field."""
    return int.from_bytes(secrets.token_bytes(8), 'little', signed=True)


def session_of(bridge_nonce, target_nonce):
    """The session the tags of a link are computed with, from the two sides' nonces."""
    return struct.pack('<qq', bridge_nonce, target_nonce)


class LinkKey:
    """The shared secret of an authenticated rig link: at least 16 bytes, written as hex
    digits in a file that only its owner can read (``python3 -c "import secrets;
    print(secrets.token_hex(32))" > rig.key; chmod 600 rig.key``)."""

    def __init__(self, secret):
        if len(secret) < 16:
            raise ValueError(f'a link key of {len(secret)} bytes: at least 16')
        self._secret = bytes(secret)

    @classmethod
    def from_file(cls, path):
        """The key in `path`; ValueError says what is wrong (mode, format, length)."""
        mode = os.stat(path).st_mode & 0o777
        if mode & 0o077:
            raise ValueError(f'link key file {path} has mode {mode:o}: others can read it '
                             f'(chmod 600 {path})')
        with open(path, encoding='ascii') as stream:
            text = stream.read().strip()
        try:
            return cls(bytes.fromhex(text))
        except ValueError:
            raise ValueError(f'link key file {path}: not hex digits of at least 16 bytes') \
                from None

    def tag(self, session, data):
        return hmac.new(self._secret, session + data, 'sha256').digest()[:TAG_SIZE]


def _handshake(data):
    """HELLO and DESCRIPTION: tagged without a session (they carry its nonces)."""
    return len(data) > HEADER.size and data[6] in (HELLO, DESCRIPTION)


class AuthenticatedTransport(Transport):
    """`transport` with every datagram tagged under `key` (`LinkKey`) and the `session`; a
    datagram with a wrong or missing tag is dropped and counted in `unauthenticated`."""

    def __init__(self, transport, key):
        self.transport, self.key = transport, key
        self.session = b''
        self.unauthenticated = 0

    @property
    def address(self):
        return self.transport.address

    @property
    def foreign(self):
        return self.transport.foreign

    @property
    def arrived_ns(self):
        return self.transport.arrived_ns

    def _tag(self, data):
        return self.key.tag(b'' if _handshake(data) else self.session, data)

    def send(self, data):
        self.transport.send(data + self._tag(data))

    def receive(self, timeout):
        deadline = time.monotonic() + timeout
        while True:
            data = self.transport.receive(max(0.0, deadline - time.monotonic()))
            if data is None:
                return None
            body = data[:-TAG_SIZE]
            if len(data) > TAG_SIZE and hmac.compare_digest(data[-TAG_SIZE:], self._tag(body)):
                return body
            self.unauthenticated += 1
            if time.monotonic() >= deadline:
                return None

    def lock_peer(self):
        self.transport.lock_peer()

    def close(self):
        self.transport.close()
