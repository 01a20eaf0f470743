"""daq_emulator: the rig's real-time target, played on 127.0.0.1 (docs/daq_protocol.md).

It runs what the rig is made of: the `ds_sim` testbed plant (the scenario's ``plant_sim``
section: AMD + PS, linear or nonlinear, noise, quantisation) with the analog MTS 458 loop of
eq. 3.12 (the ``hydraulic_controller`` section) closed at `substeps` x fs, and the shake table
playing its own record (the ``signal_generator`` section, as a shake-table controller plays its
file). It ticks at fs on the wall clock: at tick k it takes the latest command received (the
answer to frame k-1 if it came in time, else the previous one, held), sends sensor frame k in
volts, and integrates to t_k+1 with that command. So a command acts one sample later than in
plant_sim, whose loop is synchronous (the I/O latency of a real target).

Fault injection (`FaultPlan`): drop, delay, duplicate, reorder or corrupt (checksum) sensor
packets at a rate; stop sending for a time; a NaN in one channel at one time; a drifting clock.

    daq_emulator SCENARIO [--port 0] [--drop 0.05] [--stop-at 2 --stop-for 3] ...

Exit status: 0 the record was played (or the bridge stopped it), 1 no bridge came, 2 bad input.
"""
import argparse
import dataclasses
import gc
import heapq
import math
import subprocess
import sys
import threading
import time

import numpy as np

from ds_controller.filter import DiscreteFilter
from ds_controller.frame_inputs import FrameInputs
from ds_controller.safety import Interlock, SafetyLimits
from ds_sim.params import ParameterError, check_positive
from .build import build_ds_controller, build_plant, interlock_rating, testbed_models
from .daq_protocol import (ACK, COMMAND, COMMAND_CALIBRATION, CONFIGURE, END, HELLO,
                           MAX_UNAUTHENTICATED, REFUSED, SENSORS, START, STOP, TABLE_3_2,
                           VERSION, AuthenticatedTransport, LinkKey, LinkSetup, Packet,
                           ProtocolError, RigDescription, UdpTransport, decode, encode,
                           new_nonce, ramp_in_gain, record_fingerprint, session_of)
from .excitation import build_excitation
from .master_clock import TickClock, hold_collector
from .process import exit_when_orphaned
from .result import RunResult
from .runner import resolve_scenario
from .testbed_file import build_hydraulic
from .timing import sample_time_ns

__all__ = ['FaultPlan', 'RigModel', 'DaqEmulator', 'run_rig_in_process', 'main']


