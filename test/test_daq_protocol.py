"""The DAQ link protocol and the rig model, without ROS."""
import struct
import time
import zlib

import numpy as np
import pytest

from ds_testbed.daq_emulator import (DaqEmulator, FaultPlan, RigModel, _Sender,
                                     run_rig_in_process)
from ds_testbed.daq_protocol import (ACK, COMMAND, DESCRIPTION, HELLO, REFUSED, SENSORS,
                                     AuthenticatedTransport, LinkKey,
                                     TABLE_3_2, VERSION, LinkSetup, Packet, ProtocolError,
                                     RigDescription, TargetFilter, Transport, UdpTransport,
                                     decode, encode)
from ds_testbed.metrics import nrmse_j2
from ds_testbed.report import ds_metrics
from ds_testbed.runner import resolve_scenario, run_scenario

from helpers import CONFIG, scenario_file


def test_a_packet_round_trips_bit_exactly():
    values = (0.1, -2.5e6, float('inf'), 1e-300, -0.0)
    p = Packet(SENSORS, sequence=7, sample=123456789, time_ns=120563465820, aux=123456788,
               values=values, text='lvdt,delta_p')
    data = encode(p)
    assert len(data) == 40 + 8 * len(values) + len('lvdt,delta_p') + 4
    q = decode(data)
    assert (q.type, q.sequence, q.sample, q.time_ns, q.aux, q.text) == \
        (SENSORS, 7, 123456789, 120563465820, 123456788, 'lvdt,delta_p')
    assert np.array_equal(np.array(q.values), np.array(values))
    assert np.isnan(decode(encode(Packet(COMMAND, values=(float('nan'),)))).values[0])


def test_the_header_layout_is_the_documented_one():
    data = encode(Packet(COMMAND, sequence=1, sample=5, time_ns=4882813, values=(0.25,)))
    magic, version, kind, flags, seq, sample, t, aux, count, text = \
        struct.unpack_from('<4sHBBIqqqHH', data)
    assert (magic, version, kind, seq, sample, t, count, text) == \
        (b'DSTB', VERSION, COMMAND, 1, 5, 4882813, 1, 0)
    assert struct.unpack_from('<d', data, 40)[0] == 0.25
    assert struct.unpack_from('<I', data, 48)[0] == zlib.crc32(data[:48])


@pytest.mark.parametrize('damage,match', [
    (lambda d: d[:20], 'shorter than a header'),
    (lambda d: b'XXXX' + d[4:], 'magic'),
    (lambda d: d + b'\0', 'header says'),
    (lambda d: d[:-1] + bytes([d[-1] ^ 1]), 'checksum'),
    (lambda d: d[:45] + bytes([d[45] ^ 0x10]) + d[46:], 'checksum'),
])
def test_a_damaged_packet_is_refused_with_a_reason(damage, match):
    data = encode(Packet(SENSORS, sample=3, values=(1.0, 2.0)))
    with pytest.raises(ProtocolError, match=match):
        decode(damage(data))


def test_another_protocol_version_is_refused_by_number():
    data = encode(Packet(SENSORS, version=VERSION + 1))
    with pytest.raises(ProtocolError, match=f'version {VERSION + 1}, this side speaks '
                       f'{VERSION}'):
        decode(data)


def test_random_bytes_never_raise_anything_but_protocol_error():
    rng = np.random.default_rng(1)
    good = encode(Packet(SENSORS, sample=9, values=tuple(range(7)), text='a,b'))
    for i in range(3000):
        if i % 2:
            data = rng.bytes(int(rng.integers(0, 200)))
        else:                                      # a valid packet with a few bytes changed
            buf = bytearray(good)
            for j in rng.integers(0, len(buf), size=int(rng.integers(1, 4))):
                buf[j] = int(rng.integers(0, 256))
            data = bytes(buf)
        try:
            decode(data)
        except ProtocolError:
            pass


def test_rig_description_round_trips_and_names_each_mismatch():
    channels = ('lvdt', 'delta_p', 'ps_accel')
    cal = tuple(TABLE_3_2[c] for c in channels)
    d = RigDescription(1024.0, channels, cal, (0.0, 0.01, 0.0), 0.01016, 4096, 12345)
    back = RigDescription.from_packet(decode(encode(d.packet())))
    assert back == d
    assert d.mismatches(1024.0, channels, cal, (0.0, 0.01, 0.0), 0.01016) == []
    problems = d.mismatches(2048.0, channels, (0.02,) + cal[1:], (0.0, 0.0, 0.0), 0.02)
    assert any('sample rate' in p for p in problems)
    assert any('calibration.lvdt' in p for p in problems)
    assert any('offset.delta_p' in p for p in problems)
    assert any('calibration.program_command' in p for p in problems)
    problems = d.mismatches(1024.0, channels[:2], cal[:2], (0.0, 0.0), 0.01016)
    assert problems and 'rig sends 3' in problems[0] and 'expects 2' in problems[0]


