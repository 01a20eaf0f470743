"""What every ds_testbed node shares: topics, QoS, parameters, the end-of-test protocol.

Topics and QoS (documented in the README's interface table):

- loop topics (`SENSORS`, `PROGRAM_COMMAND`, `VALVE_COMMAND`): reliable, volatile, keep-last
  1000. In lockstep one frame is in flight; the depth is for a recorder in another process,
  which lost samples at depth 100 and none at 1000 (docs/ros_notes.md).
- `EXCITATION`: reliable, transient local, keep-last 1000 chunks (512 samples each by default:
  8.5 min at 1024 Hz): a node that subscribes late (another process starting later) still gets
  the stream from its first sample.
- `CONFIG`: reliable, transient local, keep-last 100: each node's resolved parameters as YAML,
  so a bag describes its own test, whenever the recorder joined. The depth matters on the
  reader side: several nodes' configs arrive at once, and a reader of depth 1 keeps only one.
- `DIAGNOSTICS`: reliable, volatile, keep-last 100: loop statistics, interlock state, errors,
  and the test state of the master (plant_sim, or the hardware bridge).
- `CLOCK`: /clock (rosgraph_msgs/Clock), the sample time, best effort as rclpy subscribes it.

End of a test: the master publishes a DiagnosticStatus named after itself with the key
``test_state`` = ``finished`` or ``failed``. Every node stops when it sees it. Every status,
and every loop message as its header.frame_id, carries the run's ``run_id`` (a parameter of
every node, random per run: `new_run_id`). A status of another run id is dropped and counted,
and one that would end a test is cross-talk (another graph on the domain, or a foreign
publisher), as is any loop message of another run: the node fails the test naming it. A
node that fails publishes its own status with ``test_state: failed`` and the reason; the master
then ends the test as failed. Exit codes: 0 finished, 1 the test failed (master) or this node
failed, 2 bad parameters.
"""
import ctypes
import faulthandler
import gc
import importlib
import os
import secrets
import signal
import sys
import threading
import time
from typing import NamedTuple

import numpy as np
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ds_sim.params import ParameterError
from ..bag.cdr import JointStateDecoder
from ..excitation_stream import ExcitationGap
from ..master_clock import hold_collector
from ..process import exit_when_orphaned
from ..scenario import NODE_PARAMS, resolve
from ..timing import sample_index, stamp_to_ns
from ..topics import (APPLIED_COMMAND, CLOCK, CONFIG, DIAGNOSTICS, END_STATES, EXCITATION,
                     MASTERS, PROGRAM_COMMAND, RECORDER_PROGRESS, SENSORS, TOPIC_TYPES,
                     VALVE_COMMAND, header_frame_id)

__all__ = ['SENSORS', 'PROGRAM_COMMAND', 'VALVE_COMMAND', 'APPLIED_COMMAND', 'EXCITATION',
           'CONFIG', 'RECORDER_PROGRESS',
           'DIAGNOSTICS', 'CLOCK', 'LOOP_QOS', 'EXCITATION_QOS', 'CONFIG_QOS',
           'DIAGNOSTICS_QOS', 'MASTERS', 'END_STATES', 'TOPIC_TYPES', 'message_class', 'new_run_id',
           'with_run_id',
           'TestbedNode', 'LoopController', 'SensorFrame', 'NodeFailure', 'run_nodes', 'main_for',
           'teardown', 'TeardownWatchdog', 'TEARDOWN_TIMEOUT', 'HANG_HOOK']


def message_class(type_name):
    """The rclpy message class of a type name of the topic table, 'sensor_msgs/msg/JointState'
    (`ds_testbed.topics.TOPIC_TYPES`)."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def _reliable(depth, durability):
    """Every topic of the graph is RELIABLE and KEEP_LAST; they differ in depth and durability
    (docs/ros_notes.md)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


