"""hydraulic_controller: the MTS 458 emulation (eq. 3.12, valve saturated) as a ROS 2 node.

Per sample k it needs the sensor frame k (LVDT, dP) and the program command that drives it:
the one answering frame k - d, d being the I/O latency of plant_sim's link (`io_latency`, 0 by
default: the command answering frame k itself; 0 V before the first). It answers with
valve_command(k). In lockstep it waits for that command; on the wall clock with d >= 1 it
holds the last command it has, as the rig's analog loop does when the DS command is late
(counted: `held_commands`). Frames or commands out of order fail the test.
"""
import math

from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ds_controller.frame_inputs import CommandDelay, FrameInputs
from .ros_common import (CONFIG, CONFIG_QOS, LOOP_QOS, PROGRAM_COMMAND, VALVE_COMMAND,
                         LoopController, main_for)
from ..testbed_file import build_hydraulic
from ..timing import sample_index, sample_time_ns, set_stamp, stamp_to_ns

__all__ = ['HydraulicControllerNode', 'main']


class HydraulicControllerNode(LoopController):

    def __init__(self, name='hydraulic_controller', **kwargs):
        super().__init__(name, spec_name='hydraulic_controller', **kwargs)
        self.block = self.build(build_hydraulic)
        self.pub = self.create_publisher(JointState, VALVE_COMMAND, LOOP_QOS)
        self.frames = self.create_frame_subscription(self._on_frame)
        self.create_loop_subscription(JointState, PROGRAM_COMMAND, self._on_command, LOOP_QOS)
        self.create_subscription(String, CONFIG, self._on_config, CONFIG_QOS)
        self._msg = self.loop_message(JointState(name=['amd_servovalve']))
        self.inputs = None          # FrameInputs of the first frame's channels
        self.delay = None           # CommandDelay of plant_sim's link (before it: not ready)
        self._frame = None          # (k, (lvdt, dp)) waiting for its command
        self._next_command = 0      # the sample of the program command due
        g = self.block.gains
        self.publish_config({'gains_si': {'ke_v_per_m': g.ke, 'kp_v_per_pa': g.kp}})
        self.start_watchdog('sensor frame')

    def _on_config(self, msg):
        body = self.read_config(msg)
        if self.delay is not None or body is None or body.get('spec') != 'plant_sim':
            return
        try:
            self.delay = CommandDelay(int(body['link']['latency_samples']), hold=self.wall)
        except (KeyError, TypeError, ValueError):
            self.fail(f"plant_sim's config has no link latency: {body.get('link')!r}")
            return
        self.announce_ready(self.pub, 1, self.frames)  # plant_sim (+ recorder)

    def _on_frame(self, frame):
        if self.done:
            return
        k = self.frame_sample(frame.k, pending=self._frame[0] if self._frame else None)
        if k is None:
            return
        if self.delay is None:          # the master sends no frame before this node is ready
            self.fail(f"sensor frame {k} before plant_sim's link configuration")
            return
        if self.inputs is None:
            self.inputs = FrameInputs(frame.names)
        self._frame = (k, self.inputs.hydraulic(frame.values))
        self.feed_watchdog()
        self._answer()

    def _on_command(self, msg):
        if self.done:
            return
        j = sample_index(stamp_to_ns(msg.header.stamp), self.fs)
        if self.wall and j < self._next_command:
            return                                    # stale: its frame was skipped
        if (j != self._next_command and not self.wall) or len(msg.position) != 1 or \
                not math.isfinite(msg.position[0]):
            self.fail(f'program command {list(msg.position)} for sample {j}: expected one '
                      f'finite value for sample {self._next_command}')
            return
        self.delay.add(j, msg.position[0])
        self._next_command = j + 1
        self._answer()

    def _answer(self):
        """Answer the waiting frame with its command (`CommandDelay`) once there is one."""
        if self._frame is None:
            return
        k, sensors = self._frame
        u = self.delay.for_frame(k)
        if u is None:
            return                                    # wait for it
        uv = self.block.step(u, *sensors)
        set_stamp(self._msg.header.stamp, sample_time_ns(k, self.fs))
        self._msg.position = [uv]
        self.pub.publish(self._msg)
        self.expected = k + 1
        self._frame = None

    def statistics(self):
        stats = {'saturated_samples': self.block.saturated, 'skipped_samples': self.skipped}
        return stats if self.delay is None else {**stats, 'io_latency': self.delay.latency,
                                                 'held_commands': self.delay.held}


def main(args=None):
    return main_for(HydraulicControllerNode, args)
