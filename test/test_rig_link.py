"""The rig link's fault rules (`ds_testbed.rig_link.RigLink`) without ROS and without a
subprocess: a fake transport plays the rig, datagram by datagram, and keeps what the link
sends. The same rules through the DAQ emulator and the graph: test_hardware_bridge.py."""
import logging
import math
import time

import numpy as np
import pytest

from ds_controller.frame_inputs import FrameInputs
from ds_controller.safety import SafetyLimits
from ds_testbed.daq_protocol import (ACK, COMMAND, CONFIGURE, DESCRIPTION, END, HELLO,
                                     MAX_UNAUTHENTICATED, REFUSED, SENSORS, START, STOP,
                                     LinkSetup,
                                     Packet, ProtocolError, RigDescription, Transport, decode,
                                     encode)
from ds_testbed.rig_link import RigLink
from ds_testbed.scenario import resolve
from ds_testbed.timing import sample_time_ns

FS = 1024.0
CHANNELS = ('lvdt', 'delta_p', 'amd_accel', 'ps_accel', 'table_accel', 'valve_command',
            'load_cell')
AREA = 2.3e-3


class FakeRig(Transport):
    """The rig's side of the link: `inbox` the datagrams it sends, in order (None: a receive
    that times out); `sent` the packets the link sent it, decoded."""

    def __init__(self, *datagrams):
        self.inbox = list(datagrams)
        self.sent = []

    def send(self, data):
        self.sent.append(decode(data))

    def receive(self, timeout):
        if not self.inbox:
            time.sleep(min(timeout, 0.005))
            return None
        return self.inbox.pop(0)

    def of_type(self, kind):
        return [p for p in self.sent if p.type == kind]


def frame(k, applied=None, values=None, applied_volts=0.0):
    """The rig's sensor frame k (volts = SI here: calibration 1): `applied`, the sample of the
    command it applies from tick k on (default: the one answering frame k - 1)."""
    values = [0.0] * len(CHANNELS) if values is None else values
    return encode(Packet(SENSORS, k + 1, k, sample_time_ns(k, FS),
                         k - 1 if applied is None else applied, (*values, applied_volts)))


def link(*datagrams, limits=SafetyLimits(), **params):
    """A running RigLink on a FakeRig with `datagrams` waiting; `params` override the
    hardware_bridge's defaults (the filter in the graph, io_latency 1, unless given)."""
    p, _ = resolve('hardware_bridge', {'controller_location': 'graph', 'io_latency': 1,
                                       **params})
    published = []
    n = len(CHANNELS)
    rig = RigLink(p, CHANNELS, limits, FrameInputs(CHANNELS, piston_area=AREA), np.ones(n),
                  np.zeros(n), 1.0, lambda k, values, applied: published.append((k, applied)),
                  logging.getLogger('test_rig_link'))
    rig.transport = FakeRig(*datagrams)
    rig.start(thread=False)
    rig.published_frames = published
    return rig


def receive(rig):
    """Run the receive loop until the link ends (END, or a lost link)."""
    rig.run_receiver()
    assert not rig.running
    return rig.ending


def test_a_clean_record_is_published_frame_by_frame_and_finishes():
    rig = link(*(frame(k) for k in range(5)), encode(Packet(END)))
    assert receive(rig) == ('finished', '', 0)
    assert [k for k, _ in rig.published_frames] == list(range(5))
    assert rig.published == 5 and not any(rig.counts.values())
    assert rig.transport.of_type(START)


def test_lost_frames_are_counted_as_skipped_and_the_next_one_published():
    rig = link(frame(0), frame(1), frame(4), frame(5), encode(Packet(END)))
    receive(rig)
    assert [k for k, _ in rig.published_frames] == [0, 1, 4, 5]
    assert rig.counts['skipped'] == 2


def test_a_duplicate_and_an_older_frame_are_counted_and_not_published():
    rig = link(frame(0), frame(1), frame(1), frame(2), frame(0), frame(3), encode(Packet(END)))
    receive(rig)
    assert [k for k, _ in rig.published_frames] == [0, 1, 2, 3]
    assert rig.counts['duplicates'] == 1 and rig.counts['out_of_order'] == 1