LOOP_QOS = _reliable(1000, DurabilityPolicy.VOLATILE)
EXCITATION_QOS = _reliable(1000, DurabilityPolicy.TRANSIENT_LOCAL)
CONFIG_QOS = _reliable(100, DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_QOS = _reliable(100, DurabilityPolicy.VOLATILE)


_ROS_BUILTIN_PARAMETERS = ('use_sim_time', 'start_type_description_service')

# s a master waits for the recorder to confirm the end of the test: a recorder that lags
# behind (recorder_node.READER_QOS) needs seconds to catch up, and the samples it has not
# taken yet go with the writers; within ds_test.sh's 30 s for every node to exit
END_ACK_TIMEOUT = 20.0
TEARDOWN_TIMEOUT = 3.0     # s for a process's teardown once its test is over (then os._exit)
TEARDOWN_BACKSTOP = 2.0    # s more, for a hang that holds the GIL (faulthandler, exit 1)
# test hook: DS_TESTBED_HANG_IN_TEARDOWN=node[:how][,node[:how]...] makes those nodes block in
# their teardown, before their node is destroyed: `sleep` (default; the GIL released: the
# watchdog ends the process with its exit code), `gil` (a C call holding the GIL, as a hung
# rcl_node_fini: the backstop ends it, exit 1) or `stop` (SIGSTOP: only the script's escalation
# to SIGKILL ends it)
HANG_HOOK = 'DS_TESTBED_HANG_IN_TEARDOWN'


class NodeFailure(Exception):
    """A failure that ends the test: the node reports it and exits non-zero."""




def new_run_id():
    """A random run id: 64 bits, as 'ds-' and 16 hex digits (a string, whatever YAML makes of
    the digits)."""
    return f'ds-{secrets.token_hex(8)}'


def with_run_id(overrides):
    """The ``-p`` `overrides` of a run, with a new run id unless they give one."""
    overrides = tuple(overrides)
    if any(item.partition(':=')[0].rpartition(':')[2] == 'run_id' for item in overrides):
        return overrides
    return (f'run_id:={new_run_id()}',) + overrides



def _descriptor(p):
    d = ParameterDescriptor(description=p.description, read_only=True)
    if isinstance(p.default, float) and (p.low is not None or p.high is not None):
        d.floating_point_range = [FloatingPointRange(from_value=float(p.low),
                                                     to_value=float(p.high), step=0.0)]
    elif isinstance(p.default, int) and not isinstance(p.default, bool) and p.low is not None:
        d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
    if p.choices:
        d.additional_constraints = f'one of {list(p.choices)}'
    return d


class TestbedNode(Node):
    """Base of the ds_testbed nodes: parameters from the scenario spec, config and diagnostics
    publishing, the end-of-test protocol and a watchdog.

    Subclasses call ``super().__init__(name)``, read ``self.params`` / ``self.groups``, and use
    `fail`, `finish` (master only), `report` and `feed_watchdog`. `done` is True once the node
    should stop; `exit_code` says how.
    """

    def __init__(self, name, spec_name=None, **kwargs):
        super().__init__(name, automatically_declare_parameters_from_overrides=True, **kwargs)
        self.spec_name = spec_name or name
        self.done = False
        self.all_done = None           # set by run_nodes: completes when all its nodes are done
        self.peers = ()
        self.exit_code = 0
        self._collector_held = False
        self._trip_reported = False
        self._finishing = False
        self._recorder_stopped = False
        self._last_fed = None
        self.foreign_statuses = 0      # statuses of another run id, dropped
        self.foreign_messages = 0      # loop messages of another run id, dropped
        self._master = self.spec_name if self.spec_name in MASTERS else None   # the first seen
        self.config_pub = self.create_publisher(String, CONFIG, CONFIG_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                 DIAGNOSTICS_QOS)
        self.params, self.groups = self._declare_and_resolve()
        self._end_timer = self.create_timer(0.02, self._wait_for_recorder)
        self._end_timer.cancel()

    # -- parameters --------------------------------------------------------------------------
    def _declare_and_resolve(self):
        values = {}
        for p in NODE_PARAMS[self.spec_name]:
            value = p.default
            if self.has_parameter(p.name):                    # given in the params file
                value = self.get_parameter(p.name).value
                self.undeclare_parameter(p.name)
            if isinstance(p.default, float) and isinstance(value, int) \
                    and not isinstance(value, bool):
                value = float(value)                          # '2' in YAML where 2.0 is meant
            try:
                checked = p.check(value)
            except ParameterError as exc:
                raise NodeFailure(str(exc)) from exc
            self.declare_parameter(p.name, checked, _descriptor(p), ignore_override=True)
            values[p.name] = checked
        for name, param in self.get_parameters_by_prefix('').items():
            if name not in values and name not in _ROS_BUILTIN_PARAMETERS:
                values[name] = param.value
        try:
            params, groups = resolve(self.spec_name, values)
        except ParameterError as exc:
            raise NodeFailure(str(exc)) from exc
        return params, groups

    def build(self, builder):
        """`builder(params, groups)` (`ds_testbed.build`), a refusal becoming a NodeFailure."""
        try:
            return builder(self.params, self.groups)
        except ParameterError as exc:
            raise NodeFailure(str(exc)) from exc

    def publish_config(self, extra=None):
        """Publish the node's resolved parameters (and `extra`, e.g. the designed controller);
        returns the message."""
        body = {'node': self.get_name(), 'spec': self.spec_name,
                'params': self.params, 'groups': self.groups}
        if extra:
            body.update(extra)
        msg = String(data=yaml.safe_dump(body, sort_keys=False))
        self.config_pub.publish(msg)
        return msg

    # -- diagnostics and the end of the test -------------------------------------------------
    def report(self, level, message, values=None):
        status = DiagnosticStatus(level=level, name=self.get_name(), message=message,
                                  hardware_id='ds_testbed')
        values = {**(values or {}), 'run_id': self.params['run_id']}
        for name in ('foreign_statuses', 'foreign_messages'):
            if getattr(self, name):
                values[name] = getattr(self, name)
        status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def report_trip(self, interlock):
        """An interlock's trip, logged and reported on /diagnostics with its reason; once per
        trip (`_trip_reported`, which the node resets with its interlock)."""
        if self._trip_reported:
            return
        self._trip_reported = True
        self.get_logger().error(f'interlock tripped: {interlock.reason}')
        self.report(DiagnosticStatus.ERROR, f'interlock tripped: {interlock.reason}',
                    {'interlock': 'tripped', 'reason': interlock.reason,
                     'test_state': 'running'})

    def add_excitation(self, stream, msg):
        """Chunk `msg` of /testbed/excitation into `stream` (`ExcitationStream`); '' or, for a
        chunk that does not continue the stream, why (the caller ends the test with it)."""
        try:
            stream.add(sample_index(stamp_to_ns(msg.header.stamp), self.fs), msg.joint_names,
                       msg.points)
        except ExcitationGap as exc:
            return str(exc)
        return ''

    def fail(self, reason):
        """This node failed: report, stop, exit 1. The master ends the test on seeing it."""
        if self.done:
            return
        self.get_logger().error(reason)
        self.exit_code = 1
        self.report(DiagnosticStatus.ERROR, reason,
                    {'test_state': 'failed', **self.statistics()})
        self.stop()

    def hold_collector(self):
        """For a wall-clock test: `master_clock.hold_collector` until the test ends."""
        hold_collector()
        self._collector_held = True

    def stop(self):
        """End this node's part of the test once: `on_stop`, then `done`."""
        if not self.done:
            self.done = True
            self.on_stop()
            if self._collector_held:
                gc.enable()
            if self.all_done is not None and all(n.done for n in self.peers) \
                    and not self.all_done.done():
                self.all_done.set_result(True)

    def finish(self, state='finished', reason=''):
        """Master only: announce the end of the test to every node, once; with a recorder,
        stop when it confirms it has the announcement (its 'stopped' status) or after
        END_ACK_TIMEOUT: a process that exits at once can take its last, not yet delivered,
        messages with it (the end-of-test status was lost so on a loaded machine)."""
        if self.done or self._finishing:
            return
        self._finishing = True
        level = DiagnosticStatus.OK if state == 'finished' else DiagnosticStatus.ERROR
        # the supervising script's end-of-test mark (scripts/ds_test.sh reads the log)
        self.get_logger().info(f'end of test: {state}' + (f': {reason}' if reason else ''))
        self.report(level, f'test {state}' + (f': {reason}' if reason else ''),
                    {'test_state': state, **self.statistics()})
        if state != 'finished':
            self.exit_code = 1
        if not self.params.get('with_recorder') or self._recorder_stopped:
            self.stop()
            return
        self._end_deadline = time.monotonic() + END_ACK_TIMEOUT
        self._end_timer.reset()            # finish may run in a tick thread: no new entity

    def _wait_for_recorder(self):
        if self._recorder_stopped or time.monotonic() > self._end_deadline or \
                not self.context.ok():
            self._end_timer.cancel()
            self.stop()

    def statistics(self):
        """Key/values added to the end-of-test status (subclasses override)."""
        return {}

    def on_stop(self):
        """Called once when the test ends for this node (subclasses override)."""

    def on_peer_failed(self, name, reason):
        """Another node failed: wait for the master to end the test (the master overrides)."""

    def read_config(self, msg):
        """The body of a /testbed/config message (node, spec, params, groups, ...) of this
        run, or None: one that is not a config is ignored with a warning, one of another run
        is cross-talk (`create_loop_subscription`)."""
        try:
            body = yaml.safe_load(msg.data)
            spec, params = body['spec'], body['params']
            theirs = params.get('run_id', '')
        except (yaml.YAMLError, KeyError, TypeError, AttributeError):
            self.get_logger().warning(f'ignored a {CONFIG} message that is not ours')
            return None
        if theirs != self.params['run_id']:
            self._foreign_message(CONFIG, theirs, f' from {spec}')
            return None
        return body

    # -- the run's identity on the loop topics -----------------------------------------------
    def loop_message(self, msg):
        """`msg` (a loop message with a header) marked as this run's: header.frame_id is
        the run id."""
        msg.header.frame_id = self.params['run_id']
        return msg

    def create_loop_subscription(self, msg_type, topic, callback, qos, raw=False):
        """A subscription to a loop topic that hands `callback` only the messages of this
        run (header.frame_id = the run id); one of another run is dropped, counted in
        `foreign_messages`, and is cross-talk (`on_cross_talk`)."""
        run_id = self.params['run_id']
        frame_id = header_frame_id if raw else (lambda msg: msg.header.frame_id)

        def checked(msg):
            theirs = frame_id(msg)
            if theirs == run_id:
                callback(msg)
            else:
                self._foreign_message(topic, theirs)
        return self.create_subscription(msg_type, topic, checked, qos, raw=raw)

    def _foreign_message(self, topic, theirs, where=''):
        self.foreign_messages += 1
        if self.foreign_messages == 1 and not self.done:
            self._cross_talk(f"a message of another run on {topic}{where} (run id "
                             f"{theirs!r}, this run's: {self.params['run_id']!r})")

    def _cross_talk(self, what):
        self.on_cross_talk(f"cross-talk: {what}: another graph on ROS_DOMAIN_ID "
                           f"{os.environ.get('ROS_DOMAIN_ID', '0')}, or a foreign publisher")

    def of_this_run(self, status):
        """The key/values of a status of this run, or None for one of another run id (dropped
        and counted; one that would end a test is cross-talk, and fails this one)."""
        values = {kv.key: kv.value for kv in status.values}
        theirs, ours = values.get('run_id', ''), self.params['run_id']
        if theirs == ours:
            return values
        self.foreign_statuses += 1
        if values.get('test_state') in END_STATES and not self.done:
            self._cross_talk(f"a '{values['test_state']}' status of another run on "
                             f"{DIAGNOSTICS}, named '{status.name}', run id "
                             f"{theirs or '(none)'} (this run's: {ours})")
        return None

    def on_cross_talk(self, reason):
        """A message of another run, or a second master: this node fails the test (a
        master's failure ends it; the bridge trips; the recorder and the analyser only warn,
        and wait for the master's end)."""
        self.fail(reason)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == self.get_name() or self.done:
                continue
            values = self.of_this_run(status)
            if values is None:
                continue
            if status.name in MASTERS and self._master != status.name:
                if self._master is None:
                    self._master = status.name
                elif not self.done:
                    self._cross_talk(f"two masters in this run, '{self._master}' and "
                                     f"'{status.name}' (one sample clock per test)")
            state = values.get('test_state')
            if status.name == 'recorder' and state in ('stopped', 'failed'):
                self._recorder_stopped = True
            if status.name in MASTERS and state in ('finished', 'failed'):
                self.report(DiagnosticStatus.OK, 'stopped: test ' + state,
                            {'test_state': 'stopped', **self.statistics()})
                self.stop()
            elif state == 'failed':
                self.on_peer_failed(status.name, status.message)
            elif state == 'ready':
                self.on_peer_ready(status.name)

    def on_peer_ready(self, name):
        """A loop node's publisher has all its subscribers (the master overrides)."""

    # -- start-up ----------------------------------------------------------------------------
    def announce_ready(self, publisher, subscribers, frames=None, ready=None):
        """Until the first frame arrives (`loop_started`), announce ``test_state: ready`` on
        /diagnostics every 0.2 s once `publisher` is matched with `subscribers` readers (its
        consumers, plus the recorder when ``with_recorder``) and the sensor frames' subscription
        `frames` (if any) with the master's publisher: both ends of both
        links, since a match seen by one end can take seconds longer at the other on a loaded
        machine (frames sent meanwhile are lost: a wall-clock controller then joins the test
        late); and once `ready()` (if given) holds: what else the node needs before frame 0.
        On the wall clock the node's set-up is over: the collector is held from now on
        (`hold_collector`)."""
        need = subscribers + (1 if self.params.get('with_recorder') else 0)
        self.loop_started = False
        if self.params.get('clock') == 'wall':
            self.hold_collector()

        def tick():
            if self.loop_started or self.done:
                timer.cancel()
            elif publisher.get_subscription_count() >= need and \
                    (frames is None or frames.get_publisher_count() >= 1) and \
                    (ready is None or ready()):
                self.report(DiagnosticStatus.OK, 'ready', {'test_state': 'ready'})
        timer = self.create_timer(0.2, tick)

    # -- watchdog ----------------------------------------------------------------------------
    def start_watchdog(self, what):
        """Fail if `feed_watchdog` is not called for `timeout` seconds once fed the first time."""
        self._watch_what = what
        self.create_timer(min(0.5, self.params['timeout'] / 4), self._check_watchdog)

    def feed_watchdog(self):
        self._last_fed = time.monotonic()

    def _check_watchdog(self):
        if self.done or self._last_fed is None:
            return
        if time.monotonic() - self._last_fed > self.params['timeout']:
            self.fail(f'no {self._watch_what} for {self.params["timeout"]:g} s: a node died or '
                      'the graph is stalled')


class SensorFrame(NamedTuple):
    """A sensor frame as the controllers take it: its sample k, channel names and values [SI]
    (a read-only float64 array)."""
    k: int
    names: tuple
    values: np.ndarray


class LoopController(TestbedNode):
    """A controller in the loop (ds_controller, hydraulic_controller): it answers each sensor
    frame in turn. `expected` is the sample whose frame is due; on the wall clock a frame past
    it skips the samples in between (their answers came too late: counted in `skipped`)."""

    def __init__(self, name, **kwargs):
        super().__init__(name, **kwargs)
        self.fs = self.params['fs']
        self.wall = self.params['clock'] == 'wall'
        self.expected = 0
        self.skipped = 0

    def create_frame_subscription(self, callback):
        """The sensor frames of this run, each as a `SensorFrame` to `callback`, decoded
        straight from their CDR bytes (`bag.cdr.JointStateDecoder`: 3-6 against rclpy's 54-105 us
        for the laminar box's 133 channels, 2-4 against 27 us for the AMD's 7, here, loaded); a
        frame the fast decoder does not take (not little-endian) goes through rclpy's."""
        decode = JointStateDecoder()

        def on_raw(raw):
            try:
                ns, names, values = decode(raw)
            except ValueError:
                msg = deserialize_message(raw, JointState)
                ns, names = stamp_to_ns(msg.header.stamp), tuple(msg.name)
                values = np.asarray(msg.position, dtype=float)
            callback(SensorFrame(sample_index(ns, self.fs), names, values))
        return self.create_loop_subscription(JointState, SENSORS, on_raw, LOOP_QOS, raw=True)

    def frame_sample(self, k, pending=None):
        """Sample k of a sensor frame checked, or None once the test has failed on it: a frame
        out of order, or for `pending` (the sample of a frame already waiting for its answer)."""
        self.loop_started = True
        if self.wall and k > self.expected:
            self.skipped += k - self.expected
            self.expected = k
        if k != self.expected or k == pending:
            self.fail(f'sensor frame for sample {k} out of order: expected {self.expected}')
            return None
        return k


def run_nodes(nodes, timeout=None, context=None, exit_as=None):
    """Spin `nodes` in one EventsExecutor until every node is done (or `timeout` s).

    Returns the worst exit code. Ctrl-C / SIGTERM end every node through `on_stop`. With
    `exit_as` (the name of a process's main: a node's console script, ds-graph), the executor's
    shutdown and the nodes' `teardown` follow under a `TeardownWatchdog` for that code.
    """
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    executor = None
    deadline = None if timeout is None else time.monotonic() + timeout
    interrupted = False
    try:
        executor = EventsExecutor(context=context)
        all_done = Future(executor=executor)
        for node in nodes:
            executor.add_node(node)
            node.all_done = all_done
            node.peers = nodes
        # EventsExecutor must always spin with a timeout (docs/ros_notes.md); the future lets
        # it run many callbacks per call
        while rclpy.ok(context=context) and not all(n.done for n in nodes):
            executor.spin_until_future_complete(all_done, timeout_sec=0.1)
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f'nodes still running after {timeout} s')
        # let the last messages (end-of-test status, final frames) go out
        end = time.monotonic() + 0.3
        while rclpy.ok(context=context) and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
    finally:
        # a signal before the first spin shuts the context down (rclpy's handler) or raises
        # KeyboardInterrupt above: interrupted as well, never a clean exit
        interrupted = interrupted or not (rclpy.ok(context=context) or all(n.done for n in nodes))
        for node in nodes:
            node.stop()
        code = max((n.exit_code for n in nodes), default=0)
        code = 130 if interrupted and code == 0 else code
        watchdog = TeardownWatchdog(exit_as, code) if exit_as else None
        if watchdog is not None:
            watchdog.stage = 'shutting the executor down'
        if executor is not None:
            executor.shutdown(timeout_sec=0.1)
        if watchdog is not None:
            teardown(nodes, context, watchdog)
            watchdog.cancel()
    return code


