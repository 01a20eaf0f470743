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
import ipaddress
import time

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from ds_controller.frame_inputs import FrameInputs
from ds_sim.params import ParameterError, check_positive
from ..bag.cdr import JointStateEncoder
from ..build import interlock_limits, sensor_channels, testbed_models
from ..daq_protocol import (COMMAND_CALIBRATION, RECORD_CHECK_SAMPLES, TABLE_3_2,
                           AuthenticatedTransport, LinkKey, ProtocolError, UdpTransport,
                           record_fingerprint)
from ..excitation_stream import ExcitationStream
from ..master_clock import StartGate
from ..rig_link import RigLink
from .ros_common import (APPLIED_COMMAND, CLOCK, CONFIG, CONFIG_QOS, EXCITATION, EXCITATION_QOS,
                         LOOP_QOS, PROGRAM_COMMAND, SENSORS, NodeFailure, TestbedNode, main_for)
from ..scenario import load_scenario, resolve
from ..timing import sample_index, sample_time_ns, set_stamp, stamp_to_ns

__all__ = ['HardwareBridgeNode', 'main']

LOOP_PEERS = ('ds_controller', 'signal_generator')
REFUSED_EXIT = 2                 # exit status of a refused configuration
# the graph ready, wait this long before START: a writer can see its reader matched before the
# reader has matched the writer (its first frames would be lost), as plant_sim waits 0.3 s
START_SETTLE_S = 0.5


