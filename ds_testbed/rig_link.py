"""The hardware bridge's side of the rig link, without ROS (docs/daq_protocol.md).

`RigLink` speaks to the rig's real-time target over a `Transport`: the handshake (HELLO,
DESCRIPTION, the checks of what the rig says it is), the link setup (CONFIGURE until ACK), START,
and then two paths that meet under one lock:

- the receive thread (`run_receiver`): each sensor frame is checked and counted by the fault
  rules below, converted to SI and handed to `publish` (the node's publishers); frames older
  than the last published one are dropped, lost ones counted;
- the command path (`command`, the node's subscription): the DS controller's program command
  for frame k through the interlock and the ramp-in, back to the rig as COMMAND k.

Fault rules (each a count in `counts`, all reported at the end of the test):

- duplicates, out_of_order: a frame not newer than the last published: dropped;
- skipped: frames never received (lost, or too late), counted on the next one;
- checksum_errors, malformed: a datagram that does not decode, or is not a sensor frame of
  this rig's channels: dropped;
- nan_frames: a frame with a non-finite value: not published, trips the interlock;
- missed: a tick where the rig had no fresh command (its frame says which it applied);
  `max_missed` in a row trip the interlock;
- late_commands: a command after its tick; older than `max_command_age` ticks it is not sent
  at all (the rig holds its last one);
- no frame for `frame_timeout`: the link is lost (STOP, the test fails);
- `MAX_UNAUTHENTICATED` datagrams with a wrong tag end the link;
- a command beyond `command_volts`, or not a number, trips the interlock.

A trip latches, STOPs the rig (which ramps its command to zero over the limits' ramp_time)
and ends the test as failed. With ``controller_location: target`` the DS controller's
commands are a shadow of the target's filter: compared with what the target applied
(`shadow_tolerance`), never sent. The end of the test for the link is `ending`, (state,
reason, exit code), which the node reads from its executor.
"""
import dataclasses
import math
import threading
import time
from array import array

import numpy as np

from ds_controller.safety import Interlock
from .master_clock import MissCounter, RunTimer
from .daq_protocol import (ACK, COMMAND, DESCRIPTION, END, HELLO, MAX_UNAUTHENTICATED,
                           REFUSED, SENSORS, START, STOP, LinkSetup, Packet, ProtocolError,
                           RigDescription, TargetFilter, VersionMismatch, decode, encode,
                           new_nonce, ramp_in_gain, session_of)
from .timing import LatencyLog, clock_drift_ppm, sample_time_ns

__all__ = ['RigLink', 'FAULT_COUNTS']

FAULT_COUNTS = ('skipped', 'duplicates', 'out_of_order', 'checksum_errors', 'malformed',
                'nan_frames', 'missed', 'late_commands', 'shadow_checked', 'shadow_unchecked',
                'unauthenticated')
SHADOW_WAIT_S = 5.0              # after the target's END, for the shadow of the last frames