def test_a_damaged_or_foreign_datagram_is_counted_and_dropped():
    damaged = bytearray(frame(1))
    damaged[40] ^= 0xFF
    short = encode(Packet(SENSORS, 2, 2, 0, 1, (0.0, 0.0)))       # not this rig's channels
    rig = link(frame(0), bytes(damaged), b'\x00garbage', short, frame(1), encode(Packet(END)))
    receive(rig)
    assert rig.counts['checksum_errors'] == 1 and rig.counts['malformed'] == 2
    assert [k for k, _ in rig.published_frames] == [0, 1]


def test_a_nan_frame_is_not_published_trips_and_stops_the_rig():
    values = [0.0] * len(CHANNELS)
    values[CHANNELS.index('ps_accel')] = math.nan
    rig = link(frame(0), frame(1, values=values), frame(2), encode(Packet(END)))
    assert receive(rig)[:1] == ('failed',)
    assert [k for k, _ in rig.published_frames] == [0, 2]
    assert rig.counts['nan_frames'] == 1 and rig.interlock.tripped
    assert "['ps_accel'] not a number" in rig.interlock.reason
    assert rig.transport.of_type(STOP) and 'interlock tripped' in rig.ending[1]


def test_max_missed_ticks_in_a_row_trip_and_fewer_do_not():
    held = [frame(k, applied=0) for k in range(2, 5)]           # the rig holds command 0
    rig = link(frame(0), frame(1), *held, frame(5), encode(Packet(END)), max_missed=4)
    assert receive(rig)[0] == 'finished' and rig.counts['missed'] == 3
    rig = link(frame(0), frame(1), *held, frame(5, applied=0), encode(Packet(END)),
               max_missed=4)
    assert receive(rig)[0] == 'failed' and rig.counts['missed'] == 4
    assert '4 ticks in a row without a fresh command (max_missed) at sample 5' in \
        rig.interlock.reason


def test_no_frame_for_frame_timeout_loses_the_link_and_stops_the_rig():
    rig = link(frame(0), frame(1), frame_timeout=0.05)
    state, reason, code = receive(rig)
    assert (state, code) == ('failed', 1)
    assert 'no sensor frame for 0.05 s (frame_timeout)' in reason and 'STOP sent' in reason
    assert len(rig.transport.of_type(STOP)) >= 3 and rig.ramp_start == 2


def test_datagrams_failing_authentication_end_the_link():
    rig = link(*(None for _ in range(3)))
    rig.transport.unauthenticated = MAX_UNAUTHENTICATED
    state, reason, _ = receive(rig)
    assert state == 'failed' and f'{MAX_UNAUTHENTICATED} datagrams failed authentication' \
        in reason


def commands_sent(rig):
    return [(p.sample, p.values[0]) for p in rig.transport.of_type(COMMAND)]


def test_a_command_in_time_goes_to_the_rig_through_the_ramp_in():
    rig = link(frame(0), frame(1), ramp_in_time=4 / FS)
    for _ in range(2):
        rig.on_frame(decode(rig.transport.inbox.pop(0)), time.perf_counter())
    rig.command(1, 0.01)
    assert commands_sent(rig) == [(1, pytest.approx(0.01 / 4))] and rig.counts['late_commands'] \
        == 0


def test_a_late_command_is_counted_and_one_too_old_is_not_sent():
    rig = link(max_command_age=2)
    for k in range(6):
        rig.on_frame(decode(frame(k)), time.perf_counter())
    rig.command(4, 0.001)            # its tick (5) has passed: late, still sent
    rig.command(2, 0.001)            # older than the last command: ignored
    assert [k for k, _ in commands_sent(rig)] == [4] and rig.counts['late_commands'] == 1
    for k in range(6, 9):
        rig.on_frame(decode(frame(k)), time.perf_counter())
    rig.command(5, 0.001)            # frame 8 is here: 3 ticks late > max_command_age 2
    assert [k for k, _ in commands_sent(rig)] == [4] and rig.counts['late_commands'] == 2


@pytest.mark.parametrize('u, words', [(math.nan, 'program command is nan (not a number)'),
                                      (1.0, '1.0 m = 1 V beyond +-0.5 V (command_volts)')])
def test_a_command_beyond_command_volts_or_nan_trips_and_is_not_sent(u, words):
    rig = link(command_volts=0.5)
    rig.on_frame(decode(frame(0)), time.perf_counter())
    rig.command(0, u)
    assert rig.interlock.tripped and words in rig.interlock.reason
    assert commands_sent(rig) == []
    rig.command(1, 0.0)
    assert commands_sent(rig) == []                 # latched