class HardwareBridgeNode(TestbedNode, LifecycleNode):
    """The hardware_bridge node (parameters: `ds_testbed.scenario.NODE_PARAMS`)."""

    def __init__(self, name='hardware_bridge', **kwargs):
        super().__init__(name, spec_name='hardware_bridge', **kwargs)
        p = self.params
        self.fs = p['fs']
        self.on_target = p['controller_location'] == 'target'
        if p['rig_port'] == 0:
            raise NodeFailure("'rig_port' = 0 is refused: give the rig's UDP port, in "
                              '[1, 65535]')
        self.rig = self._rig_description(p['rig_description'])
        plant_p, plant_g = self.rig['plant_sim']
        try:
            self.channels = sensor_channels(plant_p, plant_g)
            amd = testbed_models(plant_p, plant_g)[0]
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
        self.calibration, self.offset, self.command_calibration = self._calibrations()
        self.link = RigLink(p, self.channels, self.limits,
                            FrameInputs(self.channels, piston_area=amd.piston_area),
                            self.calibration, self.offset, self.command_calibration,
                            self._publish, self.get_logger())
        self.sensors_pub = self.create_publisher(JointState, SENSORS, LOOP_QOS)
        self.applied_pub = self.create_publisher(JointState, APPLIED_COMMAND, LOOP_QOS)
        self.clock_pub = self.create_publisher(Clock, CLOCK, LOOP_QOS)
        self.create_loop_subscription(JointState, PROGRAM_COMMAND, self._on_command, LOOP_QOS)
        self.create_loop_subscription(JointTrajectory, EXCITATION, self._on_excitation,
                                      EXCITATION_QOS)
        self.create_subscription(String, CONFIG, self._on_config, CONFIG_QOS)
        self._encode_frame = JointStateEncoder(self.channels, p['run_id'])   # as plant_sim
        self._applied_msg = self.loop_message(JointState(name=['amd']))
        self._clock_msg = Clock()
        self.peer_params, self.ready_peers = {}, set()
        self.controller = None              # the ds_controller's config (its filter)
        self.table = ExcitationStream('shake_table')  # the generator's, to check the rig's
        self.end_reason = ''
        self._start_timer = None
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
        transport = UdpTransport(peer=(p['rig_host'], p['rig_port']))
        if self.link_key is not None:
            transport = AuthenticatedTransport(transport, self.link_key)
        where = f"{p['rig_host']}:{p['rig_port']}"
        try:
            d = self.link.connect(transport)
        except ProtocolError as exc:
            self._refuse(f'the rig at {where} is refused: {exc}')
            return TransitionCallbackReturn.FAILURE
        where_runs = 'the target' if self.on_target else 'the graph'
        self.get_logger().info(f'rig at {where}: {len(d.channels)} channels at {d.fs:g} Hz, '
                               f'record of {d.record_samples} samples; the DS filter on '
                               f'{where_runs}, I/O latency {self.link.latency} sample(s)')
        self.link.reset_interlock()
        self.publish_config({'rig': {'address': where, 'record_samples': d.record_samples,
                                     'channels': list(d.channels)},
                             'link': {'controller_location': p['controller_location'],
                                      'latency_samples': self.link.latency}})
        return TransitionCallbackReturn.SUCCESS

    def finish(self, state='finished', reason=''):
        self.end_reason = reason
        super().finish(state, reason)

    def _refuse(self, reason):
        self.link.close()
        self.get_logger().error(reason)
        if not self.done:
            self.finish('failed', reason)
        self.exit_code = REFUSED_EXIT

    def on_activate(self, state):
        self._gate = StartGate(START_SETTLE_S, self.params['start_timeout'], time.monotonic())
        self._start_timer = self.create_timer(0.05, self._try_start)
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        if self._start_timer is not None:
            self._start_timer.cancel()
        self.link.deactivate('deactivated by the lifecycle manager')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state):
        self.link.close()
        self.link.reset_interlock()                          # the deliberate reset
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        self.link.close()
        self.stop()
        return TransitionCallbackReturn.SUCCESS

    # -- start -------------------------------------------------------------------------------
    def _on_excitation(self, msg):
        problem = self.add_excitation(self.table, msg)
        if problem:
            self._end_from_outside(problem, problem)

    def _record_agrees(self):
        """None while the generator's stream is too short to tell; else the problem ('' if
        the rig plays the record the generator streams)."""
        d = self.link.description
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
        if self.done or self.link.running:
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
        gate = self._gate.poll(ready and peers == '' and record == '', time.monotonic())
        if gate == 'timeout':
            self._start_timer.cancel()
            self.finish('failed', StartGate.timeout_reason(
                self.params['start_timeout'], [s for s in LOOP_PEERS if s not in self.peer_params]))
        if gate != 'start':
            return
        self._start_timer.cancel()
        try:
            self.link.load_setup(self.link.link_setup(self.controller,
                                                      self.peer_params['ds_controller']))
        except ProtocolError as exc:
            self._refuse(f'the rig refused the link setup: {exc}')
            return
        self._start_streaming()

    def _start_streaming(self):
        self.hold_collector()                # as plant_sim's wall clock: no collector pauses
        self._trip_reported = False
        self.link.start()

    # -- the link's side (its receive thread) ------------------------------------------------
    def _publish(self, k, values, applied):
        """Frame k [SI], and the command the rig reports it applies from tick k on [m]."""
        ns = sample_time_ns(k, self.fs)
        self.sensors_pub.publish(self._encode_frame(ns, values))
        set_stamp(self._applied_msg.header.stamp, ns)
        self._applied_msg.position = [applied]
        self.applied_pub.publish(self._applied_msg)
        if k % self.params['clock_every'] == 0:
            set_stamp(self._clock_msg.clock, ns)
            self.clock_pub.publish(self._clock_msg)

    # -- the command path (executor thread) --------------------------------------------------
    def _on_command(self, msg):
        u = msg.position[0] if len(msg.position) == 1 else float('nan')
        self.link.command(sample_index(stamp_to_ns(msg.header.stamp), self.fs), u)

    # -- the executor side of the end, and diagnostics ---------------------------------------
    def _poll(self):
        lock = self.link.interlock
        if lock.tripped:
            self.report_trip(lock)
        if self.link.ending is not None and not self.done:
            state, reason, code = self.link.ending
            self.link.run_timer.finish()
            self.finish(state, reason)
            self.exit_code = max(self.exit_code, code)

    def _report_running(self):
        if self.link.running and not self.done:
            self.report(DiagnosticStatus.OK, 'running',
                        {'test_state': 'running', **self.statistics(whole=False)})

    def on_peer_failed(self, name, reason):
        self._end_from_outside(f'{name} failed: {reason}', f'{name}: {reason}')

    def on_cross_talk(self, reason):
        self._end_from_outside(reason, reason)

    def _end_from_outside(self, running, before):
        """A running test trips with reason `running` (STOP: the target ramps to zero); one
        not started yet ends as failed with `before`."""
        if self.link.running:
            self.link.trip(running)
        elif not self.done:
            self.finish('failed', before)

    def on_stop(self):
        self.link.stop_rig()                       # Ctrl-C: the rig stops too
        self.link.close()

    def statistics(self, whole=True):
        return self.link.statistics(whole)


def _on_this_machine(host):
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == 'localhost'


def main(args=None):
    return main_for(HardwareBridgeNode, args)
