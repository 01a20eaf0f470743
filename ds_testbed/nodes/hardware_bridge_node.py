"""hardware_bridge: the ROS side of the link to the rig's real-time target (a lifecycle node).

It replaces plant_sim and hydraulic_controller in a rig run (the analog K_e/K_p loop is in the
rig), with the same topics, types, units, QoS and channel names as plant_sim, and it is the
master of the test (`ds_testbed.topics.MASTERS`). The rig owns the clock: each sensor frame is
published on /testbed/sensors as it arrives (stamp = its sample time, values converted from
volts with ``calibration.*`` and ``offset.*``, Table 3.2 by default); the DS controller's
program_command(k) goes through this node's own interlock and back to the rig as a command
frame echoing k. Protocol: docs/daq_protocol.md.

Lifecycle (standard services ``~/change_state``, ``~/get_state``, ...; with ``autostart`` the
node drives configure -> activate itself):

- configure: open the link, ask the rig to describe itself, refuse a protocol version, sample
  rate, channel list or calibration that disagrees with this node's configuration;
- activate: once the graph is up and the generator's excitation matches the rig's record,
  START; the command is ramped in from zero over ``ramp_in_time``;
- deactivate: ramp the command to zero, STOP the rig; the test ends as failed (stopped early);
- cleanup / shutdown: close the link (cleanup also resets a latched interlock).

Faults: frames lost, duplicated, out of order (older than the last published: not published),
damaged (checksum) or malformed are counted and dropped; a frame with a NaN is not published
and trips the interlock; `max_missed` ticks in a row where the rig had no fresh command (the
rig says which command it applied) trip it; no frame for `frame_timeout` trips it. A trip ramps
the command to zero over ``limit.ramp_time``, latches, is reported, STOPs the rig and fails the
test. Exit status: 0 finished, 1 tripped or failed, 2 refused (parameters, protocol mismatch).
"""
import dataclasses
import ipaddress
import math
import sys
import threading
import time
from array import array

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from ds_controller.frame_inputs import FrameInputs
from ds_controller.safety import Interlock
from ds_sim.params import ParameterError, check_positive
from ..build import interlock_limits, sensor_channels, testbed_models
from ..daq_protocol import (ACK, COMMAND, COMMAND_CALIBRATION, DESCRIPTION, END, HELLO,
                           MAX_UNAUTHENTICATED, RECORD_CHECK_SAMPLES, REFUSED as REFUSED_PACKET,
                           SENSORS as SENSOR_FRAME, START, STOP, TABLE_3_2,
                           AuthenticatedTransport, LinkKey, LinkSetup, Packet, ProtocolError,
                           RigDescription, TargetFilter, UdpTransport, VersionMismatch, decode,
                           encode, new_nonce, ramp_in_gain, record_fingerprint, session_of)
from ..excitation import ExcitationGap, ExcitationStream
from .ros_common import (APPLIED_COMMAND, CLOCK, CONFIG, CONFIG_QOS, EXCITATION,
                         EXCITATION_QOS, LOOP_QOS, PROGRAM_COMMAND, SENSORS, NodeFailure,
                         TestbedNode, main_for, set_stamp, with_run_id)
from ..scenario import load_scenario, resolve
from ..timing import (LatencyLog, clock_drift_ppm, sample_index, sample_time_ns,
                     stamp_to_ns)

__all__ = ['HardwareBridgeNode', 'main']

LOOP_PEERS = ('ds_controller', 'signal_generator')
REFUSED_EXIT = 2                 # exit status of a refused configuration
# the graph ready, wait this long before START: a writer can see its reader matched before the
# reader has matched the writer (its first frames would be lost), as plant_sim waits 0.3 s
START_SETTLE_S = 0.5
SHADOW_WAIT_S = 5.0              # after the target's END, for the shadow of the last frames


