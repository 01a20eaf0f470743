"""The recorder node: every topic of the test graph into a rosbag2 (MCAP) bag.

Raw subscriptions (the CDR bytes go to the bag untouched) with the QoS of the publishers, and on
the loop topics a deeper reader history (`READER_QOS`: this process may lag behind); each
message is written with its receive time (``time.time_ns()``) as bag time, its ``header.stamp``
is the sample time. The offered QoS stored in the bag is the project's own profile of the topic
(the graph does not carry history/depth). A timer flushes the bag every `FLUSH_PERIOD` s, so a
SIGKILL loses at most that much (then `ds_testbed.bag.salvage`).

End of the recording:

- the master's ``test_state`` (finished or failed) arrives: the recorder keeps recording for
  `DRAIN_PERIOD` s (the last frames, the other nodes' final statuses), then closes the bag and
  is done. `done` stays False through the drain, so `run_nodes` keeps spinning it;
- no message at all for ``timeout`` s once the test has started (the first sensor frame):
  the master died, the graph is gone. The bag is closed, exit code 1;
- Ctrl-C / SIGTERM (`run_nodes` stops every node, the context already shut down): closed at
  once, also in the middle of the drain;
- whatever else ends the process through `main_for` / `run_nodes`' caller: `destroy_node`
  closes the bag.

Messages that arrive after the bag is closed are counted in `late`, not written.

A peer's failure does not stop the recorder: the master ends the test and that status is
recorded. Console script: ``recorder = ds_testbed.nodes.recorder_node:main``.
"""
import functools
import gc
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import UInt64

from ds_sim.params import ParameterError
from ..bag import BagWriter
from ..timing import split_ns
from .ros_common import (APPLIED_COMMAND, CLOCK, CONFIG, CONFIG_QOS, DIAGNOSTICS,
                         DIAGNOSTICS_QOS, EXCITATION, EXCITATION_QOS, LOOP_QOS,
                         PROGRAM_COMMAND, RECORDER_PROGRESS, SENSORS, TOPIC_TYPES, VALVE_COMMAND,
                         NodeFailure, TestbedNode, main_for, message_class)

__all__ = ['RecorderNode', 'RECORDED', 'READER_QOS', 'qos_dict', 'main']

FLUSH_PERIOD = 0.5
DRAIN_PERIOD = 0.5
ACK_EVERY = 64        # samples between two messages on RECORDER_PROGRESS (lockstep backpressure)
LOOP_TOPICS = (SENSORS, PROGRAM_COMMAND, VALVE_COMMAND)
# the recorder's reader history on the loop topics: on the wall clock it may fall behind the
# loop (a machine busy with other work) and catch up later. Measured against a 1024 Hz stream
# of the publishers' LOOP_QOS: a reader that fell ~1900 samples behind lost 1986 of 10 240 at
# the publishers' depth (1000) and none at this one, one ~3000 behind none (test_recorder),
# one ~7000 behind 3783 (so this depth is not what bounds it there; docs/ros_notes.md). The
# master waits for the caught-up recorder's confirmation (END_ACK_TIMEOUT) before its writers
# go
READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=16384,
                        reliability=LOOP_QOS.reliability, durability=LOOP_QOS.durability)

# topic -> (message class, QoS of the publishers: the offered QoS written into the bag)
# the QoS of each recorded topic; its message type is the topic table's (`topics.TOPIC_TYPES`)
RECORDED_QOS = {SENSORS: LOOP_QOS, PROGRAM_COMMAND: LOOP_QOS, VALVE_COMMAND: LOOP_QOS,
                APPLIED_COMMAND: LOOP_QOS, EXCITATION: EXCITATION_QOS, CLOCK: LOOP_QOS,
                CONFIG: CONFIG_QOS, DIAGNOSTICS: DIAGNOSTICS_QOS}
RECORDED = {topic: (message_class(TOPIC_TYPES[topic]), qos) for topic, qos in RECORDED_QOS.items()}