def test_udp_transport_on_loopback_answers_its_last_sender():
    server = UdpTransport()
    client = UdpTransport(peer=server.address)
    try:
        client.send(b'ping')
        assert server.receive(2.0) == b'ping'
        server.send(b'pong')
        assert client.receive(2.0) == b'pong'
        assert client.receive(0.01) is None
    finally:
        server.close()
        client.close()


def test_udp_transport_stamps_a_datagram_with_its_kernel_receive_time():
    """arrived_ns is when the datagram reached the socket, not when it was read: a receiver
    that reads 0.3 s late (a loaded machine) still gets the time it came, to the ms."""
    server = UdpTransport()
    client = AuthenticatedTransport(UdpTransport(peer=server.address), LinkKey(bytes(16)))
    try:
        sent_ns = time.time_ns()
        client.transport.send(b'x' * 8)
        time.sleep(0.3)
        assert server.receive(2.0) == b'x' * 8
        read_ns = time.time_ns()
        assert sent_ns - 1e6 <= server.arrived_ns <= sent_ns + 0.1e9 < read_ns - 0.1e9
        server.send(b'y' * 8 + LinkKey(bytes(16)).tag(b'', b'y' * 8))
        assert client.receive(2.0) == b'y' * 8
        assert client.arrived_ns == client.transport.arrived_ns >= read_ns - 1e6
    finally:
        server.close()
        client.close()


class _Collect:
    def __init__(self):
        self.sent = []

    def send(self, data):
        self.sent.append(data)


def test_fault_sender_does_what_its_counts_say():
    out = _Collect()
    sender = _Sender(out, FaultPlan(drop=0.1, duplicate=0.1, reorder=0.1, corrupt=0.1,
                                    stop_at=0.5, stop_for=0.25, seed=3), fs=1000.0)
    for k in range(2000):
        sender.send(k, encode(Packet(SENSORS, sample=k)), now=k / 1000.0)
    sender.flush()
    c = sender.counts
    assert c['silenced'] == 250
    assert len(out.sent) == c['sent'] == 2000 - 250 - c['dropped'] + c['duplicated']
    damaged = 0
    samples = []
    for data in out.sent:
        try:
            samples.append(decode(data).sample)
        except ProtocolError:
            damaged += 1
    assert c['corrupted'] <= damaged <= c['corrupted'] + c['duplicated']   # a copy of one
    assert not any(500 <= k < 750 for k in samples)
    backwards = sum(1 for a, b in zip(samples, samples[1:]) if b < a)
    assert 0 < backwards <= c['reordered']
    assert 0.05 < c['dropped'] / 1750 < 0.15


def test_fault_plan_refuses_a_rate_outside_0_1():
    from ds_sim.params import ParameterError
    with pytest.raises(ParameterError, match='drop'):
        FaultPlan(drop=1.5)


def test_rig_model_with_one_substep_and_no_latency_is_plant_sim():
    """RigModel stepping the analog loop once per sample is the simulated plant and hydraulic
    controller of the in-process runner: frames equal when it gets the same commands."""
    resolved = resolve_scenario(CONFIG / 'ds_default.yaml')
    ref = run_scenario(CONFIG / 'ds_default.yaml', resolved)
    model = RigModel(resolved, substeps=1)
    frames = [model.reset()]
    for k in range(2000):
        frames.append(model.step(ref.program_command[k]).copy())
    frames = np.array(frames)
    scale = np.max(np.abs(ref.frames[:2001]), axis=0) + 1e-30
    assert np.all(np.max(np.abs(frames - ref.frames[:2001]), axis=0) <= 1e-9 * scale)


def test_the_rigs_io_latency_costs_what_the_docs_say(tmp_path):
    """The default DS test with every command one sample late (the rig) and the analog loop at
    8 x fs: the AMD still imitates the VS (force NRMSE <= 5 %), and the PS acceleration
    differs from plant_sim's by the documented amount (docs/daq_protocol.md)."""
    path = scenario_file(tmp_path, signal_generator={'table.post_roll': 0.5})
    ref = run_scenario(path)
    rig = run_rig_in_process(path, substeps=8)
    assert rig.status == 'finished' and len(rig.frames) == len(ref.frames)
    m = ds_metrics(rig)
    assert m['force_nrmse'] <= 0.05
    assert 2.0 <= nrmse_j2(rig.channel('ps_accel'), ref.channel('ps_accel')) <= 10.0   # %
    assert nrmse_j2(rig.channel('load_cell'), ref.channel('load_cell')) <= 8.0
    assert abs(m['ps_accel_peak'] / ds_metrics(ref)['ps_accel_peak'] - 1) <= 0.06