class RigLink:
    """The link to one rig for one test.

    Parameters
    ----------
    params : dict
        The hardware_bridge's resolved parameters (`ds_testbed.scenario.NODE_PARAMS`): fs,
        controller_location, io_latency, max_missed, max_command_age, command_volts,
        frame_timeout, link_timeout, ramp_in_time, shadow_tolerance, bench_mode.
    channels : sequence of str
        The sensor channels this side expects, in the rig's order.
    limits : SafetyLimits
        The interlock's limits.
    inputs : FrameInputs
        Where the interlock finds LVDT and A_p dP in a frame.
    calibration, offset : ndarray
        Per channel: SI value = calibration * (volts - offset).
    command_calibration : float
        Program command [m] per volt.
    publish : callable
        ``publish(k, values, applied)``: frame k in SI, and the command [m] the rig reports it
        applies from tick k on (called from the receive thread, outside the lock).
    log : logger
        With ``info`` and ``warning`` (the node's ROS logger, or `logging`'s).
    """

    def __init__(self, params, channels, limits, inputs, calibration, offset,
                 command_calibration, publish, log):
        self.params = params
        self.fs = params['fs']
        self.on_target = params['controller_location'] == 'target'
        self.latency = 0 if self.on_target else params['io_latency']
        self.channels, self.limits, self.inputs = list(channels), limits, inputs
        self.calibration, self.offset = calibration, offset
        self.command_calibration = command_calibration
        self.publish, self.log = publish, log
        self.transport = self.description = None
        self.interlock = Interlock(limits, self.fs)
        self.lock = threading.Lock()        # interlock, command sending, the latest frame
        self.running = False                # the receive thread runs
        self.ending = None                  # (state, reason, exit code), for the node
        self._receiver = None
        self.reset_counters()

    def reset_counters(self):
        self.k = -1                          # last published frame
        self.published = 0                   # frames published (the rest were lost or bad)
        self.frame = None                    # its values in SI
        self.received_at = {}                # sample -> perf_counter at arrival
        self.arrivals = array('d')          # arrival of published frames [s] (on_frame)
        self.arrival_k = array('q')         # ... and their sample indices
        self.answer_time = LatencyLog()      # frame received -> its command sent [s]
        self.applied = {}                   # sample -> volts the target applied (target)
        self.shadow_until = math.inf        # the shadow follows the target up to this frame
        self.shadow_max_diff = 0.0
        self.last_command_k = -1
        self.counts = dict.fromkeys(FAULT_COUNTS, 0)
        self._misses = MissCounter(self.params['max_missed'])   # counts['missed'] is its
        self.last_applied = 0.0             # the command the rig's last frame reports [V]
        self.trip_sample = None             # the last frame before a trip of the link
        self.ramp_start = None              # the first sample answered by the ramp
        self.stop_reason = None
        self.run_timer = RunTimer()

    def reset_interlock(self):
        """A new, untripped interlock (configure, and cleanup: the deliberate reset)."""
        self.interlock = Interlock(self.limits, self.fs)

    # -- before START --------------------------------------------------------------------
    def connect(self, transport):
        """HELLO until the rig describes itself, within link_timeout; then check what it says
        against this side (`ProtocolError` naming every mismatch). Sets the link's latency on
        the target (its filter's). Returns the `RigDescription`."""
        self.transport = transport
        deadline = time.monotonic() + self.params['link_timeout']
        nonce = new_nonce()                     # this session's, in every tag from now on
        d = None
        while d is None and time.monotonic() < deadline:
            transport.send(encode(Packet(HELLO, aux=nonce)))
            data = transport.receive(0.2)
            if data is None:
                continue
            try:
                packet = decode(data)
            except VersionMismatch:
                raise                           # refused by the caller
            except ProtocolError:
                continue                        # damaged: ask again
            if packet.type == DESCRIPTION:
                transport.session = session_of(nonce, packet.time_ns)
                d = RigDescription.from_packet(packet)
        if d is None:
            unauthenticated = (f'; {transport.unauthenticated} datagram(s) failed '
                               'authentication: do the two sides have the same link key?'
                               if transport.unauthenticated else '')
            raise ProtocolError(f"no description from the rig within "
                                f"{self.params['link_timeout']:g} s (link_timeout): is the "
                                'target running at this address, with an authenticated link '
                                f'on both sides or on neither?{unauthenticated}')
        problems = d.mismatches(self.fs, self.channels, self.calibration, self.offset,
                                self.command_calibration)
        if self.on_target and d.filter_states == 0:
            problems.append("controller_location 'target': this target runs no DS filter "
                            "(use 'graph')")
        elif not self.on_target and self.params['io_latency'] > d.max_latency:
            problems.append(f"io_latency = {self.params['io_latency']} samples: this target "
                            f'supports 1 to {d.max_latency}')
        if problems:
            raise ProtocolError('; '.join(problems))
        if self.on_target:
            self.latency = d.filter_latency
        self.description = d
        return d

    def link_setup(self, controller=None, ds_params=None):
        """The `LinkSetup` of this test: the latency, the limits, the ramp-in and, on the
        target, the DS filter of `controller` (the ds_controller's config; controller none: a
        filter of no states) with the input and reference of its parameters `ds_params`."""
        p, lim = self.params, self.limits
        # the target's own watchdog acts only where this side could not (max_missed, then
        # frame_timeout)
        max_held = p['max_missed'] + math.ceil(p['frame_timeout'] * self.fs)
        setup = LinkSetup(max(1, self.latency), (lim.stroke, lim.rate, lim.force,
                                                 lim.ramp_time),
                          p['ramp_in_time'] * self.fs, max_held, bench=p['bench_mode'])
        if not self.on_target:
            return setup
        f = controller.get('filter') or {'A': [], 'B': [], 'C': [], 'D': 0.0,
                                         'identifier': 'none (reference only)'}
        return dataclasses.replace(setup, filter=TargetFilter(
            tuple(f['A']), tuple(f['B']), tuple(f['C']), float(f['D']),
            self.channels.index(ds_params['measured_channel']),
            bool(ds_params['use_reference']), f['identifier']))

    def load_setup(self, setup):
        """CONFIGURE until the target acknowledges this very setup (its checksum and
        identifier echoed) or refuses it; `ProtocolError` then, or after link_timeout."""
        data, checksum = encode(setup.packet()), setup.checksum()
        name = setup.filter.identifier if setup.filter else ''
        deadline = time.monotonic() + self.params['link_timeout']
        while time.monotonic() < deadline:
            self.transport.send(data)
            reply = self.transport.receive(0.2)
            try:
                packet = decode(reply) if reply is not None else None
            except ProtocolError:
                continue
            if packet is None or packet.aux != checksum:
                continue
            if packet.type == REFUSED:
                raise ProtocolError(packet.text)
            if packet.type == ACK:
                if packet.text != name:
                    raise ProtocolError(f'the target echoed filter {packet.text!r}, not '
                                        f'{name!r}')
                if setup.filter:
                    self.log.info(f'DS filter {name!r} ({setup.filter.states} states, '
                                  f'checksum {checksum:08x}) loaded onto the target')
                return
        raise ProtocolError(f"no answer to the link setup within "
                            f"{self.params['link_timeout']:g} s (link_timeout)")

    def start(self, thread=True):
        """START the rig, and the receive thread (`thread` False: the caller runs
        `run_receiver` itself)."""
        self.reset_counters()
        self.running = True
        if thread:
            self._receiver = threading.Thread(target=self.run_receiver, daemon=True)
            self._receiver.start()
        self.run_timer.start()
        self.transport.send(encode(Packet(START)))

    # -- the receive thread ----------------------------------------------------------------
    def run_receiver(self):
        try:
            self._receive()
        except Exception as exc:  # noqa: BLE001 - reported as the end of the test, not lost
            self._end('failed', f'hardware_bridge receive thread: {type(exc).__name__}: {exc}',
                      1)

    def _receive(self):
        timeout = self.params['frame_timeout']
        last = time.perf_counter()
        while self.running:
            data = self.transport.receive(min(timeout, 0.05))
            now = time.perf_counter()
            if self.transport.unauthenticated >= MAX_UNAUTHENTICATED:
                self._link_lost(f'{self.transport.unauthenticated} datagrams failed '
                                'authentication (a wrong key, or a forger on the link)')
                return
            if data is None:
                if now - last > timeout:
                    self._link_lost(f'no sensor frame for {timeout:g} s (frame_timeout)')
                    return
                continue
            try:
                packet = decode(data)
            except ProtocolError as exc:
                self.counts['checksum_errors' if 'checksum' in str(exc) else 'malformed'] += 1
                continue
            if packet.type == END:
                self._on_end(packet.text)
                return
            if packet.type != SENSORS or len(packet.values) != len(self.channels) + 1:
                self.counts['malformed'] += 1
                continue
            last = now
            self.on_frame(packet, now, self.transport.arrived_ns)

    def _on_end(self, text):
        """The target's END: the record played, or the ramp after a STOP done. On the target,
        the DS controller's shadow of the last frames is waited for (SHADOW_WAIT_S)."""
        deadline = time.monotonic() + SHADOW_WAIT_S
        while self.on_target and self.last_command_k < self.k and \
                time.monotonic() < deadline and not self.interlock.tripped:
            time.sleep(0.01)
        why = f' ({text})' if text else ''
        if self.stop_reason == 'deactivated':
            self._end('failed', f'deactivated at sample {self.k}, before the end of the '
                      f'record; command ramped to zero{why}', 1)
        elif self.interlock.tripped:
            how = 'the target ramped the command to zero' if self.on_target else \
                'the record ended during the ramp to zero'
            self._end('failed', f'interlock tripped: {self.interlock.reason}; {how}{why}', 1)
        elif text:
            self._end('failed', f'the target ended the test: {text}', 1)
        else:
            self._end('finished', '', 0)

    def on_frame(self, packet, now, arrived_ns=None):
        """Check, count and publish one sensor frame that arrived at `now` (perf_counter; the
        kernel's receive time `arrived_ns` [ns, CLOCK_REALTIME] where the link has it, for the
        rig's clock drift: a receive thread that falls behind, as on a loaded machine, stamps
        its frames late with `now`, the kernel does not). The frame is published after the lock
        is released: the command for the previous frame does not wait for two publishes."""
        k, counts = packet.sample, self.counts
        if k <= self.k:
            counts['duplicates' if k == self.k else 'out_of_order'] += 1
            return
        raw = np.asarray(packet.values)
        values, applied = self.calibration * (raw[:-1] - self.offset), raw[-1]
        with self.lock:
            if k > self.k + 1:
                counts['skipped'] += k - self.k - 1     # lost, or late: never published
                if self.on_target:
                    self._stop_shadow(self.k, f'frame {self.k + 1} lost on the link')
            self.k = k
            finite = bool(np.all(np.isfinite(values)))
            if not finite:
                counts['nan_frames'] += 1
                bad = [c for c, v in zip(self.channels, values) if not math.isfinite(v)]
                self._trip(f'sensor frame {k}: {bad} not a number (frame not published)')
            elif k >= self.latency and not self.interlock.tripped:
                end = self._misses.tick(packet.aux == k - self.latency)
                counts['missed'] = self._misses.missed
                if end:
                    self._trip(f'{self._misses.in_row} ticks in a row without a fresh '
                               'command (max_missed)')
            self.last_applied = applied          # what the rig says it applies [V]
            if finite and self.on_target:
                self._check_applied(k, values, applied)
            if finite:
                self.frame = values
                self.received_at[k] = now
                self.received_at.pop(k - 4 - self.latency, None)
                self.arrivals.append(now if arrived_ns is None else arrived_ns * 1e-9)
                self.arrival_k.append(k)
            if self.interlock.tripped:
                self._ramp_down(k)
        if finite:
            self.published += 1
            self.publish(k, values, float(applied) * self.command_calibration)

    def _trip(self, reason):
        """Trip the interlock for a reason of the link (callers hold the lock)."""
        if not self.interlock.tripped:
            self.trip_sample = self.k
            self.interlock.trip(f'{reason} at sample {self.k}')

    def trip(self, reason):
        """Trip from outside the link (a failed peer, cross-talk, the lifecycle)."""
        with self.lock:
            self._trip(reason)

    def _check_applied(self, k, values, volts):
        """The target's command for frame k through this side's interlock (kept for the
        shadow check of `command`; callers hold the lock)."""
        self.applied[k] = volts
        self.applied.pop(k - 4096, None)
        if not self.interlock.tripped:
            self.interlock.k = k
            self.interlock.step(volts * self.command_calibration, *self.inputs.interlock(values))
            if self.interlock.tripped:
                self.trip_sample = k

    def _ramp_down(self, k):
        """After a trip: STOP, again with every frame until the target's END. The target
        ramps its command to zero over the setup's ramp_time on its own tick (never a step,
        and no stall of this process in it), then ends."""
        if self.ramp_start is None:
            self.ramp_start = k
        self.transport.send(encode(Packet(STOP)))

    def _link_lost(self, reason):
        """No frames: STOP. A target that hears it ramps down; one that does not, ramps down
        on its own after the setup's max_held ticks without a fresh command."""
        with self.lock:
            self._trip(reason)         # from now on no command of the controller
            self.ramp_start = self.k + 1
        for _ in range(3):             # UDP: say it more than once
            self.transport.send(encode(Packet(STOP)))
        self._end('failed', f'interlock tripped: {self.interlock.reason}; STOP sent (the '
                  'target ramps the command to zero)', 1)

    def _end(self, state, reason, code):
        self.running = False
        self.ending = (state, reason, code)

    # -- the command path ------------------------------------------------------------------
    def command(self, k, u):
        """The DS controller's program command `u` [m] answering frame k."""
        if not self.running:
            return
        with self.lock:
            if self.interlock.tripped or k <= self.last_command_k or self.frame is None:
                return
            previous, self.last_command_k = self.last_command_k, k
            if self.on_target:
                self._compare_shadow(k, u, previous)
                return
            if self.k >= k + self.latency:              # its tick has passed
                self.counts['late_commands'] += 1
                if self.k >= k + self.latency + self.params['max_command_age']:
                    return                              # too old to help: the rig holds
            volts = u / self.command_calibration
            if abs(volts) > self.params['command_volts']:   # a NaN: the interlock trips
                self._trip(f'program command {u!r} m = {volts:.4g} V beyond '
                           f"+-{self.params['command_volts']:g} V (command_volts)")
                return
            self.interlock.k = k                # its trip reasons name the frame's sample
            u_out = self.interlock.step(self._ramp_in(k) * u, *self.inputs.interlock(self.frame))
            if self.interlock.tripped:
                return                              # the ramp goes out with the next frames
            self.transport.send(encode(Packet(COMMAND, k + 1, k, sample_time_ns(k, self.fs),
                                              values=(u_out / self.command_calibration,))))
            self._answered(k)

    def _answered(self, k):
        sent = self.received_at.get(k)
        if sent is not None:
            self.answer_time.append(time.perf_counter() - sent)

    def _ramp_in(self, k):
        return ramp_in_gain(k, self.params['ramp_in_time'] * self.fs)

    def _stop_shadow(self, last, why):
        """The shadow cannot follow the target's filter past frame `last` (`why`): compare no
        later frame; the earliest such stop holds (callers hold the lock)."""
        if last < self.shadow_until:
            self.shadow_until = last
            self.log.warning(f"{why}: the DS controller's shadow stops following the target's "
                             f'filter after sample {last}; the interlock still checks every '
                             'applied command')

    def _compare_shadow(self, k, u, previous):
        """On the target: the DS controller's command for frame k (its shadow of the target's
        filter, through the same ramp-in) against what the target applied; a difference
        beyond shadow_tolerance trips the interlock (callers hold the lock). A shadow that
        skipped frames (after `previous`: frames the DS controller never got) cannot follow
        the target's filter further: the comparison stops there."""
        if k > previous + 1:
            self._stop_shadow(previous, f"the DS controller's shadow skipped samples "
                              f'{previous + 1}..{k - 1} (frames it never got)')
        applied = self.applied.get(k)
        if applied is None or k > self.shadow_until:
            self.counts['shadow_unchecked'] += 1
            return
        self._answered(k)
        shadow = self._ramp_in(k) * u / self.command_calibration
        diff = abs(applied - shadow)
        self.counts['shadow_checked'] += 1
        self.shadow_max_diff = max(self.shadow_max_diff, diff)
        if not diff <= self.params['shadow_tolerance']:         # a NaN fails here too
            self._trip(f'the target applied {applied:.9g} V at sample {k}, the DS '
                       f"controller's shadow is {shadow:.9g} V: {diff:.3g} V apart, beyond "
                       f"shadow_tolerance {self.params['shadow_tolerance']:g} V")

    # -- the end ---------------------------------------------------------------------------
    def deactivate(self, reason):
        """Trip for `reason`, wait (at most the ramp and 2 s) for the target's END after its
        ramp to zero, close the link."""
        if self.running:
            with self.lock:
                self._trip(reason)
                self.stop_reason = 'deactivated'
            deadline = time.monotonic() + self.limits.ramp_time + 2.0
            while self.running and time.monotonic() < deadline:
                time.sleep(0.01)
            self.close()

    def stop_rig(self):
        """STOP to a running rig (Ctrl-C): it ramps its command to zero."""
        if self.running and self.transport is not None:
            with self.lock:
                self.transport.send(encode(Packet(STOP)))

    def close(self):
        self.running = False
        if self._receiver is not None and self._receiver is not threading.current_thread():
            self._receiver.join(timeout=1.0)
        self._receiver = None
        if self.transport is not None:
            self.counts['unauthenticated'] = self.transport.unauthenticated
            self.transport.close()
            self.transport = None

    def statistics(self, whole=True):
        """The link's counts, and the latency tail of the whole test; a running status
        (`whole` False) has the latency of the answers since the previous one only."""
        stats = {'samples': self.k + 1, 'published': self.published, **self.counts,
                 'controller_location': self.params['controller_location'],
                 'io_latency': self.latency,
                 'interlock': 'tripped' if self.interlock.tripped else 'ok',
                 'applied_at_end_v': f'{self.last_applied + 0.0:.6g}',   # no -0
                 'reason': self.interlock.reason}
        stats.update(self.run_timer.statistics(self.k + 1, self.fs))
        stats.update(self.answer_time.whole() if whole else self.answer_time.recent())
        if not whole:
            return stats
        with self.lock:                     # the receive thread appends to these
            k, t = np.array(self.arrival_k), np.array(self.arrivals)
        if self.on_target:
            stats['shadow_max_diff_v'] = f'{self.shadow_max_diff:.3g}'
        if len(t) > 2 * self.fs:
            stats['rig_clock_ppm'] = f'{clock_drift_ppm(k, t, self.fs):.0f}'
        return stats