class TeardownWatchdog:
    """Bounds a process's way out once its test is over (docs/ros_notes.md, "Teardown").

    Armed with the exit code already decided: if the teardown (executor, nodes, context) is not
    done within `timeout` s, the process says on stderr that it hung and in which `stage`,
    prints every thread's stack, and exits with that code (``os._exit``). A hang inside a C call
    that holds the GIL (Fast DDS' ``set_listener`` at participant destruction, seen 0.3 % of
    teardowns) stops that Python timer too: faulthandler's own thread then ends the process
    `TEARDOWN_BACKSTOP` s later with exit status 1 and the stacks.
    """

    def __init__(self, who, code, timeout=TEARDOWN_TIMEOUT):
        self.who, self.code, self.timeout = who, code, timeout
        self.stage = 'starting the teardown'
        sys.stdout.flush()
        sys.stderr.flush()
        self._timer = threading.Timer(timeout, self._expire)
        self._timer.daemon = True
        self._timer.start()
        faulthandler.dump_traceback_later(timeout + TEARDOWN_BACKSTOP, exit=True)

    def _expire(self):
        sys.stderr.write(f'{self.who}: teardown hung for {self.timeout:g} s while {self.stage}; '
                         f'exiting with status {self.code} (the test was already over)\n')
        faulthandler.dump_traceback(all_threads=True)
        sys.stderr.flush()
        os._exit(self.code)

    def cancel(self):
        self._timer.cancel()
        faulthandler.cancel_dump_traceback_later()