# -- the link setup: latency, limits, the DS filter on the target --------------------------------
class _Wire(Transport):
    """A transport that keeps what is sent (the emulator's replies)."""

    def __init__(self):
        self.sent = []

    def send(self, data):
        self.sent.append(decode(data))


def _emulator(**kwargs):
    return DaqEmulator(CONFIG / 'rig_open_loop.yaml', _Wire(), **kwargs)


def _refused(emulator, reason):
    reply = emulator.transport.sent[-1]
    return reply.type == REFUSED and reason in reply.text


def _default_filter(input_channel=3, use_reference=False):
    from ds_testbed.build import build_ds_controller
    f = build_ds_controller(*resolve_scenario(CONFIG / 'ds_default.yaml')['ds_controller']).filter
    return f, TargetFilter(tuple(f.A.ravel()), tuple(f.B), tuple(f.C), f.D, input_channel,
                           use_reference, 'tf: default VS')


LIMITS = (0.0762, 2.0, 24465.0, 0.5)


def test_a_link_setup_round_trips_and_its_checksum_guards_the_filter():
    _, target = _default_filter()
    for setup in (LinkSetup(3, LIMITS, 256.0, 612), LinkSetup(1, LIMITS, 0.0, 10, target)):
        packet = decode(encode(setup.packet()))
        assert LinkSetup.from_packet(packet) == setup and packet.aux == setup.checksum()
    packet = setup.packet()
    values = list(packet.values)
    i = 10 + int(np.flatnonzero(target.A)[0])                  # the first non-zero of A
    values[i] = np.nextafter(values[i], np.inf)                # one coefficient, one ulp off
    packet.values = tuple(values)
    with pytest.raises(ProtocolError, match='filter checksum mismatch'):
        LinkSetup.from_packet(decode(encode(packet)))


def test_the_emulator_acknowledges_a_setup_and_refuses_a_wrong_one_by_name():
    _, target = _default_filter()
    emulator = _emulator(max_latency=4, filter_states=2)
    emulator._configure(LinkSetup(5, LIMITS).packet())
    assert _refused(emulator, 'latency 5 samples: this target supports 1 to 4')
    emulator._configure(LinkSetup(1, LIMITS, 0.0, 10, target).packet())     # 3 states > 2
    assert _refused(emulator, 'a filter of 3 states: this target runs at most 2')
    emulator._configure(LinkSetup(2, (0.0762, 2.0, 1e9, 0.5)).packet())     # force 1 GN
    assert _refused(emulator, "limit.force = 1e+09 N: beyond this target's rating 28023.8 N")
    emulator._configure(LinkSetup(2, (0.0762, 2.0, 1e9, 0.5), bench=True).packet())
    assert emulator.transport.sent[-1].type == ACK and emulator.setup.bench
    emulator.setup = None
    bad = LinkSetup(2, LIMITS).packet()
    bad.aux ^= 1
    emulator._configure(bad)
    assert _refused(emulator, 'filter checksum mismatch') and emulator.setup is None
    good = LinkSetup(4, LIMITS)
    emulator._configure(good.packet())
    reply = emulator.transport.sent[-1]
    assert (reply.type, reply.aux) == (ACK, good.checksum()) and emulator.setup == good
    emulator._started.set()
    emulator._configure(LinkSetup(1, LIMITS).packet())
    assert _refused(emulator, 'after START is refused') and emulator.setup == good


def test_the_emulator_applies_the_answer_to_frame_k_minus_d_at_tick_k():
    emulator = _emulator()
    emulator._configure(LinkSetup(3, LIMITS).packet())
    emulator._commands = {j: float(j) for j in range(10) if j != 5}      # 5 never came
    index = []
    last = (-1, 0.0)
    for k in range(13):
        if k == 10:
            emulator._commands[5] = 5.0                       # ... until after 6: not applied
        last = emulator._next_command(k, *last)
        index.append(last[0])
    assert index == [-1, -1, -1, 0, 1, 2, 3, 4, 4, 6, 7, 8, 9]   # 5 missing: 4 held at tick 8
    assert last == (9, 9.0) and emulator._commands == {}