def qos_dict(profile):
    """An rclpy QoSProfile as the rosbag2 offered-QoS mapping (see `recorder.qos_from`)."""
    def duration(d):
        return dict(zip(('sec', 'nsec'), split_ns(d.nanoseconds)))
    return {'history': profile.history.name.lower(), 'depth': int(profile.depth),
            'reliability': profile.reliability.name.lower(),
            'durability': profile.durability.name.lower(),
            'deadline': duration(profile.deadline), 'lifespan': duration(profile.lifespan),
            'liveliness': profile.liveliness.name.lower(),
            'liveliness_lease_duration': duration(profile.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions)}


class RecorderNode(TestbedNode):
    """Records the test graph into the bag ``output`` (which must not exist)."""

    def __init__(self, **kwargs):
        # state used by the `done` property, which TestbedNode.__init__ already assigns
        self._finished = False
        self._bag = None
        self._stopping = False
        self._drain_timer = None
        self._own_config = None
        super().__init__('recorder', **kwargs)
        self.counts = {topic: 0 for topic in RECORDED}
        self.late = 0                   # messages that arrived after the bag was closed
        self.failure = ''
        self._last_message = None       # monotonic time of the last message (once started)
        self._first = True
        self._acked = 0                 # samples announced on RECORDER_PROGRESS
        self._ack_msg = UInt64()
        self.progress_pub = self.create_publisher(UInt64, RECORDER_PROGRESS, LOOP_QOS)
        self.bag_path = Path(self.params['output']).resolve()
        try:
            self._bag = BagWriter(self.params['output'])
        except ParameterError as exc:
            raise NodeFailure(str(exc)) from exc
        try:
            for topic, (cls, qos) in RECORDED.items():
                self._bag.add_topic(topic, TOPIC_TYPES[topic], qos_dict(qos))
                self.create_subscription(cls, topic, functools.partial(self._on_message, topic),
                                         READER_QOS if qos is LOOP_QOS else qos, raw=True)
            self.create_timer(FLUSH_PERIOD, self._flush)
            self.create_timer(min(0.5, self.params['timeout'] / 4), self._check_silence)
            # its own config is the bag's first message, written here before any callback:
            # it names the bag's run (`read_bag`), also when another graph's recorder config
            # (transient local) arrives before this one's own comes back from DDS
            self._own_config = serialize_message(self.publish_config(
                {'bag': str(self.bag_path), 'topics': list(RECORDED)}))
            self._bag.write(CONFIG, time.time_ns(), self._own_config)
            self.counts[CONFIG] += 1
            self.get_logger().info(f'recording {len(RECORDED)} topics into {self.bag_path}')
        except BaseException:
            self._bag.close()          # a readable (empty) bag, whatever went wrong
            raise

    # -- the end-of-test protocol, with a drain period ---------------------------------------
    @property
    def done(self):
        return self._finished

    @done.setter
    def done(self, value):
        # TestbedNode.stop() sets done = True, then calls on_stop(). While the context is up,
        # a stop with the bag open starts the drain instead: done stays False, so run_nodes
        # keeps spinning this node, until _end_drain closes the bag and makes it True.
        if not value or self._bag is None or self._bag.closed:
            self._finished = bool(value)
            return
        if not self._stopping:
            self._stopping = True
            if self.context.ok():
                try:
                    self._drain_timer = self.create_timer(DRAIN_PERIOD, self._end_drain)
                except RuntimeError:      # rclpy's RCLError: Ctrl-C shut the context just now
                    pass
                else:
                    self.get_logger().info(f'test over: recording {DRAIN_PERIOD:g} s more, '
                                           'then closing the bag')
                    return
        if not self.context.ok():                 # Ctrl-C, SIGTERM: nothing more will come
            self._close_bag()
            self._finished = True

    def on_stop(self):
        if not self.context.ok():
            self._close_bag()
            self._finished = True

    def _end_drain(self):
        if self._drain_timer is not None:
            self._drain_timer.cancel()
        self._close_bag()
        self._finished = True
        # as TestbedNode.stop() does: wake run_nodes once every node of the process is done
        if self.all_done is not None and all(n.done for n in self.peers) \
                and not self.all_done.done():
            self.all_done.set_result(True)

    def on_peer_failed(self, name, reason):
        # the master ends the test (that status must be in the bag): keep recording
        self.get_logger().warning(f'{name} failed: {reason}')

    def on_cross_talk(self, reason):
        self.get_logger().warning(reason)   # as a peer's failure: the loop nodes end the test

    def destroy_node(self):
        self._close_bag()
        super().destroy_node()

    # -- recording ---------------------------------------------------------------------------
    def _on_message(self, topic, raw):
        if topic == CONFIG and raw == self._own_config:
            return                          # its own config again, from DDS: in the bag
        bag = self._bag
        if bag is None or bag.closed:
            self.late += 1
            return
        try:
            bag.write(topic, time.time_ns(), raw)
        except Exception as exc:  # noqa: BLE001 - e.g. disk full: the test is not recorded
            self._write_failed(exc)
            return
        counts = self.counts
        counts[topic] += 1
        if topic in LOOP_TOPICS:
            done = min(counts[SENSORS], counts[PROGRAM_COMMAND], counts[VALVE_COMMAND])
            if done >= self._acked + ACK_EVERY:
                self._acked = self._ack_msg.data = done
                self.progress_pub.publish(self._ack_msg)
        if self._first:
            self._first = False
            self.get_logger().info(f'first message recorded, on {topic}')
        if topic == SENSORS or self._last_message is not None:
            self._last_message = time.monotonic()

    def _flush(self):
        if self._bag is not None and not self._bag.closed:
            try:
                self._bag.flush()
            except Exception as exc:  # noqa: BLE001
                self._write_failed(exc)

    def _write_failed(self, exc):
        self.failure = f'writing the bag {self.bag_path} failed: {type(exc).__name__}: {exc}'
        self._close_bag()
        self.fail(self.failure)

    def _check_silence(self):
        if self._stopping or self._last_message is None or self._bag.closed:
            return
        silent = time.monotonic() - self._last_message
        # twice the loop nodes' watchdog, so that their end-of-test status is recorded first
        if silent > 2.0 * self.params['timeout'] + 1.0:
            self.failure = (f'no message for {silent:.1f} s after the test started: the master '
                            'or the graph died; bag closed without an end-of-test status')
            self.get_logger().error(self.failure)
            self.report(DiagnosticStatus.ERROR, self.failure)   # no test_state: an observer
            self.exit_code = 1
            self._close_bag()
            self.stop()

    def _close_bag(self):
        bag = self._bag
        if bag is None or bag.closed:
            return
        try:
            bag.close()
        except Exception as exc:  # noqa: BLE001
            self.exit_code = 1
            self.get_logger().error(str(exc))
            return
        counts = ', '.join(f'{t} {n}' for t, n in self.counts.items() if n)
        self.get_logger().info(f'bag closed: {self.bag_path} ({bag.message_count} messages: '
                               f'{counts or "none"})')

    def statistics(self):
        return {'messages': sum(self.counts.values()), **{t: n for t, n in self.counts.items()}}


class _StandaloneRecorder(RecorderNode):
    """The recorder in its own process: once set up, the objects of the process (rclpy,
    rosbags' type store, ...) are moved out of the garbage collector's reach (`gc.freeze`).
    Otherwise a full collection pauses the callbacks for 40-75 ms, long enough for a publisher
    in another process to overwrite unacknowledged samples: measured at 20 000 JointState/s
    from another process, 500 of 60 000 lost without, none with the freeze."""

    def __init__(self, **kwargs):
        try:
            super().__init__(**kwargs)
            gc.collect()
            gc.freeze()
        except BaseException:            # Ctrl-C from the first line on (main_for: exit 130)
            if getattr(self, '_bag', None) is not None:
                self._close_bag()        # a closed bag
            raise


_StandaloneRecorder.__name__ = 'RecorderNode'


def main(args=None):
    return main_for(_StandaloneRecorder, args)


if __name__ == '__main__':
    raise SystemExit(main())