def _hang_hook(name):
    """The test hook of `HANG_HOOK`: block here if this node is named in it."""
    for item in filter(None, os.environ.get(HANG_HOOK, '').split(',')):
        node, _, how = item.partition(':')
        if node != name:
            continue
        print(f'{name}: {HANG_HOOK}: blocking in teardown ({how or "sleep"})', file=sys.stderr,
              flush=True)
        if how == 'stop':
            os.kill(os.getpid(), signal.SIGSTOP)
        elif how == 'gil':
            ctypes.PyDLL(None).sleep(3600)     # a C call that keeps the GIL
        time.sleep(3600)


def teardown(nodes, context=None, watchdog=None):
    """Destroy `nodes`, then shut `context` down; with `watchdog` (a process's main), each
    step named in it so that a hang says where."""
    for node in nodes:
        if watchdog is not None:
            watchdog.stage = f'destroying node {node.get_name()}'
        _hang_hook(node.get_name())
        node.destroy_node()
    if watchdog is not None:
        watchdog.stage = 'shutting the rclpy context down'
    rclpy.try_shutdown(context=context)


def main_for(node_class, args=None):
    """The body of every node's console script: the node's exit code (0 finished, 1 failed,
    2 bad parameters, 130 interrupted), its teardown bounded by a `TeardownWatchdog`."""
    exit_when_orphaned()
    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: BLE001 - bad --ros-args are reported, not traced
        print(f'error: {exc}', file=sys.stderr)
        return 2
    try:
        node = node_class()
    except NodeFailure as exc:
        print(f'{node_class.__name__}: error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    except KeyboardInterrupt:              # Ctrl-C while it starts (a node closes what it opened)
        rclpy.try_shutdown()
        return 130
    return run_nodes([node], exit_as=node.get_name())