def test_an_interlock_limit_trips_on_the_command_path():
    rig = link(limits=SafetyLimits(stroke=0.01), ramp_in_time=0.0)
    rig.on_frame(decode(frame(0)), time.perf_counter())
    rig.command(0, 0.02)
    assert rig.interlock.tripped and 'stroke limit' in rig.interlock.reason
    assert commands_sent(rig) == []


def test_the_shadow_stops_at_a_gap_and_a_mismatch_before_it_trips():
    """On the target (filter there): frames the DS controller never got make its shadow
    diverge: the comparison stops at the first gap, the rest is counted unchecked, and the
    interlock keeps checking the applied commands; before a gap a mismatch trips."""
    rig = link(controller_location='target', ramp_in_time=0.0)
    rig.applied = {k: 0.1 * k for k in range(20)}
    for k in (0, 1, 2):
        rig._compare_shadow(k, 0.1 * k, k - 1)
    assert rig.counts['shadow_checked'] == 3 and not rig.interlock.tripped
    rig.shadow_until = 10                          # a frame after 10 lost on the link
    rig._compare_shadow(6, 5.0, 2)                 # 3..5 skipped, and it differs
    rig._compare_shadow(7, 5.0, 6)
    assert rig.shadow_until == 2 and rig.counts['shadow_unchecked'] == 2
    assert not rig.interlock.tripped
    rig.reset_counters()
    rig.applied = {0: 0.0, 1: 0.1}
    rig._compare_shadow(0, 0.0, -1)
    rig._compare_shadow(1, 1.01 * 0.1, 0)
    assert rig.interlock.tripped and "the DS controller's shadow is" in rig.interlock.reason


def description_packet(channels=CHANNELS, fs=FS, max_latency=8):
    n = len(channels)
    d = RigDescription(fs, tuple(channels), (1.0,) * n, (0.0,) * n, 1.0, 100, 0, max_latency,
                       0, 0)
    return encode(d.packet())


def test_connect_takes_the_rigs_description_and_refuses_every_mismatch_by_name():
    rig = link()
    rig.connect(FakeRig(None, description_packet()))
    assert rig.description.fs == FS and rig.transport.of_type(HELLO)
    rig = link(io_latency=3)
    with pytest.raises(ProtocolError, match='io_latency = 3 samples: this target supports 1 to '
                       '2') as refused:
        rig.connect(FakeRig(description_packet(CHANNELS[::-1], fs=512.0, max_latency=2)))
    assert 'fs' in str(refused.value) and 'channels' in str(refused.value)


def test_the_setup_is_loaded_only_on_the_ack_of_its_own_checksum():
    rig = link()
    setup = rig.link_setup()
    assert setup == LinkSetup(1, (0.0762, 2.0, 24465.0, 0.5), rig.params['ramp_in_time'] * FS,
                              rig.params['max_missed'] + math.ceil(
                                  rig.params['frame_timeout'] * FS))
    other = encode(Packet(ACK, aux=setup.checksum() ^ 1))
    rig.transport = FakeRig(other, encode(Packet(ACK, aux=setup.checksum())))
    rig.load_setup(setup)
    assert len(rig.transport.of_type(CONFIGURE)) == 2       # asked again after the other ACK
    rig.transport = FakeRig(encode(Packet(DESCRIPTION)),
                            encode(Packet(REFUSED, aux=setup.checksum(), text='no such filter')))
    with pytest.raises(ProtocolError, match='no such filter'):
        rig.load_setup(setup)


def test_the_rig_clock_drift_is_measured_from_the_kernels_receive_times():
    """Frames of a rig clock 2 % slow, read by a receive thread that fell 1 s behind and then
    read them all at once (as on a loaded machine): from the kernel's receive times the drift
    is the rig's 2 %; from the read times alone it would be the thread's own rate."""
    rig = link()
    read_at = time.perf_counter()
    for k in range(3 * int(FS)):
        came_ns = int(1e18 + k / FS * 1.02e9)
        rig.on_frame(decode(frame(k)), read_at + 1e-6 * k, came_ns)
    assert float(rig.statistics()['rig_clock_ppm']) == pytest.approx(20000, abs=50)
