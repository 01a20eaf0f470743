"""plant_sim: the simulated testbed as a ROS 2 node, and the master of the sample clock.

Lockstep (``clock: lockstep``, the default): publish sensors(k) and /clock, wait for
valve_command(k), integrate to k+1, publish sensors(k+1). Wall clock (``clock: wall``): a
thread ticks at fs; frame k is integrated with the valve command that answered frame k - 1 as
soon as that command is here and published on tick k (so the plant's own step, 0.15 ms for the
laminar box, is not taken from the loop's time); a command not here by tick k is a miss: the
last one is held, and the frame published as soon as it is integrated. `max_missed` misses in
a row fail the test. Frame-to-command latency percentiles and misses go to /diagnostics.

The test ends when the excitation stream (plus its post-roll) is exhausted; any node's failure
ends it as failed. See `ds_testbed.nodes.ros_common` for the protocol.
"""
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String, UInt64
from trajectory_msgs.msg import JointTrajectory

from ..bag.cdr import JointStateEncoder
from ..build import build_plant
from ..excitation_stream import ExcitationStream
from ..master_clock import MissCounter, RunTimer, StartGate, TickClock
from .ros_common import (CLOCK, CONFIG, CONFIG_QOS, EXCITATION, EXCITATION_QOS, LOOP_QOS,
                         RECORDER_PROGRESS, SENSORS, VALVE_COMMAND, TestbedNode, main_for)
from ..timing import LatencyLog, sample_index, sample_time_ns, set_stamp, stamp_to_ns

__all__ = ['PlantSimNode', 'main']

LOOP_PEERS = ('hydraulic_controller', 'ds_controller', 'signal_generator')
WALL_START_BUFFER_S = 10.0     # wall clock: excitation buffered before the first tick [s]
START_SETTLE_S = 0.3           # the graph ready this long before frame 0 (`StartGate`)
# lockstep with a recorder: frames ahead of the recorder's progress, at most (below the loop
# topics' depth of 1000, so that a slow recorder slows the loop instead of losing samples)
RECORDER_WINDOW = 512