def test_the_target_filter_equals_the_graphs_bit_for_bit_on_a_recorded_w():
    """What `daq_emulator` computes in its tick from a frame's volts is what `DiscreteFilter`
    gives on the w the bridge publishes from the same volts (El Centro's ps_accel-like w)."""
    graph, target = _default_filter()
    emulator = _emulator()
    emulator._configure(LinkSetup(1, (1.0, 1e9, 1e12, 0.5), 0.0, 10, target,
                                  bench=True).packet())
    cal, off = emulator.calibration, emulator.offset
    w = 2.0 * np.sin(np.arange(4096) * 0.07) * np.exp(-np.arange(4096) / 2000.0)
    mine, theirs = [], []
    for k, wk in enumerate(w):
        volts = np.zeros(len(cal)) + off
        volts[3] = wk / cal[3] + off[3]
        mine.append(emulator._filter_command(k, volts))
        si = cal * (volts - off)                                # as the bridge converts
        theirs.append(graph.step(si[3]) / emulator.description.command_calibration)
    assert np.array_equal(mine, theirs) and np.max(np.abs(mine)) > 0


def test_after_the_setup_the_target_hears_its_bridge_only():
    """Once a setup is accepted the emulator answers that peer only: another sender's hello or
    garbage no longer redirects its stream, and its forged command is not taken."""
    import threading
    server = UdpTransport()
    emulator = DaqEmulator(CONFIG / 'rig_open_loop.yaml', server)
    receiver = threading.Thread(target=emulator._receive_loop, daemon=True)
    receiver.start()
    bridge, other = UdpTransport(peer=server.address), UdpTransport(peer=server.address)
    try:
        bridge.send(encode(LinkSetup(2, LIMITS).packet()))
        assert decode(bridge.receive(5.0)).type == ACK
        other.send(encode(Packet(HELLO)))
        other.send(b'not a packet')
        other.send(encode(Packet(COMMAND, sample=0, values=(7.0,))))
        assert other.receive(0.5) is None
        bridge.send(encode(Packet(HELLO)))
        assert decode(bridge.receive(5.0)).type == DESCRIPTION
        assert server.foreign == 3 and emulator._commands == {}
    finally:
        emulator._stopped.set()
        receiver.join(timeout=2.0)
        for transport in (server, bridge, other):
            transport.close()


def test_an_authenticated_link_drops_untagged_forged_and_replayed_datagrams():
    """Tags of the session's nonces: a datagram of the session passes; one untagged, one under
    another key, and one replayed from another session (its nonces) are dropped and counted;
    HELLO and DESCRIPTION are tagged without a session, so a handshake can begin."""
    from ds_testbed.daq_protocol import AuthenticatedTransport, LinkKey, session_of
    key = LinkKey(bytes(range(32)))
    inner = UdpTransport()
    target = AuthenticatedTransport(inner, key)
    raw = UdpTransport(peer=inner.address)
    bridge = AuthenticatedTransport(raw, key)
    try:
        hello = encode(Packet(HELLO, aux=7))
        bridge.send(hello)
        assert target.receive(1.0) == hello                       # no session yet
        target.session = bridge.session = session_of(7, 11)
        command = encode(Packet(COMMAND, 1, 5, 0, 4, values=(0.5,)))
        bridge.send(command)
        assert target.receive(1.0) == command
        forger = AuthenticatedTransport(raw, LinkKey(bytes(32)))
        forger.session = target.session
        replayer = AuthenticatedTransport(raw, key)
        replayer.session = session_of(7, 12)                      # an earlier session's
        for send in (raw.send, forger.send, replayer.send):
            send(encode(Packet(COMMAND, 2, 6, 0, 5, values=(7.0,))))
        assert target.receive(0.5) is None and target.unauthenticated == 3
        bridge.send(hello)                                        # handshakes keep passing
        assert target.receive(1.0) == hello
    finally:
        for t in (target, bridge):
            t.close()


@pytest.mark.parametrize('text,mode,match', [
    ('00' * 32, 0o640, 'mode 640: others can read it'),
    ('00' * 15, 0o600, 'not hex digits of at least 16 bytes'),
    ('not hex', 0o600, 'not hex digits'),
])
def test_a_bad_link_key_file_is_refused_saying_why(tmp_path, text, mode, match):
    from ds_testbed.daq_protocol import LinkKey
    path = tmp_path / 'rig.key'
    path.write_text(text)
    path.chmod(mode)
    with pytest.raises(ValueError, match=match):
        LinkKey.from_file(path)