class HardwareBridgeNode(TestbedNode, LifecycleNode):
    """The hardware_bridge node (parameters: `ds_testbed.scenario.NODE_PARAMS`)."""

    def __init__(self, name='hardware_bridge', **kwargs):
        super().__init__(name, spec_name='hardware_bridge', **kwargs)
        p = self.params
        self.fs = p['fs']
        self.on_target = p['controller_location'] == 'target'
        self.latency = 0 if self.on_target else p['io_latency']
        if p['rig_port'] == 0:
            raise NodeFailure("'rig_port' = 0 is refused: give the rig's UDP port, in "
                              '[1, 65535]')
        self.rig = self._rig_description(p['rig_description'])
        plant_p, plant_g = self.rig['plant_sim']
        try:
            self.channels = sensor_channels(plant_p, plant_g)
            amd = testbed_models(plant_p, plant_g)[0]
            self.area = amd.piston_area
            self.limits = interlock_limits(self.groups, amd, p['bench_mode'])
        except ParameterError as exc:
            raise NodeFailure(str(exc)) from exc
        if p['bench_mode']:
            if not _on_this_machine(p['rig_host']):
                raise NodeFailure(f"'bench_mode' = True is refused for the rig at "
                                  f"{p['rig_host']}: allowed only for the DAQ emulator on this "
                                  'machine (rig_host 127.0.0.0/8)')
            self.get_logger().warning(f'bench mode: interlock limits {self.limits}')
        self.link_key = self._link_key(p['link_key_file'], p['rig_host'])
        self.inputs = FrameInputs(self.channels, piston_area=self.area)
        self.calibration, self.offset, self.command_calibration = self._calibrations()
        self.sensors_pub = self.create_publisher(JointState, SENSORS, LOOP_QOS)
        self.applied_pub = self.create_publisher(JointState, APPLIED_COMMAND, LOOP_QOS)
        self.clock_pub = self.create_publisher(Clock, CLOCK, LOOP_QOS)
        self.create_loop_subscription(JointState, PROGRAM_COMMAND, self._on_command, LOOP_QOS)
        self.create_loop_subscription(JointTrajectory, EXCITATION, self._on_excitation,
                                      EXCITATION_QOS)
        self.create_subscription(String, CONFIG, self._on_config, CONFIG_QOS)
        self._frame_msg = self.loop_message(JointState(name=list(self.channels)))
        self._applied_msg = self.loop_message(JointState(name=['amd']))
        self._clock_msg = Clock()
        self.peer_params, self.ready_peers = {}, set()
        self.controller = None              # the ds_controller's config (its filter)
        self.table = ExcitationStream('shake_table')  # the generator's, to check the rig's
        self.transport = self.description = None
        self.end_reason = ''
        self.interlock = Interlock(self.limits, self.fs)
        self._lock = threading.Lock()       # interlock, command sending, the latest frame
        self._receiver = None
        self._running = False               # the receive thread runs
        self._ending = None                 # (state, reason, exit code) for the executor
        self._start_timer = None
        self.reset_counters()
        self.publish_config()
        self._publish_rig_configs()
        self.create_timer(0.02, self._poll)
        self.create_timer(1.0, self._report_running)
        if p['autostart']:
            self._autostart_timer = self.create_timer(0.05, self._autostart)

    # -- configuration -----------------------------------------------------------------------
    @staticmethod
    def _link_key(path, host):
        """The `LinkKey` of the rig link, or None (refused for a rig not on this machine)."""
        if not path:
            if not _on_this_machine(host):
                raise NodeFailure(f"'link_key_file' = '' is refused for the rig at {host}: a "
                                  'rig not on this machine needs an authenticated link (the '
                                  "lab's key file, mode 600; docs/daq_protocol.md)")
            return None
        try:
            return LinkKey.from_file(path)
        except (OSError, ValueError) as exc:
            raise NodeFailure(f"parameter 'link_key_file' = {path!r} is refused: {exc}") \
                from None

    def _rig_description(self, path):
        """The rig as the scenario describes it: its plant_sim and hydraulic_controller
        sections, resolved (published to the bag, so a rig test is analysed like a sim one)."""
        if not path:
            raise NodeFailure("'rig_description' is refused: '' (give the scenario file whose "
                              'plant_sim and hydraulic_controller sections describe the rig)')
        try:
            raw = load_scenario(path)
            rig = {spec: resolve(spec, raw[spec]) for spec in
                   ('plant_sim', 'hydraulic_controller')}
        except ParameterError as exc:
            raise NodeFailure(f'rig_description {path}: {exc}') from exc
        for spec, (params, _) in rig.items():
            params['clock'] = 'wall'        # the rig ticks on its own clock
            if params['fs'] != self.fs:
                raise NodeFailure(f"parameter 'fs' disagrees: hardware_bridge {self.fs:g} Hz, "
                                  f"rig description {spec} {params['fs']:g} Hz")
        return rig

    def _calibrations(self):
        cal = {**TABLE_3_2, 'program_command': COMMAND_CALIBRATION}
        off = dict.fromkeys(self.channels, 0.0)
        for label, table in (('calibration', cal), ('offset', off)):
            for name, value in self.groups.get(label, {}).items():
                if name not in table:
                    raise NodeFailure(str(ParameterError(
                        f'{label}.{name}', value, f'one of {sorted(table)}')))
                try:
                    table[name] = check_positive(f'{label}.{name}', value) \
                        if label == 'calibration' else float(value)
                except (ParameterError, TypeError, ValueError) as exc:
                    raise NodeFailure(f'{label}.{name} = {value!r}: a number ({exc})') from exc
        return (np.array([cal[c] for c in self.channels]),
                np.array([off[c] for c in self.channels]), cal['program_command'])

    def _publish_rig_configs(self):
        for spec, (params, groups) in self.rig.items():
            body = {'node': self.get_name(), 'spec': spec, 'groups': groups,
                    'params': {**params, 'run_id': self.params['run_id']},   # of this run
                    'described_by': f"rig_description {self.params['rig_description']}"}
            self.config_pub.publish(String(data=yaml.safe_dump(body, sort_keys=False)))

    def _on_config(self, msg):
        body = self.read_config(msg)
        if body is not None and body.get('node') != self.get_name():
            self.peer_params[body['spec']] = body['params']
            if body['spec'] == 'ds_controller' and 'designed_for' in body:
                self.controller = body

    def on_peer_ready(self, name):
        self.ready_peers.add(name)

    # -- lifecycle ---------------------------------------------------------------------------
    def _autostart(self):
        self._autostart_timer.cancel()
        if self.trigger_configure() == TransitionCallbackReturn.SUCCESS:
            self.trigger_activate()              # else refused: on_configure ended the test

    def on_configure(self, state):
        p = self.params
        self.transport = UdpTransport(peer=(p['rig_host'], p['rig_port']))
        if self.link_key is not None:
            self.transport = AuthenticatedTransport(self.transport, self.link_key)
        where = f"{p['rig_host']}:{p['rig_port']}"
        try:
            self.description = self._hello(where)
            problems = self.description.mismatches(self.fs, self.channels, self.calibration,
                                                   self.offset, self.command_calibration)
            d = self.description
            if self.on_target and d.filter_states == 0:
                problems.append("controller_location 'target': this target runs no DS filter "
                                "(use 'graph')")
            elif not self.on_target and p['io_latency'] > d.max_latency:
                problems.append(f"io_latency = {p['io_latency']} samples: this target "
                                f'supports 1 to {d.max_latency}')
            if problems:
                raise ProtocolError('; '.join(problems))
        except ProtocolError as exc:
            self._refuse(f'the rig at {where} is refused: {exc}')
            return TransitionCallbackReturn.FAILURE
        if self.on_target:
            self.latency = d.filter_latency
        where_runs = 'the target' if self.on_target else 'the graph'
        self.get_logger().info(f'rig at {where}: {len(d.channels)} channels at {d.fs:g} Hz, '
                               f'record of {d.record_samples} samples; the DS filter on '
                               f'{where_runs}, I/O latency {self.latency} sample(s)')
        self.interlock = Interlock(self.limits, self.fs)
        self.publish_config({'rig': {'address': where, 'record_samples': d.record_samples,
                                     'channels': list(d.channels)},
                             'link': {'controller_location': p['controller_location'],
                                      'latency_samples': self.latency}})
        return TransitionCallbackReturn.SUCCESS

    def _hello(self, where):
        deadline = time.monotonic() + self.params['link_timeout']
        nonce = new_nonce()                     # this session's, in every tag from now on
        while time.monotonic() < deadline:
            self.transport.send(encode(Packet(HELLO, aux=nonce)))
            data = self.transport.receive(0.2)
            if data is None:
                continue
            try:
                packet = decode(data)
            except VersionMismatch:
                raise                           # refused by the caller
            except ProtocolError:
                continue                        # damaged: ask again
            if packet.type == DESCRIPTION:
                self.transport.session = session_of(nonce, packet.time_ns)
                return RigDescription.from_packet(packet)
        unauthenticated = (f'; {self.transport.unauthenticated} datagram(s) failed '
                           'authentication: do the two sides have the same link key?'
                           if self.transport.unauthenticated else '')
        raise ProtocolError(f"no description from the rig within {self.params['link_timeout']:g}"
                            ' s (link_timeout): is the target running at this address, with an '
                            f'authenticated link on both sides or on neither?{unauthenticated}')

    def finish(self, state='finished', reason=''):
        self.end_reason = reason
        super().finish(state, reason)

    def _refuse(self, reason):
        self._close_link()
        self.get_logger().error(reason)
        if not self.done:
            self.finish('failed', reason)
        self.exit_code = REFUSED_EXIT

    def on_activate(self, state):
        self._ready_since = None
        self._start_timer = self.create_timer(0.05, self._try_start)
        self._activated_at = time.monotonic()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        if self._start_timer is not None:
            self._start_timer.cancel()
        if self._running:
            with self._lock:
                self._trip('deactivated by the lifecycle manager')
                self._stop_reason = 'deactivated'
            deadline = time.monotonic() + self.limits.ramp_time + 2.0
            while self._running and time.monotonic() < deadline:
                time.sleep(0.01)
            self._close_link()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state):
        self._close_link()
        self.interlock = Interlock(self.limits, self.fs)      # the deliberate reset
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        self._close_link()
        self.stop()
        return TransitionCallbackReturn.SUCCESS

    def _close_link(self):
        self._running = False
        if self._receiver is not None and self._receiver is not threading.current_thread():
            self._receiver.join(timeout=1.0)
        self._receiver = None
        if self.transport is not None:
            self.counts['unauthenticated'] = self.transport.unauthenticated
            self.transport.close()
            self.transport = None

    # -- start -------------------------------------------------------------------------------
    def _on_excitation(self, msg):
        try:
            self.table.add(sample_index(stamp_to_ns(msg.header.stamp), self.fs),
                           msg.joint_names, msg.points)
        except ExcitationGap as exc:
            self._end_from_outside(str(exc), str(exc))

    def _record_agrees(self):
        """None while the generator's stream is too short to tell; else the problem ('' if
        the rig plays the record the generator streams)."""
        d = self.description
        if len(self.table) < min(d.record_samples, RECORD_CHECK_SAMPLES) and \
                not self.table.complete:
            return None
        n = self.table.total if self.table.complete else d.record_samples
        if (n, record_fingerprint(self.table.samples)[1]) != (d.record_samples, d.record_crc):
            return (f'the rig plays a table record of {d.record_samples} samples that differs '
                    f'from the signal generator\'s ({n} samples): check both use this scenario')
        return ''

    def _peers_problem(self):
        """None while a peer's config is missing, else '' or what disagrees."""
        if not all(spec in self.peer_params for spec in LOOP_PEERS):
            return None
        for spec in LOOP_PEERS:
            fs = self.peer_params[spec].get('fs')
            if fs != self.fs:
                return (f"parameter 'fs' disagrees between nodes: hardware_bridge "
                        f"{self.fs:g} Hz, {spec} {fs} Hz (set it in /**)")
        if self.peer_params['ds_controller'].get('clock') != 'wall':
            return ("ds_controller runs with clock 'lockstep': a rig test needs clock: wall "
                    'in /** (the rig owns the clock)')
        return ''

    def _try_start(self):
        if self.done or self._running:
            return
        r = 1 if self.params['with_recorder'] else 0
        a = 1 if self.params['with_analyzer'] else 0
        ready = self.sensors_pub.get_subscription_count() >= 1 + r + a and \
            self.count_subscribers(EXCITATION) >= 1 + r and 'ds_controller' in self.ready_peers \
            and self.controller is not None
        peers = self._peers_problem()
        record = self._record_agrees() if ready and peers == '' else None
        problem = next((x for x in (peers, record) if x), None)
        if problem:
            self._start_timer.cancel()
            self._refuse(problem)
            return
        if not ready or peers is None or record is None:
            self._ready_since = None
            if time.monotonic() - self._activated_at > self.params['start_timeout']:
                self._start_timer.cancel()
                missing = [s for s in LOOP_PEERS if s not in self.peer_params]
                self.finish('failed', f"the graph did not come up within "
                            f"{self.params['start_timeout']:g} s (start_timeout); no config "
                            f"from: {missing or 'none missing, subscriptions incomplete'}")
            return
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < START_SETTLE_S:
            return
        self._start_timer.cancel()
        try:
            self._load_setup()
        except ProtocolError as exc:
            self._refuse(f'the rig refused the link setup: {exc}')
            return
        self._start_streaming()

    def link_setup(self):
        """The `LinkSetup` of this test: the latency, the limits, the ramp-in and, on the
        target, the ds_controller's filter (controller none: a filter of no states)."""
        lim = self.limits
        # the target's own watchdog acts only where this node could not (max_missed, then
        # frame_timeout)
        max_held = self.params['max_missed'] + math.ceil(self.params['frame_timeout'] * self.fs)
        setup = LinkSetup(max(1, self.latency), (lim.stroke, lim.rate, lim.force,
                                                 lim.ramp_time),
                          self.params['ramp_in_time'] * self.fs, max_held,
                          bench=self.params['bench_mode'])
        if not self.on_target:
            return setup
        f = self.controller.get('filter') or {'A': [], 'B': [], 'C': [], 'D': 0.0,
                                              'identifier': 'none (reference only)'}
        peer = self.peer_params['ds_controller']
        return dataclasses.replace(setup, filter=TargetFilter(
            tuple(f['A']), tuple(f['B']), tuple(f['C']), float(f['D']),
            self.channels.index(peer['measured_channel']), bool(peer['use_reference']),
            f['identifier']))

    def _load_setup(self):
        """CONFIGURE until the target acknowledges this very setup (its checksum and
        identifier echoed) or refuses it; `ProtocolError` then, or after link_timeout."""
        setup = self.link_setup()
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
            if packet.type == REFUSED_PACKET:
                raise ProtocolError(packet.text)
            if packet.type == ACK:
                if packet.text != name:
                    raise ProtocolError(f'the target echoed filter {packet.text!r}, not '
                                        f'{name!r}')
                if setup.filter:
                    self.get_logger().info(f'DS filter {name!r} ({setup.filter.states} '
                                           f'states, checksum {checksum:08x}) loaded onto '
                                           'the target')
                return
        raise ProtocolError(f"no answer to the link setup within {self.params['link_timeout']:g}"
                            ' s (link_timeout)')

    def _start_streaming(self):
        self.hold_collector()                # as plant_sim's wall clock: no collector pauses
        self.reset_counters()
        self._running = True
        self._receiver = threading.Thread(target=self._receive_loop, daemon=True)
        self._receiver.start()
        self.started_at = time.monotonic()
        self.transport.send(encode(Packet(START)))

    def reset_counters(self):
        self.k = -1                          # last published frame
        self.published = 0                   # frames published (the rest were lost or bad)
        self.frame = None                    # its values in SI
        self.received_at = {}                # sample -> perf_counter at arrival
        self.arrivals = array('d')          # perf_counter at arrival of published frames
        self.arrival_k = array('q')         # ... and their sample indices
        self.answer_time = LatencyLog()      # frame received -> its command sent [s]
        self.applied = {}                   # sample -> volts the target applied (target)
        self.shadow_until = math.inf        # the shadow follows the target up to this frame
        self.shadow_max_diff = 0.0
        self.last_command_k = -1
        self.counts = dict.fromkeys(('skipped', 'duplicates', 'out_of_order', 'checksum_errors',
                                     'malformed', 'nan_frames', 'missed', 'late_commands',
                                     'shadow_checked', 'shadow_unchecked',
                                     'unauthenticated'), 0)
        self._missed_in_row = 0
        self.last_applied = 0.0             # the command the rig's last frame reports [V]
        self.trip_sample = None             # the last frame before a trip of the link
        self.ramp_start = None              # the first sample answered by the ramp
        self._stop_reason = None
        self._trip_reported = False
        self.started_at = self.finished_at = None

    # -- the receive thread ------------------------------------------------------------------
    def _receive_loop(self):
        try:
            self._receive()
        except Exception as exc:  # noqa: BLE001 - reported as the end of the test, not lost
            self._end('failed', f'hardware_bridge receive thread: {type(exc).__name__}: {exc}',
                      1)

    def _receive(self):
        timeout = self.params['frame_timeout']
        last = time.perf_counter()
        while self._running:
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
            if packet.type != SENSOR_FRAME or len(packet.values) != len(self.channels) + 1:
                self.counts['malformed'] += 1
                continue
            last = now
            if self._on_frame(packet, now):
                return

    def _on_end(self, text):
        """The target's END: the record played, or the ramp after a STOP done. On the target,
        the DS controller's shadow of the last frames is waited for (SHADOW_WAIT_S)."""
        deadline = time.monotonic() + SHADOW_WAIT_S
        while self.on_target and self.last_command_k < self.k and \
                time.monotonic() < deadline and not self.interlock.tripped:
            time.sleep(0.01)
        why = f' ({text})' if text else ''
        if self._stop_reason == 'deactivated':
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

    def _on_frame(self, packet, now):
        """Publish one sensor frame; True once the test is over for the link. The frame is
        published after the lock is released: the executor thread's command for the previous
        frame does not wait for two publishes."""
        k, counts = packet.sample, self.counts
        if k <= self.k:
            counts['duplicates' if k == self.k else 'out_of_order'] += 1
            return False
        raw = np.asarray(packet.values)
        values, applied = self.calibration * (raw[:-1] - self.offset), raw[-1]
        with self._lock:
            if k > self.k + 1:
                counts['skipped'] += k - self.k - 1     # lost, or late: never published
                if self.on_target:
                    self._stop_shadow(self.k, f'frame {self.k + 1} lost on the link')
            self.k = k
            finite = bool(np.all(np.isfinite(values)))
            if not finite:
                counts['nan_frames'] += 1
                bad = [c for c, v in zip(self.channels, values) if not math.isfinite(v)]
                self._trip(f'sensor frame {k}: {bad} not a number (frame not '
                                    'published)')
            elif k >= self.latency and packet.aux != k - self.latency and \
                    not self.interlock.tripped:
                counts['missed'] += 1
                self._missed_in_row += 1
                if self._missed_in_row >= self.params['max_missed']:
                    self._trip(f'{self._missed_in_row} ticks in a row without a fresh '
                                        'command (max_missed)')
            else:
                self._missed_in_row = 0
            self.last_applied = applied          # what the rig says it applies [V]
            if finite and self.on_target:
                self._check_applied(k, values, applied)
            if finite:
                self.frame = values
                self.received_at[k] = now
                self.received_at.pop(k - 4 - self.latency, None)
                self.arrivals.append(now)
                self.arrival_k.append(k)
            if self.interlock.tripped:
                self._ramp_down(k)
        if finite:
            self._publish(k, values, applied)
        return False

    def _publish(self, k, values, applied):
        """Frame k, and the command the rig reports it applies from tick k on [m]."""
        ns = sample_time_ns(k, self.fs)
        msg = self._frame_msg
        set_stamp(msg.header.stamp, ns)
        msg.position = values.tolist()
        self.sensors_pub.publish(msg)
        set_stamp(self._applied_msg.header.stamp, ns)
        self._applied_msg.position = [float(applied) * self.command_calibration]
        self.applied_pub.publish(self._applied_msg)
        self.published += 1
        if k % self.params['clock_every'] == 0:
            set_stamp(self._clock_msg.clock, ns)
            self.clock_pub.publish(self._clock_msg)

    def _trip(self, reason):
        """Trip the interlock for a reason of the link (callers hold the lock)."""
        if not self.interlock.tripped:
            self.trip_sample = self.k
            self.interlock.trip(f'{reason} at sample {self.k}')

    def _check_applied(self, k, values, volts):
        """The target's command for frame k through this node's interlock (kept for the
        shadow check of `_on_command`; callers hold the lock)."""
        self.applied[k] = volts
        self.applied.pop(k - 4096, None)
        if not self.interlock.tripped:
            self.interlock.k = k
            self.interlock.step(volts * self.command_calibration, *self.inputs.interlock(values))
            if self.interlock.tripped:
                self.trip_sample = k

    def _ramp_down(self, k):
        """After a trip: STOP, again with every frame until the target's END. The target
        ramps its command to zero over the setup's ramp_time on its own tick (never a step, and
        no stall of this process in it), then ends."""
        if self.ramp_start is None:
            self.ramp_start = k
        self.transport.send(encode(Packet(STOP)))
        return False

    def _link_lost(self, reason):
        """No frames: STOP. A target that hears it ramps down; one that does not, ramps down
        on its own after the setup's max_held ticks without a fresh command."""
        with self._lock:
            self._trip(reason)         # from now on no command of the controller
            self.ramp_start = self.k + 1
        for _ in range(3):             # UDP: say it more than once
            self.transport.send(encode(Packet(STOP)))
        self._end('failed', f'interlock tripped: {self.interlock.reason}; STOP sent (the '
                  'target ramps the command to zero)', 1)

    def _send_command(self, k, u):
        self.transport.send(encode(Packet(COMMAND, k + 1, k, sample_time_ns(k, self.fs),
                                          values=(u / self.command_calibration,))))

    def _end(self, state, reason, code):
        self._running = False
        self._ending = (state, reason, code)

    # -- the command path (executor thread) --------------------------------------------------
    def _on_command(self, msg):
        if not self._running:
            return
        k = sample_index(stamp_to_ns(msg.header.stamp), self.fs)
        u = msg.position[0] if len(msg.position) == 1 else float('nan')
        with self._lock:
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
            if abs(volts) > self.params['command_volts']:      # a NaN fails here too
                self._trip(f'program command {u!r} m = {volts:.4g} V beyond '
                                    f"+-{self.params['command_volts']:g} V (command_volts)")
                return
            gain = self._ramp_in(k)
            frame = self.frame
            self.interlock.k = k                # its trip reasons name the frame's sample
            u_out = self.interlock.step(gain * u, *self.inputs.interlock(frame))
            if self.interlock.tripped:
                return                              # the ramp goes out with the next frames
            self._send_command(k, u_out)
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
            self.get_logger().warning(f'{why}: the DS controller\'s shadow stops following the '
                                      f"target's filter after sample {last}; the interlock "
                                      'still checks every applied command')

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

    # -- the executor side of the end, and diagnostics ---------------------------------------
    def _poll(self):
        lock = self.interlock
        if lock.tripped:
            self.report_trip(lock)
        if self._ending is not None and not self.done:
            state, reason, code = self._ending
            self.finished_at = time.monotonic()
            self.finish(state, reason)
            self.exit_code = max(self.exit_code, code)

    def _report_running(self):
        if self._running and not self.done:
            self.report(DiagnosticStatus.OK, 'running',
                        {'test_state': 'running', **self.statistics(whole=False)})

    def on_peer_failed(self, name, reason):
        self._end_from_outside(f'{name} failed: {reason}', f'{name}: {reason}')

    def on_cross_talk(self, reason):
        self._end_from_outside(reason, reason)

    def _end_from_outside(self, running, before):
        """A running test trips with reason `running` (STOP: the target ramps to zero); one
        not started yet ends as failed with `before`."""
        if self._running:
            with self._lock:
                self._trip(running)
        elif not self.done:
            self.finish('failed', before)

    def on_stop(self):
        if self._running and self.transport is not None:
            with self._lock:
                self.transport.send(encode(Packet(STOP)))   # Ctrl-C: the rig stops too
        self._close_link()

    def statistics(self, whole=True):
        """The link's counts, and the latency tail of the whole test; a running status
        (`whole` False) has the latency of the answers since the previous one only."""
        stats = {'samples': self.k + 1, 'published': self.published, **self.counts,
                 'controller_location': self.params['controller_location'],
                 'io_latency': self.latency,
                 'interlock': 'tripped' if self.interlock.tripped else 'ok',
                 'applied_at_end_v': f'{self.last_applied + 0.0:.6g}',   # no -0
                 'reason': self.interlock.reason}
        if self.started_at is not None:
            elapsed = (self.finished_at or time.monotonic()) - self.started_at
            stats['real_time_factor'] = f'{(self.k + 1) / self.fs / elapsed:.3f}'
        stats.update(self.answer_time.whole() if whole else self.answer_time.recent())
        if not whole:
            return stats
        with self._lock:                    # the receive thread appends to these
            k, t = np.array(self.arrival_k), np.array(self.arrivals)
        if self.on_target:
            stats['shadow_max_diff_v'] = f'{self.shadow_max_diff:.3g}'
        if len(t) > 2 * self.fs:
            stats['rig_clock_ppm'] = f'{clock_drift_ppm(k, t, self.fs):.0f}'
        return stats