class PlantSimNode(TestbedNode):
    """The plant_sim node (parameters: `ds_testbed.scenario.NODE_PARAMS['plant_sim']`)."""

    def __init__(self, name='plant_sim', **kwargs):
        super().__init__(name, spec_name='plant_sim', **kwargs)
        self.plant = self.build(build_plant)
        self.fs = self.params['fs']
        self.wall = self.params['clock'] == 'wall'
        self.sensors_pub = self.create_publisher(JointState, SENSORS, LOOP_QOS)
        self.clock_pub = self.create_publisher(Clock, CLOCK, LOOP_QOS)
        self.create_loop_subscription(JointState, VALVE_COMMAND, self._on_valve, LOOP_QOS)
        self.create_loop_subscription(JointTrajectory, EXCITATION, self._on_excitation,
                                      EXCITATION_QOS)
        self.create_subscription(String, CONFIG, self._on_config, CONFIG_QOS)
        self.recorded = None           # lockstep with a recorder: its progress [samples]
        if self.params['with_recorder'] and not self.wall:
            self.recorded = 0
            self.create_subscription(UInt64, RECORDER_PROGRESS, self._on_recorded, LOOP_QOS)
        self.peer_params = {}          # spec name -> resolved params, from /testbed/config
        self.ready_peers = set()       # loop nodes whose publishers are matched
        self._backlog = []             # excitation held until every node's fs is known
        # the frames' CDR written directly (JointStateEncoder): 2-3 us, not rclpy's 45-50
        self._encode_frame = JointStateEncoder(self.plant.channels, self.params['run_id'])
        self._clock_msg = Clock()
        self.excitation = ExcitationStream('shake_table')
        self.table = self.excitation.samples     # a_g [m/s^2], as it arrives
        self.k = -1                    # index of the last published frame
        self._pending = None           # valve command answering frame k, not yet applied
        self._gate = StartGate(START_SETTLE_S, self.params['start_timeout'], time.monotonic())
        self._lock = threading.Lock()
        self._valve_in = threading.Event()   # wall clock: a valve command came
        self._latency = LatencyLog()   # wall clock: frame published -> its command received [s]
        self._sent_at = {}
        self._last_uv = 0.0
        self._last_uv_k = -1
        self._misses = MissCounter(self.params['max_missed'])
        self._tick_thread = None
        self.run_timer = RunTimer()
        # the valve command for frame k acts from sample k on; the program command answering
        # frame k drives the hydraulic controller from frame k + io_latency
        self.publish_config({'link': {'controller_location': 'graph',
                                      'latency_samples': self.params['io_latency']}})
        self._start_timer = self.create_timer(0.05, self._try_start)
        self.start_watchdog('valve command' if not self.wall else 'tick')
        if self.wall:
            self.create_timer(1.0, self._report_loop)

    # -- start -------------------------------------------------------------------------------
    def _on_config(self, msg):
        body = self.read_config(msg)
        if body is not None:
            self.peer_params[body['spec']] = body['params']

    def _peers_agree(self):
        """Every loop node has published its config, and all run at this node's fs."""
        if not all(spec in self.peer_params for spec in LOOP_PEERS):
            return False
        rates = {spec: self.peer_params[spec].get('fs') for spec in LOOP_PEERS}
        if any(fs != self.fs for fs in rates.values()):
            self.finish('failed', f"parameter 'fs' disagrees between nodes: plant_sim "
                        f"{self.fs:g} Hz, " + ', '.join(f'{k} {v:g} Hz' for k, v in
                                                    rates.items()) + ' (set it in /**)')
            return False
        return True

    def on_peer_ready(self, name):
        self.ready_peers.add(name)

    def _graph_ready(self):
        """Every loop publisher matched with its readers: this node's sensor publisher here
        (the controllers, and the recorder and frf_analyzer when asked), the controllers'
        command publishers by their ``ready`` announcements."""
        r = 1 if self.params['with_recorder'] else 0
        a = 1 if self.params['with_analyzer'] else 0
        return self.sensors_pub.get_subscription_count() >= 2 + r + a and \
            self.count_subscribers(EXCITATION) >= 1 + r and \
            {'ds_controller', 'hydraulic_controller'} <= self.ready_peers

    def _try_start(self):
        if self.done or self.k >= 0:
            return
        ready = self._graph_ready() and self._peers_agree()
        gate = self._gate.poll(ready, time.monotonic())
        if gate == 'timeout' and not self.done:
            self.finish('failed', StartGate.timeout_reason(
                self.params['start_timeout'], [s for s in LOOP_PEERS if s not in self.peer_params]))
        if not ready:
            return
        if self._backlog is not None:            # the stream can be read now that fs agrees
            backlog, self._backlog = self._backlog, None
            for msg in backlog:
                self._on_excitation(msg)
        if len(self.table) < 1 or (self.wall and self.excitation.total is None and
                                   len(self.table) < WALL_START_BUFFER_S * self.fs):
            return
        if gate != 'start':
            return                               # let the new matches settle before frame 0
        self._start_timer.cancel()
        self.feed_watchdog()
        self.run_timer.start()
        self._publish(0, self.plant.reset(self.table[0]))

    # -- messages ----------------------------------------------------------------------------
    def _publish(self, k, frame):
        ns = sample_time_ns(k, self.fs)
        data = self._encode_frame(ns, frame)
        self.k = k
        if self.wall:
            self._sent_at[k] = time.perf_counter()
        self.sensors_pub.publish(data)
        if k % self.params['clock_every'] == 0:
            set_stamp(self._clock_msg.clock, ns)
            self.clock_pub.publish(self._clock_msg)

    def _on_excitation(self, msg):
        if self.done:
            return
        if self._backlog is not None:
            self._backlog.append(msg)
            return
        problem = self.add_excitation(self.excitation, msg)
        if problem:
            self.fail(problem)
            return
        if not self.wall:
            self._advance()

    def _on_valve(self, msg):
        if self.done or self.k < 0:
            return
        k = sample_index(stamp_to_ns(msg.header.stamp), self.fs)
        uv = msg.position[0] if len(msg.position) == 1 else float('nan')
        if not np.isfinite(uv):
            self.fail(f'valve command for sample {k} is {list(msg.position)}: not one finite '
                      'value')
            return
        if self.wall:
            with self._lock:
                if k > self._last_uv_k:
                    self._last_uv, self._last_uv_k = uv, k
                    sent = self._sent_at.pop(k, None)
                    if sent is not None and k > 0:
                        self._latency.append(time.perf_counter() - sent)
            self._valve_in.set()
            if self._tick_thread is None:
                self._start_ticking()          # the loop answered frame 0: start the clock
            return
        if k != self.k or self._pending is not None:
            self.fail(f'valve command for sample {k} out of order: expected sample {self.k}')
            return
        self._pending = uv
        self.feed_watchdog()
        self._advance()

    def _advance(self):
        """Lockstep: integrate k -> k+1 once the command and a_g(k+1) are there."""
        if self._pending is None or self.done:
            return
        k = self.k
        if self.excitation.total is not None and k + 1 >= self.excitation.total:
            self._pending = None
            self.finish()
            return
        if len(self.table) < k + 2:
            return                                   # wait for the excitation stream
        if self.recorded is not None and k + 1 >= self.recorded + RECORDER_WINDOW:
            self._watch_what = 'progress from the recorder'   # it is behind: wait for it
            return
        uv, self._pending = self._pending, None
        self._publish(k + 1, self.plant.step(uv, self.table[k], self.table[k + 1]))

    def _on_recorded(self, msg):
        self.recorded = max(self.recorded, msg.data)
        if self._pending is not None and not self.done:
            self._watch_what = 'valve command'
            self.feed_watchdog()
            self._advance()

    # -- wall clock --------------------------------------------------------------------------
    def _start_ticking(self):
        self.hold_collector()                # no collector pauses, the GIL to the tick thread
        self._tick_thread = threading.Thread(target=self._tick_loop, daemon=True)
        self._tick_thread.start()

    def _tick_loop(self):
        clock = TickClock(self.fs)
        clock.begin()
        k = 0
        while not self.done:
            k += 1
            uv, answered = self._valve_for(k - 1, clock)
            with self._lock:
                self._sent_at.pop(k - 2, None)
            if self._misses.tick(answered == k - 1):
                self.finish('failed', f'{self._misses.in_row} ticks in a row without a '
                            f'valve command (at sample {k})')
                return
            if self.excitation.total is not None and k >= self.excitation.total:
                self.finish()
                return
            if len(self.table) < k + 1:
                self.finish('failed', f'excitation stream ran out at sample {k}')
                return
            self.feed_watchdog()
            frame = self.plant.step(uv, self.table[k - 1], self.table[k])
            clock.wait(k)
            self._publish(k, frame)

    def _valve_for(self, j, clock):
        """(valve command, the sample it answers) to integrate frame j + 1 with: the one
        answering frame j, waited for until tick j + 1; if it is not here by then, the last
        one (held)."""
        while True:
            with self._lock:
                uv, answered = self._last_uv, self._last_uv_k
            remaining = clock.until(j + 1)
            if answered >= j or remaining <= 0:
                return uv, answered
            self._valve_in.wait(remaining)
            self._valve_in.clear()              # the state is read again above

    def _report_loop(self):
        if self.k >= 0 and not self.done:
            self.report(DiagnosticStatus.OK, 'running',
                        {'test_state': 'running', **self.statistics(whole=False)})

    def on_stop(self):
        self.run_timer.finish()

    def statistics(self, whole=True):
        """Samples, real-time factor; on the wall clock the misses and the latency tail of the
        whole test (`whole` False, a running status: of the answers since the previous one)."""
        stats = {'samples': self.k + 1, 'published': self.k + 1,
                 **self.run_timer.statistics(self.k + 1, self.fs)}
        if self.wall:
            stats.update(missed=self._misses.missed, **(self._latency.whole() if whole else
                                                self._latency.recent()))
        return stats

    def on_peer_failed(self, name, reason):
        self.finish('failed', f'{name}: {reason}')

    def fail(self, reason):
        # the master's own failure ends the test for everyone
        if not self.done:
            self.get_logger().error(reason)
            self.finish('failed', reason)


def main(args=None):
    return main_for(PlantSimNode, args)