@dataclasses.dataclass
class FaultPlan:
    """Faults the emulator injects into its sensor packets. Rates are per packet, in [0, 1];
    times in seconds of rig time (-1: never)."""

    drop: float = 0.0            # packet not sent
    delay: float = 0.0           # packet sent `delay_time` later
    delay_time: float = 0.005
    duplicate: float = 0.0       # packet sent twice
    reorder: float = 0.0         # packet sent after the next one
    corrupt: float = 0.0         # checksum damaged
    malformed: float = 0.0       # a datagram of random bytes sent after the packet
    stop_at: float = -1.0        # stop sending (the rig keeps ticking) ...
    stop_for: float = 0.0        # ... for this long
    nan_at: float = -1.0         # one frame with a NaN ...
    nan_channel: str = 'ps_accel'
    drift_ppm: float = 0.0       # the rig's clock runs (1 + drift_ppm 1e-6) slow
    seed: int = 0

    def __post_init__(self):
        for name in ('drop', 'delay', 'duplicate', 'reorder', 'corrupt', 'malformed'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ParameterError(name, value, 'a rate in [0, 1]')
        for name in ('delay_time', 'stop_for'):
            if not 0.0 <= getattr(self, name) <= 3600.0:
                raise ParameterError(name, getattr(self, name), 'in [0, 3600] s')
        if not -1e5 <= self.drift_ppm <= 1e5:
            raise ParameterError('drift_ppm', self.drift_ppm, 'in [-1e5, 1e5] ppm')


class RigModel:
    """The plant and the analog loop of a resolved scenario, stepped one DAQ sample at a time:
    ``reset() -> frame(0)``, ``step(u) -> frame(k+1)`` with the program command u [m] held over
    the sample, the valve command of eq. 3.12 recomputed at each of `substeps` sub-steps from the
    sub-step's LVDT and dP, and the table acceleration a_g(k) held (as plant_sim holds it)."""

    def __init__(self, resolved, substeps=8):
        plant_p, plant_g = resolved['plant_sim']
        self.fs = plant_p['fs']
        self.substeps = substeps
        fast = {**plant_p, 'fs': self.fs * substeps,
                'substeps': max(1, -(-plant_p['substeps'] // substeps))}
        self.plant = build_plant(fast, plant_g)
        self.hydraulic = build_hydraulic(*resolved['hydraulic_controller'])
        self.excitation = build_excitation(*resolved['signal_generator'])
        self.table = self.excitation.table
        self.channels = self.plant.channels
        self.inputs = FrameInputs(self.channels)
        self.k = 0

    def __len__(self):
        return len(self.table)

    def reset(self):
        self.k = 0
        self.frame = self.plant.reset(self.table[0])
        return self.frame

    def step(self, u):
        k, table, frame = self.k, self.table, self.frame
        hydraulic_inputs = self.inputs.hydraulic
        for j in range(self.substeps):
            uv = self.hydraulic.step(u, *hydraulic_inputs(frame))
            nxt = table[k + 1] if j == self.substeps - 1 else table[k]
            frame = self.plant.step(uv, table[k], nxt)
        self.frame, self.k = frame, k + 1
        return frame


def run_rig_in_process(scenario, substeps=8, latency=1, ramp_in=0.0):
    """The rig test with every command in time, no ROS, no wall clock: `RigModel` with the DS
    controller designed for, and answering each frame with, an I/O latency of `latency`
    samples (the command answering frame k acts from tick k + latency; 0 is the filter on the
    target), its commands ramped in over `ramp_in` samples (as the bridge or the target does).
    The reference that separates what the rig's timing does (the latency, sub-stepping) from
    what a real-time run adds (misses). Returns a `RunResult` (its commands before the
    ramp-in, as the DS controller publishes them)."""
    resolved = resolve_scenario(scenario)
    model = RigModel(resolved, substeps)
    ds_p, ds_g = resolved['ds_controller']
    ds = build_ds_controller(ds_p, ds_g, delay_samples=latency)
    area = testbed_models(*resolved['plant_sim'])[0].piston_area
    inputs = FrameInputs(model.channels, ds_p['measured_channel'], area)
    n = len(model)
    frames, commands = np.empty((n, len(model.channels))), np.zeros(n)
    reference = model.excitation.reference if ds_p['use_reference'] else np.zeros(n)
    frame = model.reset()
    status, reason = 'finished', ''
    for k in range(n):
        frames[k] = frame
        commands[k] = ds.step(*inputs.ds(frame, reference[k]))
        if ds.interlock.tripped and commands[k] == 0.0:
            status, reason = 'tripped', ds.interlock.reason
            frames, commands = frames[:k + 1], commands[:k + 1]
            break
        if k + 1 < n and k >= latency:
            j = k - latency
            frame = model.step(ramp_in_gain(j, ramp_in) * commands[j])
        elif k + 1 < n:
            frame = model.step(0.0)
    return RunResult(model.channels, frames, commands, model.fs, status, reason, resolved)


class _Sender:
    """Sends sensor packets through the `FaultPlan` (drop, delay, duplicate, reorder, corrupt,
    malformed, stop); counts what it did."""

    def __init__(self, transport, plan, fs):
        self.transport, self.plan = transport, plan
        self.rng = np.random.default_rng(plan.seed)
        self.stop = (round(plan.stop_at * fs), round((plan.stop_at + plan.stop_for) * fs)) \
            if plan.stop_at >= 0 else (-1, -1)
        self.delayed = []            # heap of (due time, sample, bytes)
        self.held = None             # a packet to send after the next one
        self.counts = dict.fromkeys(('sent', 'dropped', 'delayed', 'duplicated', 'reordered',
                                     'corrupted', 'malformed', 'silenced'), 0)

    def send(self, k, data, now):
        plan, draw, counts = self.plan, self.rng.random(6), self.counts
        if draw[5] < plan.malformed:
            self._out(self.rng.bytes(int(self.rng.integers(0, 120))))
            counts['malformed'] += 1
        while self.delayed and self.delayed[0][0] <= now:
            self._out(heapq.heappop(self.delayed)[2])
        if self.stop[0] <= k < self.stop[1]:
            counts['silenced'] += 1
            return
        if draw[0] < plan.drop:
            counts['dropped'] += 1
            return
        if draw[1] < plan.corrupt:
            data = data[:-1] + bytes([data[-1] ^ 0xFF])
            counts['corrupted'] += 1
        if draw[2] < plan.delay:
            heapq.heappush(self.delayed, (now + plan.delay_time, k, data))
            counts['delayed'] += 1
            return
        if self.held is None and draw[3] < plan.reorder:
            self.held = data
            counts['reordered'] += 1
            return
        self._out(data)
        if draw[4] < plan.duplicate:
            self._out(data)
            counts['duplicated'] += 1
        if self.held is not None:
            held, self.held = self.held, None
            self._out(held)

    def flush(self):
        """Send what is still delayed or held (at the end of the record)."""
        for _, _, data in sorted(self.delayed):
            self._out(data)
        self.delayed = []
        if self.held is not None:
            self._out(self.held)
            self.held = None

    def _out(self, data):
        self.transport.send(data)
        self.counts['sent'] += 1


class DaqEmulator:
    """The rig's target: answers HELLO with its `RigDescription`, takes a `LinkSetup` before
    START (the I/O latency d, the limits, and the DS filter when it runs on the target), ticks
    after START, ends with END after the record; STOP ramps the command to zero over the
    setup's ``ramp_time``, then ends.

    At tick k the rig applies the answer to frame k - d if it came in time, else holds the
    command it applied; with a filter it applies u_k = H(z) w_k (+ the record's AMD reference)
    computed in the tick from frame k itself, through the ramp-in and its own interlock.
    `applied_index[k]`, `applied_volts[k]`: the command the rig applied from tick k on (the
    sample of the frame it answers); `sent_at[k]`: when tick k's frame went to the link
    (perf_counter [s]; on a loaded machine later than the tick's time). `filter_scale` != 1 is
    a deliberately wrong target (its filter output scaled), for the shadow check of the
    hardware bridge."""

    def __init__(self, scenario, transport, substeps=8, faults=None, calibration=None,
                 offset=None, version=VERSION, max_latency=8, filter_states=32,
                 filter_scale=1.0):
        resolved = resolve_scenario(scenario)
        self.model = RigModel(resolved, substeps)
        self.fs = self.model.fs
        amd = testbed_models(*resolved['plant_sim'])[0]
        self.inputs = FrameInputs(self.model.channels, piston_area=amd.piston_area)
        self.rating = interlock_rating(amd)      # what its interlock may be set to
        self.transport = transport
        self.nonce = new_nonce()         # the target's half of the session
        self.plan = faults or FaultPlan()
        self.version = version
        self.filter_scale = filter_scale
        channels = self.model.channels
        cal = {**TABLE_3_2, **(calibration or {})}
        off = dict(offset or {})
        for label, given in (('calibration', calibration or {}), ('offset', off)):
            for name, value in given.items():
                if name not in channels and (label, name) != ('calibration',
                                                              'program_command'):
                    raise ParameterError(f'{label}.{name}', value, f'a channel: {channels}')
                if label == 'calibration':
                    check_positive(f'calibration.{name}', value)
        self.calibration = np.array([cal[c] for c in channels])
        self.offset = np.array([off.get(c, 0.0) for c in channels])
        n, crc = record_fingerprint(self.model.table)
        self.description = RigDescription(self.fs, tuple(channels), tuple(self.calibration),
                                          tuple(self.offset),
                                          cal.get('program_command', COMMAND_CALIBRATION), n,
                                          crc, max_latency, filter_states, 0)
        self.applied_index = np.full(len(self.model), -1, dtype=np.int64)
        self.applied_volts = np.zeros(len(self.model))
        self.sent_at = np.zeros(len(self.model))
        self.setup = None                # the LinkSetup accepted
        self._lock = threading.Lock()
        self._commands = {}              # sample answered -> volts, not yet applied
        self._started = threading.Event()
        self._stopped = threading.Event()
        self.rejected = 0                # command packets refused (damaged, NaN, ours not)
        self.stopped_at = None
        self.ramp_from = None            # the first tick of the ramp to zero after a STOP
        self.end_text = ''               # why the target ended early (its interlock)
        self.ticks = 0

    # -- the receive side (its own thread) ---------------------------------------------------
    def _receive_loop(self):
        while not self._stopped.is_set():
            data = self.transport.receive(0.1)
            if data is None:
                continue
            try:
                packet = decode(data, None)
            except ProtocolError:
                self.rejected += 1
                continue
            if packet.type == HELLO:        # any version: the answer tells the bridge ours
                if self._started.is_set():
                    self.rejected += 1          # the test runs: its session stays
                    continue
                reply = self.description.packet()
                reply.version, reply.time_ns = self.version, self.nonce
                self.transport.send(encode(reply))
                self.transport.session = session_of(packet.aux, self.nonce)
            elif packet.version != self.version:
                self.rejected += 1
            elif packet.type == CONFIGURE:
                self._configure(packet)
            elif packet.type == START:
                if self.setup is None:
                    self._send(Packet(REFUSED, text='START refused: no link setup '
                                      '(CONFIGURE) accepted'))
                else:
                    self._started.set()
            elif packet.type == STOP:
                self._stopped.set()
            elif packet.type == COMMAND:
                volts = packet.values[0] if len(packet.values) == 1 else float('nan')
                if not np.isfinite(volts) or self.setup is None or self.setup.filter or \
                        not self.ticks - 1000 <= packet.sample <= self.ticks:
                    self.rejected += 1              # ... or no frame of that sample was sent
                    continue
                with self._lock:
                    self._commands[packet.sample] = volts

    def _send(self, packet):
        packet.version = self.version
        self.transport.send(encode(packet))

    def _configure(self, packet):
        """Accept a `LinkSetup` (ACK echoing its checksum and filter identifier) or refuse it
        (REFUSED with the reason, nothing loaded): only before START."""
        d = self.description
        try:
            if self._started.is_set():
                raise ProtocolError('a link setup after START is refused (load it before)')
            setup = LinkSetup.from_packet(packet)
            if not 1 <= setup.latency <= d.max_latency:
                raise ProtocolError(f'latency {setup.latency} samples: this target supports '
                                    f'1 to {d.max_latency}')
            f = setup.filter
            if f is not None and f.states > d.filter_states:
                raise ProtocolError(f'a filter of {f.states} states: this target runs at most '
                                    f'{d.filter_states}')
            if f is not None and not 0 <= f.input < len(d.channels):
                raise ProtocolError(f'filter input channel {f.input}: this target has '
                                    f'{len(d.channels)}')
            limits = SafetyLimits(*setup.limits)
            beyond = limits.beyond(self.rating)
            if beyond and not setup.bench:
                name, value, most, unit = beyond[0]
                raise ProtocolError(f'limit.{name} = {value:g} {unit}: beyond this target\'s '
                                    f'rating {most:g} {unit} (not in bench mode)')
        except (ProtocolError, ParameterError) as exc:
            self._send(Packet(REFUSED, aux=packet.aux, text=str(exc)))
            return
        if f is not None:
            n = f.states
            self.filter = DiscreteFilter.from_matrices(np.reshape(f.A, (n, n)), f.B, f.C, f.D)
        self.interlock = Interlock(limits, self.fs)
        self.setup = setup
        self.transport.lock_peer()          # the session's bridge, and nobody else from now on
        self._send(Packet(ACK, aux=packet.aux, text=f.identifier if f else ''))

    def serve(self, start_timeout=120.0):
        """Answer hellos, wait for START, play the record; returns the exit status."""
        receiver = threading.Thread(target=self._receive_loop, daemon=True)
        receiver.start()
        try:
            if not self._started.wait(start_timeout):
                print(f'daq_emulator: no START within {start_timeout:g} s', file=sys.stderr)
                return 1
            self._tick_loop()
        finally:
            self._stopped.set()
            receiver.join(timeout=1.0)
        return 0

    # -- the tick --------------------------------------------------------------------------
    def _next_command(self, k, index, volts):
        """The command applied from tick k on: the newest answer to a frame <= k - d, if it is
        newer than the one applied (`index`, `volts`), else that one, held."""
        due = k - self.setup.latency
        with self._lock:
            ready = [j for j in self._commands if j <= due]
            newest = max(ready, default=index)
            if newest > index:
                index, volts = newest, self._commands[newest]
            for j in ready:
                del self._commands[j]
        return index, volts

    def _filter_command(self, k, values):
        """u_k of the filter on the target, from frame k's volts as the bridge converts them:
        the ramp-in, the record's reference, its own interlock; returns volts."""
        setup, interlock = self.setup, self.interlock
        si = self.calibration * (values - self.offset)
        u = self.filter.step(si[setup.filter.input]) * self.filter_scale
        if setup.filter.use_reference:
            u += self.model.excitation.reference[k]
        u_out = interlock.step(ramp_in_gain(k, setup.ramp_in) * u, *self.inputs.interlock(si))
        if interlock.tripped and not self.end_text:
            self.end_text = f'target interlock tripped: {interlock.reason}'
            self.ramp_from = k              # its interlock ramps from here
        return u_out / self.description.command_calibration

    def _tick_loop(self):
        model, plan, fs, setup = self.model, self.plan, self.fs, self.setup
        sender = self.sender = _Sender(self.transport, plan, fs)
        nan_k = round(plan.nan_at * fs) if plan.nan_at >= 0 else -1
        nan_i = model.channels.index(plan.nan_channel) if plan.nan_channel in \
            model.channels else 0
        clock = TickClock(fs, plan.drift_ppm)
        cal, off, cmd_cal = self.calibration, self.offset, self.description.command_calibration
        ramp_step = None                 # volts per tick once stopping
        held = 0                         # ticks in a row without a fresh command
        frame = model.reset()
        hold_collector()
        seq, index, volts = 0, -1, 0.0
        forged = self.transport.unauthenticated        # before START: the handshake's
        clock.begin()
        for k in range(len(model)):
            if self.transport.unauthenticated - forged >= MAX_UNAUTHENTICATED and \
                    not self._stopped.is_set():
                self.end_text = (f'{self.transport.unauthenticated - forged} datagrams '
                                 'failed authentication during the test: ramped to zero')
                self._stopped.set()
            clock.wait(k)
            values = frame / cal + off
            if k == nan_k:
                values[nan_i] = float('nan')
            stopping = self._stopped.is_set() or (setup.filter and self.interlock.tripped
                                                  and volts == 0.0)
            if stopping:
                if ramp_step is None:
                    if self.ramp_from is None:      # (not already its interlock's ramp)
                        self.ramp_from = k
                    ramp_step = abs(volts) / max(1.0, setup.limits[3] * fs)
                if volts == 0.0:
                    self.stopped_at = k
                    break
                volts = math.copysign(max(0.0, abs(volts) - ramp_step), volts)
            elif setup.filter:
                index, volts = k, self._filter_command(k, values)
            else:
                previous, (index, volts) = index, self._next_command(k, index, volts)
                held = 0 if index != previous else held + 1
                if held > setup.max_held:
                    self.end_text = (f'no fresh command for {held} ticks (max_held of the '
                                     'link setup): ramped to zero')
                    self._stopped.set()
            self.applied_index[k], self.applied_volts[k] = index, volts
            seq += 1
            self.sent_at[k] = time.perf_counter()
            sender.send(k, encode(Packet(SENSORS, seq, k, sample_time_ns(k, fs), index,
                                         (*values, volts), version=self.version)),
                        self.sent_at[k])
            self.ticks = k + 1
            if k + 1 < len(model):
                frame = model.step(volts * cmd_cal)
        gc.enable()
        sender.flush()
        end = encode(Packet(END, seq + 1, self.ticks, sample_time_ns(self.ticks, fs),
                            text=self.end_text, version=self.version))
        for _ in range(3):                   # UDP: say it more than once
            self.transport.send(end)

    def save(self, path):
        np.savez(path, applied_index=self.applied_index[:self.ticks],
                 applied_volts=self.applied_volts[:self.ticks],
                 sent_at=self.sent_at[:self.ticks],
                 ramp_from=-1 if self.ramp_from is None else self.ramp_from,
                 **{k: v for k, v in self.sender.counts.items()}, rejected=self.rejected,
                 unauthenticated=self.transport.unauthenticated)


def start_emulator(scenario, *options, record=None):
    """Start ``daq_emulator`` on an ephemeral 127.0.0.1 port; returns (process, port)."""
    cmd = [sys.executable, '-m', 'ds_testbed.daq_emulator', str(scenario), '--port', '0',
           *map(str, options)] + (['--record', str(record)] if record else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if 'listening on' not in line:
        proc.wait(timeout=30)
        raise RuntimeError(f'daq_emulator did not start: {line}{proc.stderr.read()}')
    return proc, int(line.split('listening on ')[1].split(',')[0].rsplit(':', 1)[1])


def _mapping(items, flag):
    out = {}
    for item in items or ():
        name, sep, value = item.partition('=')
        try:
            out[name] = float(value)
        except ValueError:
            raise ParameterError(flag, item, 'CHANNEL=number') from None
        if not sep:
            raise ParameterError(flag, item, 'CHANNEL=number')
    return out


def main(argv=None):
    p = argparse.ArgumentParser(prog='daq_emulator', description=__doc__.split('\n\n')[0])
    p.add_argument('scenario', help='the scenario file: plant_sim, hydraulic_controller and '
                   'signal_generator sections describe the rig')
    p.add_argument('--host', default='127.0.0.1')
    p.add_argument('--port', type=int, default=0, help='UDP port (0: ephemeral, printed)')
    p.add_argument('--port-file', help='write the bound port here once listening')
    p.add_argument('--substeps', type=int, default=8, help='analog-loop sub-steps per sample')
    p.add_argument('--calibration', action='append', metavar='CHANNEL=SI_PER_V',
                   help="override a Table 3.2 factor (also 'program_command' [m/V])")
    p.add_argument('--offset', action='append', metavar='CHANNEL=V')
    p.add_argument('--protocol-version', type=int, default=VERSION)
    p.add_argument('--start-timeout', type=float, default=120.0)
    p.add_argument('--record', help='save the applied commands and fault counts (.npz)')
    p.add_argument('--key-file', help="the link's key (hex digits, mode 600): every datagram "
                   'authenticated, as the bridge\'s link_key_file')
    p.add_argument('--max-latency', type=int, default=8,
                   help='the largest I/O latency the link supports [samples]')
    p.add_argument('--filter-states', type=int, default=32,
                   help='the largest DS filter this target runs [states] (0: none)')
    p.add_argument('--filter-scale', type=float, default=1.0,
                   help="scale the target filter's output (a wrong target, for tests)")
    for f in dataclasses.fields(FaultPlan):
        p.add_argument('--' + f.name.replace('_', '-'), type=type(f.default), default=f.default)
    args = p.parse_args(argv)
    exit_when_orphaned()
    try:
        if not 1 <= args.substeps <= 1000:
            raise ParameterError('substeps', args.substeps, 'in [1, 1000]')
        if not 1 <= args.max_latency <= 1000:
            raise ParameterError('max_latency', args.max_latency, 'in [1, 1000] samples')
        if not 0 <= args.filter_states <= 1000:
            raise ParameterError('filter_states', args.filter_states, 'in [0, 1000]')
        if not 0 <= args.port <= 65535:
            raise ParameterError('port', args.port, 'in [0, 65535]')
        if args.host != '127.0.0.1':
            raise ParameterError('host', args.host, "127.0.0.1 (the emulator stays on this "
                                 "machine)")
        faults = FaultPlan(**{f.name: getattr(args, f.name)
                              for f in dataclasses.fields(FaultPlan)})
        key = None
        if args.key_file:
            try:
                key = LinkKey.from_file(args.key_file)
            except (OSError, ValueError) as exc:
                raise ParameterError('key_file', args.key_file, f'a usable key file ({exc})') \
                    from None
        transport = UdpTransport((args.host, args.port))
        if key is not None:
            transport = AuthenticatedTransport(transport, key)
        emulator = DaqEmulator(args.scenario, transport, args.substeps, faults,
                               _mapping(args.calibration, '--calibration'),
                               _mapping(args.offset, '--offset'), args.protocol_version,
                               args.max_latency, args.filter_states, args.filter_scale)
    except (ParameterError, OSError) as exc:
        print(f'daq_emulator: error: {exc}', file=sys.stderr)
        return 2
    port = transport.address[1]
    if args.port_file:
        with open(args.port_file, 'w', encoding='utf-8') as stream:
            stream.write(f'{port}\n')
    print(f'daq_emulator: listening on {args.host}:{port}, {len(emulator.model)} samples at '
          f'{emulator.fs:g} Hz, channels {list(emulator.model.channels)}', flush=True)
    try:
        code = emulator.serve(args.start_timeout)
    except KeyboardInterrupt:
        code = 130
    finally:
        transport.close()
    if emulator.ticks:
        setup, n = emulator.setup, emulator.ticks
        d = 0 if setup.filter else setup.latency
        end = n if emulator.ramp_from is None else emulator.ramp_from      # not the ramp
        late = int(np.sum(emulator.applied_index[d:end] != np.arange(end - d)))
        who = 'itself' if emulator.end_text else 'the bridge'
        how = f'stopped by {who} at sample {emulator.stopped_at}' \
            if emulator.stopped_at is not None else 'record played'
        where = f'DS filter {setup.filter.identifier!r} on the target' if setup.filter else \
            f'commands from the graph, latency {d}'
        print(f'daq_emulator: {how}: {n} ticks, {where}, {late} held (no command in time), '
              f'faults {emulator.sender.counts}, rejected commands {emulator.rejected}, '
              f'unauthenticated datagrams {transport.unauthenticated}'
              + (f'; {emulator.end_text}' if emulator.end_text else ''), flush=True)
        if args.record:
            emulator.save(args.record)
    return code


if __name__ == '__main__':
    sys.exit(main())