def _on_this_machine(host):
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == 'localhost'


def main(args=None):
    return main_for(HardwareBridgeNode, args)


# -- running a rig test in one process (the tests and the benchmark) ---------------------------
def start_emulator(scenario, *options, record=None):
    """Start ``daq_emulator`` on an ephemeral 127.0.0.1 port; returns (process, port)."""
    import subprocess
    cmd = [sys.executable, '-m', 'ds_testbed.daq_emulator', str(scenario), '--port', '0',
           *map(str, options)] + (['--record', str(record)] if record else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if 'listening on' not in line:
        proc.wait(timeout=30)
        raise RuntimeError(f'daq_emulator did not start: {line}{proc.stderr.read()}')
    return proc, int(line.split('listening on ')[1].split(',')[0].rsplit(':', 1)[1])


def run_rig_graph(scenario, port, bag=None, overrides=(), timeout=None, nodes_out=None):
    """The rig graph (hardware_bridge, ds_controller, signal_generator, and the recorder with
    `bag`) in this process, against a target at 127.0.0.1:`port`, every node on ``clock:
    wall``; returns the worst exit code. `nodes_out` (a list) receives the nodes."""
    import rclpy
    from ds_testbed.nodes.ds_controller_node import DSControllerNode
    from .recorder_node import RecorderNode
    from .ros_common import run_nodes, teardown
    from .signal_generator_node import SignalGeneratorNode
    args = ['--ros-args', '--params-file', str(scenario), '-p', 'clock:=wall',
            '-p', f'with_recorder:={"true" if bag else "false"}',
            '-p', f'hardware_bridge:rig_port:={port}',
            '-p', f'hardware_bridge:rig_description:={scenario}']
    if bag:
        args += ['-p', f'recorder:output:={bag}']
    for item in with_run_id(overrides):
        args += ['-p', item]
    context = rclpy.Context()
    rclpy.init(args=args, context=context)
    nodes = [] if nodes_out is None else nodes_out
    classes = ([RecorderNode] if bag else []) + [DSControllerNode, SignalGeneratorNode,
                                                 HardwareBridgeNode]
    try:
        for cls in classes:
            nodes.append(cls(context=context))
        return run_nodes(nodes, timeout=timeout, context=context)
    finally:
        teardown(nodes, context)
